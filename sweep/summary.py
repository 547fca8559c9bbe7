"""What a sweep prints and draws at the end: counts, failures, figure statistics, paired comparisons."""

from __future__ import annotations

import itertools
import math
import re
from collections import Counter
from dataclasses import dataclass

import numpy as np

from vscmg.model.files import save_figure

from .labels import label
from .spec import Sweep

DEFAULT_COMPARE = ("jitter.attitude_error_peak_rad", "jitter.pointing_peak_rad", "jitter.rate_peak",
                   "jitter.wheel_line_max")


def _num(v) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v)


def scalar_figures(rows: list[dict], sweep: Sweep) -> list[str]:
    """The figure columns worth a line in the table (the summary's ``table`` list, or a default)."""
    if "table" in sweep.summary:
        return list(sweep.summary["table"])
    keys = {k.text for k in sweep.keys}
    skip = {"case", "draw", "wall_s", "cpu_s", "jitter.spectrum_df_hz", "slew.construction_s", "slew.compile_s"}
    cols: list[str] = []
    for r in rows:
        for k, v in r.items():
            if k in cols or k in keys or k in skip or k.startswith("final."):
                continue
            if _num(v) is not None:
                cols.append(k)
    return cols


def _fmt(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if v == 0 or 1e-3 <= abs(v) < 1e5:
        return f"{v:.4g}"
    return f"{v:.3e}"


def _group_label(sweep: Sweep, combo: tuple) -> str:
    return ", ".join(f"{k.text}={v if isinstance(v, str) else _fmt(v)}" for k, v in zip(sweep.grid, combo))


def _groups(sweep: Sweep, rows: list[dict]) -> list[tuple[str, list[dict]]]:
    grid = list(sweep.grid)
    if not grid or not sweep.random:
        return [("all cases", rows)]
    combos = list(itertools.product(*(sweep.grid[k] for k in grid)))
    if len(combos) > 12:
        return [("all cases", rows)]
    out = []
    for combo in combos:
        sel = [r for r in rows if all(r.get(k.text) == v for k, v in zip(grid, combo))]
        out.append((_group_label(sweep, combo), sel))
    return out


def error_lines(rows: list[dict], limit: int = 5) -> list[str]:
    """Failures, grouped by message with the case number taken out."""
    msgs = Counter()
    first: dict[str, int] = {}
    for r in rows:
        if r.get("status") != "ok":
            m = re.sub(r"case \d+", "case N", str(r.get("error", "")))
            m = re.sub(r"got [-+0-9.e]+", "got ...", m)
            msgs[m] += 1
            first.setdefault(m, r.get("case"))
    lines = [f"  {n:>5} x {m}   (first: case {first[m]})" for m, n in msgs.most_common(limit)]
    if len(msgs) > limit:
        lines.append(f"  ... and {len(msgs) - limit} other errors")
    return lines


def figure_table(sweep: Sweep, rows: list[dict]) -> list[str]:
    ok = [r for r in rows if r.get("status") == "ok"]
    figs = scalar_figures(ok, sweep)
    if not ok or not figs:
        return []
    lines = []
    width = max(len(f) for f in figs) + 2
    for group, sel in _groups(sweep, ok):
        lines.append(f"{group} ({len(sel)} ok):")
        lines.append(f"  {'figure':<{width}}{'min':>12}{'median':>12}{'mean':>12}{'max':>12}")
        for f in figs:
            vals = np.array([_num(r.get(f)) for r in sel if _num(r.get(f)) is not None], dtype=float)
            if vals.size == 0:
                continue
            lines.append(f"  {f:<{width}}{_fmt(vals.min()):>12}{_fmt(float(np.median(vals))):>12}"
                         f"{_fmt(vals.mean()):>12}{_fmt(vals.max()):>12}")
    return lines


def paired(sweep: Sweep, rows: list[dict], figure: str) -> dict | None:
    """Pairs of cases with the same draw and other grid values, across the values of ``summary.compare``.

    Returns {"values": [a, b], "x": figure at a, "y": figure at b, "rel": (x - y) / y} over the pairs
    where both cases succeeded, with b the last value listed in the grid (the reference side).
    """
    key = sweep.summary.get("compare")
    if key is None:
        return None
    kobj = next(k for k in sweep.grid if k.text == key)
    values = sweep.grid[kobj]
    if len(values) < 2:
        return None
    a, b = values[0], values[-1]
    others = [k.text for k in sweep.grid if k.text != key]
    idx: dict[tuple, dict] = {}
    for r in rows:
        if r.get("status") == "ok" and _num(r.get(figure)) is not None:
            idx[(r.get(key), r.get("draw"), *(str(r.get(o)) for o in others))] = r
    xs, ys, pair_rows = [], [], []
    for (v, *rest), r in list(idx.items()):
        if v != a:
            continue
        r2 = idx.get((b, *rest))
        if r2 is None:
            continue
        xs.append(float(r[figure]))
        ys.append(float(r2[figure]))
        pair_rows.append((r, r2))
    if not xs:
        return None
    x, y = np.array(xs), np.array(ys)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(y != 0, (x - y) / y, np.nan)
    return {"key": key, "values": [a, b], "x": x, "y": y, "rel": rel, "rows": pair_rows}


def compare_lines(sweep: Sweep, rows: list[dict]) -> list[str]:
    key = sweep.summary.get("compare")
    if key is None:
        return []
    figs = [sweep.summary["y"]] if "y" in sweep.summary else [f for f in DEFAULT_COMPARE if any(f in r for r in rows)]
    lines = []
    for f in figs:
        p = paired(sweep, rows, f)
        if p is None:
            continue
        if not lines:
            lines.append(f"{p['values'][0]} against {p['values'][1]} ({key}), paired by draw, "
                         f"relative difference (a - b) / b:")
            lines.append(f"  {'figure':<32}{'pairs':>7}{'median':>11}{'median |.|':>12}{'p95 |.|':>11}{'max |.|':>11}")
        rel = p["rel"][np.isfinite(p["rel"])]
        if rel.size == 0:
            continue
        ar = np.abs(rel)
        lines.append(f"  {f:<32}{rel.size:>7}{np.median(rel):>+11.3%}{np.median(ar):>12.3%}"
                     f"{np.percentile(ar, 95):>11.3%}{ar.max():>11.3%}")
    return lines


def summary_text(sweep: Sweep, outcome) -> str:
    st = outcome.stats
    rows = outcome.rows
    lines = [f"sweep {sweep.name}: {outcome.n_cases} cases; ran {outcome.ran}, resumed {outcome.skipped}, "
             f"{len(rows)} recorded, {outcome.failed} failed"]
    if outcome.ran:
        lines.append(f"  {st.get('workers', 0)} workers, backend {st.get('backend')}, {st.get('shapes', 0)} model "
                     f"shape(s), {st.get('compiles', 0)} compile(s); {outcome.ran} cases in {outcome.wall_s:.2f} s "
                     f"({outcome.cases_per_s:.2f} cases/s)")
    if sweep.kind == "slew" and outcome.ran:
        built = sum(1 for r in rows if (r.get("slew.compile_s") or 0.0) > 0)
        lines.append(f"  slew libraries compiled on the workers: {built} (one shared NLP per problem shape, "
                     f"compiled once by the client and shipped)")
    if outcome.dropped:
        lines.append(f"  note: {outcome.dropped} row(s) of the old results file belong to no case of this sweep "
                     f"and were dropped")
    errs = error_lines(rows)
    if errs:
        lines.append("failed cases:")
        lines += errs
    lines += figure_table(sweep, rows)
    lines += compare_lines(sweep, rows)
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------
# Plots


def plot_kind(sweep: Sweep, rows: list[dict]) -> str:
    k = sweep.summary.get("plot", "auto")
    if k != "auto":
        return k
    if sweep.kind == "slew":
        return "trade"
    if "jitter" in sweep.figures:
        return "jitter"
    return "scatter"


def _values(rows, key):
    return np.array([_num(r.get(key)) if _num(r.get(key)) is not None else np.nan for r in rows], dtype=float)


def plot_sweep(sweep: Sweep, rows: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("status") == "ok"]
    kind = plot_kind(sweep, rows)
    if kind == "jitter":
        fig = _plot_jitter(plt, sweep, ok)
    elif kind == "trade":
        fig = _plot_trade(plt, sweep, rows)
    else:
        fig = _plot_scatter(plt, sweep, ok)
    save_figure(fig, path, dpi=110)  # whole or not at all; closes fig


def _first_random_key(sweep: Sweep, prefer: str) -> str | None:
    for k in sweep.random:
        if k.name == prefer:
            return k.text
    return next((k.text for k in sweep.keys if k.name != "model"), None)


def _plot_jitter(plt, sweep: Sweep, ok: list[dict]):
    """Four panels: the jitter spectrum by case, the jitter at the spin frequency against speed and
    imbalance, and (with a ``compare`` key) the two models against each other draw by draw."""
    keys = _JitterKeys(sweep.summary.get("x") or _first_random_key(sweep, "Omega"),
                       sweep.summary.get("color") or _first_random_key(sweep, "U_s"),
                       sweep.summary.get("compare"))
    fig, axs = plt.subplots(2, 2, figsize=(12, 9))
    _jitter_spectrum(fig, axs[0, 0], sweep, ok, keys)
    _jitter_line(fig, axs[0, 1], sweep, ok, keys)
    pairs = [(f, paired(sweep, ok, f)) for f in ("jitter.pointing_peak_rad", "jitter.wheel_line_max")] \
        if keys.compare else []
    pairs = [(f, p) for f, p in pairs if p is not None]
    if pairs:
        _models_compared(axs[1, 0], axs[1, 1], pairs)
    else:
        ax = axs[1, 0]
        c_key = keys.color
        ax.scatter(_values(ok, c_key) if c_key else [], _values(ok, "jitter.pointing_peak_rad") if c_key else [], s=8)
        ax.set_xlabel(label(c_key))
        ax.set_ylabel(label("jitter.pointing_peak_rad"))
        axs[1, 1].axis("off")
    fig.suptitle(f"{sweep.name}: {len(ok)} cases", fontsize=12)
    fig.tight_layout()
    return fig


@dataclass(frozen=True)
class _JitterKeys:
    x: str | None  # the cases' abscissa (a wheel speed by default)
    color: str | None  # the colour scale (an imbalance by default)
    compare: str | None  # the grid key whose values are the models compared


def _jitter_spectrum(fig, ax, sweep: Sweep, ok: list[dict], keys: _JitterKeys) -> None:
    """(a) spectrum of body-rate jitter, one row per case sorted by the x key (last grid value's cases)."""
    x_key, cmp_key = keys.x, keys.compare
    sel, last = ok, None
    if cmp_key:
        last = next(v for k, v in sweep.grid.items() if k.text == cmp_key)[-1]
        sel = [r for r in ok if r.get(cmp_key) == last]
    sel = [r for r in sel if isinstance(r.get("jitter.rate_spectrum"), list)]
    if not (sel and x_key):
        return
    sel.sort(key=lambda r: _num(r.get(x_key)) or 0.0)
    S = np.array([r["jitter.rate_spectrum"] for r in sel], dtype=float)
    df = float(sel[0]["jitter.spectrum_df_hz"])
    xv = _values(sel, x_key)
    fmax = df * S.shape[1]
    im = ax.imshow(np.log10(np.maximum(S, 1e-14)), aspect="auto", origin="lower",
                   extent=(0, fmax, 0, len(sel)), cmap="viridis", interpolation="nearest")
    ticks = np.linspace(0, len(sel) - 1, 6).astype(int)
    ax.set_yticks(ticks + 0.5)
    ax.set_yticklabels([f"{xv[t]:.0f}" for t in ticks])
    if "Omega" in x_key:  # the wheel's spin frequency, Omega / 2 pi, as a guide
        ax.plot(np.abs(xv) / (2 * np.pi), np.arange(len(sel)) + 0.5, "w--", lw=0.8, alpha=0.7,
                label="|Omega| / 2 pi")
        ax.legend(fontsize=7, loc="lower right")
    ax.set_xlim(0, fmax)
    fig.colorbar(im, ax=ax, label="log10 amplitude [rad/s]")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"cases sorted by {label(x_key)}")
    ax.set_title("body-rate jitter spectrum" + (f" ({cmp_key} = {last})" if cmp_key else ""), fontsize=10)


