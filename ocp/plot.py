"""Plot of a slew: the optimum at the nodes (markers, torques as steps) and the servo replay (lines).

Every panel is scaled to its data; a bound is drawn as a dashed line only when it lies near the data
(within a quarter of the data's span), otherwise the panel's legend says where it is. Every axis
carries its unit; the title is the problem's name (the file's stem), the angle, the duration and the
objective with its unit.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .attitude import attitude_error
from .replay import ReplayResult
from .solution import SINGULAR_THRESHOLD, SlewSolution

NEAR = 0.25  # a bound within this fraction of the data's span of the data is drawn


def problem_name(source: str) -> str:
    """The problem's name for titles: the file's stem (``<memory>`` and the like kept as they are)."""
    if source.startswith("<"):
        return source
    head = source.split(" (")[0]
    rest = source[len(head):]
    return Path(head).stem + rest


def _view(ax, values, bounds, unit: str) -> None:
    """Scale ``ax`` to ``values``; draw the bounds that are near, list the others in the legend."""
    v = np.asarray([x for x in np.ravel(values) if np.isfinite(x)], dtype=float)
    lo, hi = (float(v.min()), float(v.max())) if v.size else (-1.0, 1.0)
    span = hi - lo if hi > lo else max(abs(hi), 1e-12)
    off = []
    for b in bounds:
        if b is None or not math.isfinite(b):
            continue
        if lo - NEAR * span <= b <= hi + NEAR * span:
            ax.axhline(b, color="k", ls="--", lw=0.8)
            lo, hi = min(lo, b), max(hi, b)
        else:
            off.append(b)
    span = hi - lo if hi > lo else max(abs(hi), 1e-12)
    ax.set_ylim(lo - 0.06 * span, hi + 0.06 * span)
    if off:
        ax.plot([], [], color="k", ls="--", lw=0.8,
                label="bound " + ", ".join(f"{b:g}" for b in off) + f" {unit} (off scale)")


def plot_slew(sol: SlewSolution, path: str, replayed: ReplayResult | None = None, title: str = "",
              threshold: float = SINGULAR_THRESHOLD, fine=None) -> None:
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
        seen = [y]
        for j in range(y.shape[1]):
            if replayed is not None:
                r = replayed.series(name)[:, j] * scale
                ax.plot(replayed.t, r, color=colors[j], lw=1.0)
                seen.append(r)
            ax.plot(t, y[:, j], "o", ms=2.5, color=colors[j], label=labels[j])
        return np.concatenate([np.ravel(s) for s in seen])

    dev = [f"VSCMG {i + 1}" for i in range(n)]
    ax = axs[0, 0]
    floor = 1e-9
    err = np.degrees([attitude_error(s, p.sigma_BN_final) for s in sol.series("sigma_BN")])
    if replayed is not None:
        ax.semilogy(replayed.t, np.maximum(np.degrees(replayed.attitude_errors()), floor), lw=1.0,
                    label="replay")
    ax.semilogy(t, np.maximum(err, floor), "o", ms=2.5, label="optimum (nodes)")
    ax.set_ylabel("attitude error to target [deg]")

    ax = axs[0, 1]
    _view(ax, nodes_and_replay(ax, "omega_BN_B", ["omega_1", "omega_2", "omega_3"]), (), "rad/s")
    ax.set_ylabel("body rate omega_BN_B [rad/s]")
    ax = axs[1, 0]
    _view(ax, nodes_and_replay(ax, "gamma", dev), (), "rad")
    ax.set_ylabel("gimbal angle gamma [rad]")
    ax = axs[1, 1]
    _view(ax, nodes_and_replay(ax, "gammaDot", dev), (-p.gammaDot_max, p.gammaDot_max), "rad/s")
    ax.set_ylabel("gimbal rate gammaDot [rad/s]")
    ax = axs[2, 0]
    _view(ax, nodes_and_replay(ax, "Omega", dev), (p.Omega_min, p.Omega_max), "rad/s")
    ax.set_ylabel("wheel speed Omega [rad/s]")

    for ax, sl, bound, label in ((axs[2, 1], slice(0, n), p.u_g_max, "gimbal torque u_g [N m]"),
                                 (axs[3, 0], slice(n, 2 * n), p.u_s_max, "wheel torque u_s [N m]")):
        u = sol.u[:, sl]
        seen = [np.ravel(u)]
        for j in range(n):
            if replayed is not None:
                ax.plot(replayed.t[:-1], replayed.u[:, sl][:, j], color=colors[j], lw=0.6, alpha=0.7)
                seen.append(replayed.u[:, sl][:, j])
            ax.step(t, np.append(u[:, j], u[-1, j]), where="post", color=colors[j], lw=1.2, label=dev[j])
        _view(ax, np.concatenate(seen), (-bound, bound), "N m")
        ax.set_ylabel(label)

    ax = axs[3, 1]
    m = sol.manipulability()
    fine = replayed if fine is None else fine
    mf = fine.manipulability() if fine is not None else m
    tf = fine.t if fine is not None else t
    if fine is not None:
        ax.semilogy(tf, np.maximum(mf, 1e-12), lw=1.0, label="replay" if fine is replayed else "fine-step plan")
    ax.semilogy(t, np.maximum(m, 1e-12), "o", ms=2.5, label="optimum (nodes)")
    sing = sol.singularity(threshold, fine)
    ax.axhline(threshold, color="C3", ls=":", lw=1.0,
               label=f"threshold {threshold:g}: {sing['time_below']:.3g} s below")
    low = max(1e-12, min(float(mf.min()), float(m.min()), threshold) / 3)  # the limits from the flown data
    ax.fill_between(tf, low, threshold, where=mf < threshold, color="C3", alpha=0.12)
    ax.set_ylim(bottom=low)
    for c in p.constraints:
        if c.name == "manipulability":
            ax.axhline(float(np.min(c.lower)), color="k", ls="--", lw=0.8, label="bound")
    ax.set_ylabel("manipulability det(A A^T) [-]")
    for a in axs.flat:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="best")
    for a in axs[-1]:
        a.set_xlabel("time [s]")
    angle = math.degrees(attitude_error(p.spacecraft.hub.sigma_BNInit, p.sigma_BN_final))
    when = f"in {sol.duration:.4g} s" + (" (free)" if sol.free_duration else "")
    fig.suptitle(title or f"{problem_name(p.source)}: {angle:.1f} deg {when}, objective {sol.objective:.6g} "
                          f"N^2 m^2 s ({sol.status}, {sol.iterations} iterations, {sol.guess} start)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
