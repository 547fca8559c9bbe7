"""Plot of a closed-loop run: the open-loop panels plus the attitude error, the commands and the
steering's manipulability (matplotlib, no display needed)."""

from __future__ import annotations

import numpy as np

from vscmg.model.files import save_figure

from .closed_loop import ClosedLoopResult, attitude_error_deg
from .plot import STATE_PANELS, energy_panel

FLOOR = 1e-17  # below double round-off: keeps log axes finite where a quantity is exact


def plot_closed_loop(res: ClosedLoopResult, path: str, title: str = "",
                     not_conserved: dict[str, str | None] | None = None,
                     scales: dict[str, float] | None = None) -> None:
    """The open-loop panels (the energy and momentum figures as :func:`vscmg.sim.plot.energy_panel`
    draws them: the closed loop's torques do work, so its rotational energy is "not conserved"), the
    attitude error, the commanded torques and the steering's delta."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, tf, n = res.t, res.fsw_t, res.layout.n
    fig, axs = plt.subplots(5, 2, figsize=(11, 14), sharex=True)
    devices = [f"VSCMG {i + 1}" for i in range(n)]
    for ax, (name, label, legend) in zip(axs.flat, STATE_PANELS):
        y = res.series(name)
        for j in range(y.shape[1]):
            ax.plot(t, y[:, j], label=(legend or devices)[j])
        ax.set_ylabel(label)
    energy_panel(axs.flat[5], res, not_conserved, scales)
    ax = axs.flat[6]
    ax.semilogy(tf, np.maximum(attitude_error_deg(res.fsw["sigma_BR"]), FLOOR), label="FSW sample")
    ax.set_ylabel("attitude error 4 atan|sigma_BR| [deg]")
    u = res.fsw["u"]
    for ax, cols, label in ((axs.flat[7], slice(0, n), "commanded gimbal torque u_g [N m]"),
                            (axs.flat[8], slice(n, 2 * n), "commanded wheel torque u_s [N m]")):
        for j, c in enumerate(range(cols.start, cols.stop)):
            ax.step(tf, u[:, c], where="post", label=devices[j])
        ax.set_ylabel(label)
    ax = axs.flat[9]
    ax.semilogy(tf, np.maximum(res.fsw["delta"][:, 0], FLOOR), label="delta")
    ax.set_ylabel("manipulability delta = det(D1 D1^T / h_bar^2)")
    for j, ax in enumerate(axs.flat):
        ax.grid(True, which="both", alpha=0.3)
        if j != 5:  # (the energy panel has its legend above it)
            ax.legend(fontsize=7, loc="best")
    for ax in axs[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or f"{res.meta.get('scenario', '')}: closed loop, {res.steps} RK4 steps of {res.dt:g} s")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)  # whole or not at all; closes fig
