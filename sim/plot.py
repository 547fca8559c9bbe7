"""Plots of a simulated trajectory (matplotlib, no display needed)."""

from __future__ import annotations

import numpy as np

from .simulator import ENERGY_NAMES, SimResult


def relative_drift(e: np.ndarray) -> np.ndarray:
    """|q(t) - q(0)| / |q(0)| for a scalar or 3-vector series (norms for vectors)."""
    e = np.asarray(e, dtype=float)
    d = e - e[0]
    if e.ndim == 1:
        num, den = np.abs(d), abs(e[0])
    else:
        num, den = np.linalg.norm(d, axis=1), np.linalg.norm(e[0])
    return num / (den if den > 0 else 1.0)


def plot_simulation(res: SimResult, path: str, title: str = "") -> None:
    """Attitude, body rates, gimbal angles and rates, wheel speeds, drift of the conserved quantities."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = res.t
    fig, axs = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    panels = [
        ("sigma_BN", "attitude sigma_BN [-]", ["sigma_1", "sigma_2", "sigma_3"]),
        ("omega_BN_B", "body rate omega_BN_B [rad/s]", ["omega_1", "omega_2", "omega_3"]),
        ("gamma", "gimbal angle gamma [rad]", None),
        ("gammaDot", "gimbal rate gammaDot [rad/s]", None),
        ("Omega", "wheel speed Omega [rad/s]", None),
    ]
    for ax, (name, label, legend) in zip(axs.flat, panels):
        y = res.series(name)
        labels = legend or [f"VSCMG {i + 1}" for i in range(y.shape[1])]
        for j in range(y.shape[1]):
            ax.plot(t, y[:, j], label=labels[j])
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    ax = axs.flat[5]
    floor = 1e-17  # below double round-off: keeps log axes finite where a quantity is exact
    for k in ENERGY_NAMES:
        ax.semilogy(t[1:], np.maximum(relative_drift(res.energy[k])[1:], floor), label=k)
    ax.set_ylabel("relative drift |q - q0| / |q0|")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    for ax in axs[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or f"{res.meta.get('scenario', '')}: {res.steps} RK4 steps of {res.dt:g} s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