def _jitter_line(fig, ax, sweep: Sweep, ok: list[dict], keys: _JitterKeys) -> None:
    """(b) the jitter at a wheel's spin frequency against its speed, coloured by its imbalance."""
    x_key, c_key, cmp_key = keys.x, keys.color, keys.compare
    m = re.match(r"vscmg\[(\d+)\]\.Omega$", x_key or "")
    y_key = f"jitter.wheel_line[{m.group(1)}]" if m and any(f"jitter.wheel_line[{m.group(1)}]" in r for r in ok) \
        else "jitter.rate_peak"
    markers = itertools.cycle("o^sDv")
    groups = [(None, ok)]
    if cmp_key:
        vals = next(v for k, v in sweep.grid.items() if k.text == cmp_key)
        groups = [(v, [r for r in ok if r.get(cmp_key) == v]) for v in vals]
    norm = None
    if c_key and any(k.text == c_key and d.kind == "loguniform" for k, d in sweep.random.items()):
        from matplotlib.colors import LogNorm

        cv = _values(ok, c_key)
        cv = cv[np.isfinite(cv) & (cv > 0)]
        norm = LogNorm(cv.min(), cv.max()) if cv.size else None
    sc = None
    for v, g in groups:
        if not g or not x_key:
            continue
        sc = ax.scatter(_values(g, x_key), _values(g, y_key), c=_values(g, c_key) if c_key else None, s=12,
                        marker=next(markers), cmap="plasma", norm=norm, label=str(v) if v is not None else None,
                        alpha=0.8, edgecolors="none")
    if sc is not None and c_key:
        fig.colorbar(sc, ax=ax, label=label(c_key))
    ax.set_yscale("log")
    ax.set_xlabel(label(x_key))
    ax.set_ylabel(label(y_key))
    ax.set_title("body-rate jitter at the wheel's spin frequency against its speed and imbalance", fontsize=9)
    if cmp_key:
        ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)


