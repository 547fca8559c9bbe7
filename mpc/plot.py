"""Plot of a run through the MPC (matplotlib, no display needed): the attitude error (log and linear),
the torques, gimbal rates and wheel speeds with their bounds, the manipulability and each call's time."""

from __future__ import annotations

import numpy as np

from vscmg.model.files import save_figure
from vscmg.ocp.problem import manipulability_along
from vscmg.sim.closed_loop import attitude_error_deg

from .loop import MpcResult, _balanced, _sigma_BR
from .nlp import STATUS

FLOOR = 1e-9  # [deg] below what the log panel shows


def plot_mpc(res: MpcResult, path: str, scenario, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg, lay, n = scenario.mpc, res.layout, res.layout.n
    t, tm = res.t, res.mpc_t
    err = attitude_error_deg(np.array([_sigma_BR(x[lay.sigma_BN], cfg.sigma_RN) for x in res.x]))
    fig, axs = plt.subplots(4, 2, figsize=(11, 12), sharex=True)
    devices = [f"VSCMG {i + 1}" for i in range(n)]
    ax = axs[0, 0]
    ax.plot(t, err)
    ax.set_ylabel("attitude error [deg]")
    ax = axs[0, 1]
    ax.semilogy(t, np.maximum(err, FLOOR))
    ax.axhline(0.01, color="k", ls=":", label="0.01 deg")
    ax.set_ylabel("attitude error [deg] (log)")
    u = res.mpc["u"]
    for ax, cols, label, bound in ((axs[1, 0], slice(0, n), "gimbal torque u_g [N m]", cfg.u_g_max),
                                   (axs[1, 1], slice(n, 2 * n), "wheel torque u_s [N m]", cfg.u_s_max)):
        for j, c in enumerate(range(cols.start, cols.stop)):
            ax.step(tm, u[:, c], where="post", label=devices[j])
        for b in (bound, -bound):
            ax.axhline(b, color="k", ls="--", lw=0.8, label="bound" if b > 0 else None)
        ax.set_ylabel(label)
    ax = axs[2, 0]
    for j in range(n):
        ax.plot(t, res.x[:, lay.gammaDot][:, j], label=devices[j])
    for b in (cfg.gammaDot_max, -cfg.gammaDot_max):
        ax.axhline(b, color="k", ls="--", lw=0.8, label="bound" if b > 0 else None)
    ax.set_ylabel("gimbal rate [rad/s] (at each call)")
    ax = axs[2, 1]
    for j in range(n):
        ax.plot(t, res.x[:, lay.Omega][:, j], label=devices[j])
    for b in (cfg.Omega_min, cfg.Omega_max):
        ax.axhline(b, color="k", ls="--", lw=0.8, label="band" if b == cfg.Omega_min else None)
    ax.set_ylabel("wheel speed Omega [rad/s]")
    ax = axs[3, 0]
    ax.semilogy(t, np.maximum(manipulability_along(res.x, _balanced(scenario.spacecraft)), 1e-12),
                label="det(A A^T)")
    if cfg.manipulability_min is not None:
        ax.axhline(cfg.manipulability_min, color="k", ls="--", lw=0.8, label="floor")
    ax.set_ylabel("manipulability")
    ax = axs[3, 1]
    st = res.mpc["status"].astype(int)
    for i, name in enumerate(STATUS):
        sel = st == i
        if sel.any():
            ax.semilogy(tm[sel], 1e3 * res.mpc["cpu_s"][sel], ".", ms=3, label=name)
    ax.set_ylabel(f"CPU per MPC call [ms] ({res.backend.label})")
    for a in axs.flat:
        a.grid(True, which="both", alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7, loc="best")
    for a in axs[-1]:
        a.set_xlabel("time [s]")
    fig.suptitle(title or f"{res.meta.get('scenario', '')}: MPC, {res.steps} RK4 steps of {res.dt:g} s")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
