"""Plot of a slew: the optimum at the nodes (markers, torques as steps) and the servo replay (lines)."""

from __future__ import annotations

import math

import numpy as np

from .attitude import attitude_error
from .replay import ReplayResult
from .solution import SINGULAR_THRESHOLD, SlewSolution


def plot_slew(sol: SlewSolution, path: str, replayed: ReplayResult | None = None, title: str = "",
              threshold: float = SINGULAR_THRESHOLD) -> None:
    """Attitude error, body rates, gimbal angles and rates, wheel speeds, gimbal and wheel torques with
    their bounds, and the manipulability det(A A^T) along the slew (log scale, the time below
    ``threshold`` shaded)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p, lay = sol.problem, sol.layout
    n = lay.n
    t = sol.t
    fig, axs = plt.subplots(4, 2, figsize=(12, 12), sharex=True)
    colors = [f"C{i}" for i in range(max(n, 3))]

    def nodes_and_replay(ax, name, labels, scale=1.0):
        y = sol.series(name) * scale
        for j in range(y.shape[1]):
            if replayed is not None:
                ax.plot(replayed.t, replayed.series(name)[:, j] * scale, color=colors[j], lw=1.0)
            ax.plot(t, y[:, j], "o", ms=2.5, color=colors[j], label=labels[j])

    def bounds(ax, lo, hi):
        for b in (lo, hi):
            if b is not None and math.isfinite(b):
                ax.axhline(b, color="k", ls="--", lw=0.8)

    dev = [f"VSCMG {i + 1}" for i in range(n)]
    ax = axs[0, 0]
    floor = 1e-9
    err = np.degrees([attitude_error(s, p.sigma_BN_final) for s in sol.series("sigma_BN")])
    if replayed is not None:
        ax.semilogy(replayed.t, np.maximum(np.degrees(replayed.attitude_errors()), floor), lw=1.0,
                    label="replay")
    ax.semilogy(t, np.maximum(err, floor), "o", ms=2.5, label="optimum (nodes)")
    ax.set_ylabel("attitude error to target [deg]")
    ax.legend(fontsize=7)

    nodes_and_replay(axs[0, 1], "omega_BN_B", ["omega_1", "omega_2", "omega_3"])
    axs[0, 1].set_ylabel("body rate omega_BN_B [rad/s]")
    nodes_and_replay(axs[1, 0], "gamma", dev)
    axs[1, 0].set_ylabel("gimbal angle gamma [rad]")
    nodes_and_replay(axs[1, 1], "gammaDot", dev)
    bounds(axs[1, 1], -p.gammaDot_max, p.gammaDot_max)
    axs[1, 1].set_ylabel("gimbal rate gammaDot [rad/s]")
    nodes_and_replay(axs[2, 0], "Omega", dev)
    bounds(axs[2, 0], p.Omega_min, p.Omega_max)
    axs[2, 0].set_ylabel("wheel speed Omega [rad/s]")

    for ax, sl, bound, label in ((axs[2, 1], slice(0, n), p.u_g_max, "gimbal torque u_g [N m]"),
                                 (axs[3, 0], slice(n, 2 * n), p.u_s_max, "wheel torque u_s [N m]")):
        u = sol.u[:, sl]
        for j in range(n):
            if replayed is not None:
                ax.plot(replayed.t[:-1], replayed.u[:, sl][:, j], color=colors[j], lw=0.6, alpha=0.7)
            ax.step(t, np.append(u[:, j], u[-1, j]), where="post", color=colors[j], lw=1.2, label=dev[j])
        bounds(ax, -bound, bound)
        ax.set_ylabel(label)

    ax = axs[3, 1]
    m = sol.manipulability()
    if replayed is not None:
        ax.semilogy(replayed.t, np.maximum(replayed.manipulability(), 1e-12), lw=1.0, label="replay")
    ax.semilogy(t, np.maximum(m, 1e-12), "o", ms=2.5, label="optimum (nodes)")
    sing = sol.singularity(threshold)
    ax.axhline(threshold, color="C3", ls=":", lw=1.0,
               label=f"threshold {threshold:g}: {sing['time_below']:.3g} s below")
    low = max(1e-12, min(float(m.min()), threshold) / 3)
    ax.fill_between(t, low, threshold, where=m < threshold, color="C3", alpha=0.12)
    ax.set_ylim(bottom=low)
    for c in p.constraints:
        if c.name == "manipulability":
            bounds(ax, float(np.min(c.lower)), None)
    ax.set_ylabel("manipulability det(A A^T) [-]")
    ax.legend(fontsize=7)
    for a in axs.flat:
        a.grid(True, alpha=0.3)
    for a in (axs[0, 1], axs[1, 0], axs[1, 1], axs[2, 0], axs[2, 1], axs[3, 0]):
        a.legend(fontsize=7, loc="best")
    for a in axs[-1]:
        a.set_xlabel("time [s]")
    angle = math.degrees(attitude_error(p.spacecraft.hub.sigma_BNInit, p.sigma_BN_final))
    fig.suptitle(title or f"{p.source}: {angle:.1f} deg in {sol.duration:.4g} s, objective {sol.objective:.6g} "
                          f"({sol.status}, {sol.iterations} iterations)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