def _models_compared(ax, ax_ratio, pairs) -> None:
    """(c) the two models' figures against each other, draw by draw; (d) the histogram of their ratio."""
    lo, hi = np.inf, -np.inf
    for (f, p), mk in zip(pairs, "o^"):
        ax.loglog(p["y"], p["x"], mk, ms=3, alpha=0.7, label=label(f))
        lo, hi = min(lo, p["x"].min(), p["y"].min()), max(hi, p["x"].max(), p["y"].max())
    ax.loglog([lo, hi], [lo, hi], "k--", lw=0.8, label="equal")
    a, b = pairs[0][1]["values"]
    ax.set_xlabel(f"{b}: the figure [rad or rad/s]")
    ax.set_ylabel(f"{a}: the figure [rad or rad/s]")
    ax.legend(fontsize=7)
    ax.set_title("the two models, draw by draw: pointing jitter [rad], wheel line [rad/s]", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    for f, p in pairs:
        ratio = p["x"] / p["y"]
        ratio = ratio[np.isfinite(ratio) & (ratio > 0)]
        ax_ratio.hist(np.log10(ratio), bins=50, alpha=0.6, label=f"{label(f)}: median ratio {np.median(ratio):.3g}")
    ax_ratio.axvline(0.0, color="k", lw=0.8)
    ax_ratio.set_xlabel(f"log10 ({a} / {b})")
    ax_ratio.set_ylabel("draws")
    ax_ratio.legend(fontsize=7)
    ax_ratio.set_title("how far apart the two models are (0: equal)", fontsize=10)
    ax_ratio.grid(True, alpha=0.3)


def _plot_trade(plt, sweep: Sweep, rows: list[dict]):
    x_key = sweep.summary.get("x") or (sweep.keys[0].text if sweep.keys else None)
    y_key = sweep.summary.get("y", "slew.objective")
    rows = sorted(rows, key=lambda r: _num(r.get(x_key)) if _num(r.get(x_key)) is not None else 0.0)
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.8))
    ax = axs[0]
    x = _values(rows, x_key)
    y = _values(rows, y_key)
    okm = np.array([r.get("status") == "ok" and r.get("slew.success", 1.0) in (1.0, True) for r in rows], dtype=bool)
    ax.plot(x[okm], y[okm], "o-", label="solved")
    if (~okm).any():
        bad = ~okm & np.isfinite(y)
        ax.plot(x[bad], y[bad], "rx", ms=9, label="not solved (objective at the last iterate)")
        for xi in x[~okm & ~np.isfinite(y)]:
            ax.axvline(xi, color="r", alpha=0.3, lw=1)
    ax.set_xlabel(label(x_key))
    ax.set_ylabel(label(y_key))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{label(y_key)} against {label(x_key)}", fontsize=10)
    ax = axs[1]
    it = _values(rows, "slew.iterations")
    ts = _values(rows, "slew.solve_s")
    ax.plot(x, it, "s-", label="iterations")
    ax.set_xlabel(label(x_key))
    ax.set_ylabel("IPOPT iterations")
    ax2 = ax.twinx()
    ax2.plot(x, ts, "d--", color="C1", label="solve time [s]")
    ax2.set_ylabel("solve time [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax2.legend(loc="upper right", fontsize=8)
    fig.suptitle(f"{sweep.name}: {len(rows)} cases", fontsize=12)
    fig.tight_layout()
    return fig


def _plot_scatter(plt, sweep: Sweep, ok: list[dict]):
    x_key = sweep.summary.get("x") or (sweep.keys[0].text if sweep.keys else None)
    figs = [sweep.summary["y"]] if "y" in sweep.summary else scalar_figures(ok, sweep)[:4]
    n = max(len(figs), 1)
    fig, axs = plt.subplots(1, n, figsize=(4.5 * n, 4), squeeze=False)
    c_key = sweep.summary.get("color")
    for ax, f in zip(axs[0], figs):
        sc = ax.scatter(_values(ok, x_key), _values(ok, f), c=_values(ok, c_key) if c_key else None, s=10)
        ax.set_xlabel(label(x_key))
        ax.set_ylabel(label(f))
        ax.grid(True, alpha=0.3)
    if c_key and figs:
        fig.colorbar(sc, ax=axs[0].tolist(), label=label(c_key))
    fig.suptitle(f"{sweep.name}: {len(ok)} cases", fontsize=12)
    if not c_key:
        fig.tight_layout()
    return fig
