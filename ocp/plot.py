"""Plot of a slew: the optimum at the nodes (markers, torques as steps) and the servo replay (lines).

Every panel is scaled to its data; a bound is drawn as a dashed line (named in the legend) only when
it lies near the data (within a quarter of the data's span), otherwise the panel's legend says where
it is. A panel whose data do not vary is given a readable span (not one of 1e-13 around 0). Traces
that coincide (devices whose series agree to 0.2 % of the panel's span, a line's width) are drawn
dashed over the first, with its colour, and the legend says which they coincide with. Every axis carries its unit (angles in deg); legends sit beside the panels,
never over the data; the title (the problem's name, the angle, the duration and the objective with
its unit) is laid out with the panels, so it is never clipped. The manipulability panel's limits come
from the flown (fine-step) samples, which go lower than the nodes between them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from vscmg.model.files import save_figure

from .attitude import attitude_error, attitude_errors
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


COINCIDE = 2e-3  # two traces closer than this fraction of the panel's span everywhere coincide (a line's width)


def _span(lo: float, hi: float) -> float:
    """The span to scale a panel by: its data's, or for data that do not vary (an all-zero panel, a
    wheel at constant speed) a tenth of their size, at least 1 (no 1e-13 scale around 0)."""
    if hi - lo > 1e-9 * max(abs(lo), abs(hi), 1e-300):
        return hi - lo
    return max(0.1 * max(abs(lo), abs(hi)), 1.0)


def _view(ax, values, bounds, unit: str) -> None:
    """Scale ``ax`` to ``values``; draw the bounds that are near (named in the legend), list the others
    in the legend."""
    v = np.asarray([x for x in np.ravel(values) if np.isfinite(x)], dtype=float)
    lo, hi = (float(v.min()), float(v.max())) if v.size else (-1.0, 1.0)
    span = _span(lo, hi)
    near, off = [], []
    for b in bounds:
        if b is None or not math.isfinite(b):
            continue
        if lo - NEAR * span <= b <= hi + NEAR * span:
            near.append(b)
        else:
            off.append(b)
    for i, b in enumerate(near):
        ax.axhline(b, color="k", ls="--", lw=0.8,
                   label=("bound " + ", ".join(f"{c:g}" for c in near) + f" {unit}") if i == 0 else None)
        lo, hi = min(lo, b), max(hi, b)
    span = _span(lo, hi)
    if hi - lo <= 1e-9 * max(abs(lo), abs(hi), 1e-300):  # flat data: centred in a readable span
        mid = 0.5 * (lo + hi)
        lo, hi = mid - span / 2, mid + span / 2
    ax.set_ylim(lo - 0.06 * span, hi + 0.06 * span)
    ax.ticklabel_format(axis="y", useOffset=False)
    if off:
        ax.plot([], [], color="k", ls="--", lw=0.8,
                label="bound " + ", ".join(f"{b:g}" for b in off) + f" {unit} (off scale)")


def coinciding(columns: np.ndarray) -> dict[int, int]:
    """{j: i}: column j of ``columns`` (samples x traces) coincides with the earlier column i (their
    largest difference below COINCIDE times the span of all of them: drawn over each other)."""
    cols = np.asarray(columns, dtype=float)
    scale = _span(float(np.min(cols, initial=0.0)), float(np.max(cols, initial=0.0)))
    same: dict[int, int] = {}
    for j in range(cols.shape[1]):
        for i in range(j):
            if i not in same and np.max(np.abs(cols[:, j] - cols[:, i]), initial=0.0) <= COINCIDE * scale:
                same[j] = i
                break
    return same


def plot_slew(sol: SlewSolution, path: str, replayed: ReplayResult | None = None, title: str = "",
              threshold: float = SINGULAR_THRESHOLD, fine=None) -> None:
    """Attitude error, body rates, gimbal angles and rates, wheel speeds, gimbal and wheel torques with
    their bounds, and the manipulability det(A A^T) along the slew (log scale, the time below
    ``threshold`` shaded), written to ``path``. ``fine``: the fine-step samples the manipulability
    report comes from (the replay when there is one; :func:`vscmg.ocp.replay.fine_plan` without)."""
    import matplotlib

    matplotlib.use("Agg")
    fig = slew_figure(sol, replayed, title, threshold, fine)
    save_figure(fig, path, dpi=110)  # whole or not at all; closes fig


def _attitude_panel(ax, sol: SlewSolution, replayed: ReplayResult | None) -> None:
    """The attitude error to the target at the nodes (and flown)."""
    p, t = sol.problem, sol.t
    err = np.degrees(attitude_errors(sol.series("sigma_BN"), p.sigma_BN_final))
    seen = [err]
    if replayed is not None:
        flown_err = np.degrees(replayed.attitude_errors())
        ax.plot(replayed.t, flown_err, lw=1.0, label=f"replay (final {flown_err[-1]:.2g} deg)")
        seen.append(flown_err)
    ax.plot(t, err, "o", ms=2.5, label="optimum (nodes)")
    _view(ax, np.concatenate(seen), (), "deg")
    ax.set_ylabel("attitude error to target [deg]")


def _torque_panels(ax_g, ax_s, sol: SlewSolution, replayed: ReplayResult | None, colors: list, dev: list) -> None:
    """The gimbal and wheel torques held over each interval (and flown), with their bounds."""
    p, t, n = sol.problem, sol.t, sol.layout.n
    for ax, sl, bound, label in ((ax_g, slice(0, n), p.u_g_max, "gimbal torque u_g [N m]"),
                                 (ax_s, slice(n, 2 * n), p.u_s_max, "wheel torque u_s [N m]")):
        u = sol.u[:, sl]
        same = coinciding(u)
        seen = [np.ravel(u)]
        for j in range(n):
            twin = same.get(j)
            ls = (0, (4, 3)) if twin is not None else "-"
            color = colors[twin] if twin is not None else colors[j]
            if replayed is not None:
                ax.plot(replayed.t[:-1], replayed.u[:, sl][:, j], color=color, lw=0.6, alpha=0.7, ls=ls)
                seen.append(replayed.u[:, sl][:, j])
            ax.step(t, np.append(u[:, j], u[-1, j]), where="post", color=color, lw=1.2, ls=ls,
                    label=dev[j] if twin is None else f"{dev[j]} (= {dev[twin]}, coincide)")
        _view(ax, np.concatenate(seen), (-bound, bound), "N m")
        ax.set_ylabel(label)


def _manipulability_panel(ax, sol: SlewSolution, replayed: ReplayResult | None, threshold: float, fine) -> None:
    """det(A A^T) at the nodes and on the fine step (log scale), the time below ``threshold`` shaded."""
    p, t = sol.problem, sol.t
    m = sol.manipulability()
    fine = replayed if fine is None else fine
    mf = fine.manipulability() if fine is not None else m
    tf = fine.t if fine is not None else t
    floor = 1e-12  # the log axis' floor (a sample at 0 exactly is drawn there)
    if fine is not None:
        ax.semilogy(tf, np.maximum(mf, floor), lw=1.0, label="replay" if fine is replayed else "fine-step plan")
    ax.semilogy(t, np.maximum(m, floor), "o", ms=2.5, label="optimum (nodes)")
    sing = sol.singularity(threshold, fine)
    ax.axhline(threshold, color="C3", ls=":", lw=1.0,
               label=f"threshold {threshold:g}: {sing['time_below']:.3g} s below "
                     f"({'flown' if fine is replayed and fine is not None else 'fine steps' if fine is not None else 'nodes'})")
    bounds = [float(np.min(c.lower)) for c in p.constraints if c.name == "manipulability"]
    low = max(floor, min(float(mf.min()), float(m.min()), threshold, *bounds) / 3)  # from the flown data
    high = max(float(mf.max()), float(m.max()), threshold, *bounds) * 3
    ax.fill_between(tf, low, threshold, where=mf < threshold, color="C3", alpha=0.12)
    ax.set_ylim(low, high)
    for b in bounds:
        ax.axhline(b, color="k", ls="--", lw=0.8, label=f"bound manipulability_min {b:g}")
    ax.set_ylabel("manipulability det(A A^T) [-]")


def slew_figure(sol: SlewSolution, replayed: ReplayResult | None = None, title: str = "",
                threshold: float = SINGULAR_THRESHOLD, fine=None):
    """The figure :func:`plot_slew` writes (a matplotlib Figure; the caller closes it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p, lay = sol.problem, sol.layout
    n = lay.n
    t = sol.t
    fig, axs = plt.subplots(4, 2, figsize=(15, 12.5), sharex=True, layout="constrained")
    colors = [f"C{i}" for i in range(max(n, 3))]

    def nodes_and_replay(ax, name, labels, scale=1.0):
        y = sol.series(name) * scale
        r_all = replayed.series(name) * scale if replayed is not None else None
        same = coinciding(np.vstack([y, r_all]) if r_all is not None else y)
        seen = [y]
        for j in range(y.shape[1]):
            twin = same.get(j)
            ls = (0, (4, 3)) if twin is not None else "-"
            color = colors[twin] if twin is not None else colors[j]
            label = labels[j] if twin is None else f"{labels[j]} (= {labels[twin]}, coincide)"
            if r_all is not None:
                ax.plot(replayed.t, r_all[:, j], color=color, lw=1.0, ls=ls)
                seen.append(r_all[:, j])
            ax.plot(t, y[:, j], "o" if twin is None else "x", ms=2.5, color=color, label=label)
        return np.concatenate([np.ravel(s) for s in seen])

    dev = [f"VSCMG {i + 1}" for i in range(n)]
    _attitude_panel(axs[0, 0], sol, replayed)

    ax = axs[0, 1]
    _view(ax, nodes_and_replay(ax, "omega_BN_B", ["omega_1", "omega_2", "omega_3"]), (), "rad/s")
    ax.set_ylabel("body rate omega_BN_B [rad/s]")
    ax = axs[1, 0]
    _view(ax, nodes_and_replay(ax, "gamma", dev, math.degrees(1.0)), (), "deg")
    ax.set_ylabel("gimbal angle gamma [deg]")
    ax = axs[1, 1]
    _view(ax, nodes_and_replay(ax, "gammaDot", dev), (-p.gammaDot_max, p.gammaDot_max), "rad/s")
    ax.set_ylabel("gimbal rate gammaDot [rad/s]")
    ax = axs[2, 0]
    _view(ax, nodes_and_replay(ax, "Omega", dev), (p.Omega_min, p.Omega_max), "rad/s")
    ax.set_ylabel("wheel speed Omega [rad/s]")

    _torque_panels(axs[2, 1], axs[3, 0], sol, replayed, colors, dev)

    _manipulability_panel(axs[3, 1], sol, replayed, threshold, fine)
    for a in axs.flat:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    for a in axs[-1]:
        a.set_xlabel("time [s]")
    angle = math.degrees(attitude_error(p.spacecraft.hub.sigma_BNInit, p.sigma_BN_final))
    when = f"in {sol.duration:.4g} s" + (" (free)" if sol.free_duration else "")
    fig.suptitle(title or f"{problem_name(p.source)}: {angle:.1f} deg {when}, objective {sol.objective:.6g} "
                          f"N^2 m^2 s\n({sol.status}, {sol.iterations} iterations, {sol.guess} start)")
    return fig
