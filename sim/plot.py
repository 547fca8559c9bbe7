"""Plots of a simulated trajectory (matplotlib, no display needed)."""

from __future__ import annotations

import numpy as np

from vscmg.model.energy import ENERGY_NAMES, SCALE_MEANING
from vscmg.model.files import save_figure

from .conserved import drift
from .simulator import SimResult

LARGEST_OVER_RUN = "the largest |q| logged"
"""What a plot measures the change against when it is given no scales."""


def relative_drift(e: np.ndarray) -> np.ndarray:
    """|q(t) - q(0)| / |q(0)| for a scalar or 3-vector series (norms for vectors)."""
    e = np.asarray(e, dtype=float)
    with np.errstate(invalid="ignore", over="ignore"):  # a non-finite figure gives NaN, without warnings
        d = e - e[0]
        if e.ndim == 1:
            num, den = np.abs(d), abs(e[0])
        else:
            num, den = np.linalg.norm(d, axis=1), np.linalg.norm(e[0])
        return num / (den if den > 0 else 1.0)


ROUND_OFF = float(np.finfo(float).eps) / 2  # where a figure that never changes is drawn on the log axis


STATE_PANELS = [
    ("sigma_BN", "attitude sigma_BN [-]", ["sigma_1", "sigma_2", "sigma_3"]),
    ("omega_BN_B", "body rate omega_BN_B [rad/s]", ["omega_1", "omega_2", "omega_3"]),
    ("gamma", "gimbal angle gamma [rad]", None),
    ("gammaDot", "gimbal rate gammaDot [rad/s]", None),
    ("Omega", "wheel speed Omega [rad/s]", None),
]
"""The state panels of a run's plot: (layout entry, axis label, legend; None: one line per device)."""


def plot_simulation(res: SimResult, path: str, title: str = "",
                    not_conserved: dict[str, str | None] | None = None,
                    scales: dict[str, float] | None = None) -> None:
    """Attitude, body rates, gimbal angles and rates, wheel speeds, and the change of the four energy and
    momentum figures (:func:`energy_panel`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = res.t
    fig, axs = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for ax, (name, label, legend) in zip(axs.flat, STATE_PANELS):
        y = res.series(name)
        labels = legend or [f"VSCMG {i + 1}" for i in range(y.shape[1])]
        for j in range(y.shape[1]):
            ax.plot(t, y[:, j], label=labels[j])
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        _legend_above(ax)
    energy_panel(axs.flat[5], res, not_conserved, scales)
    for ax in axs[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or f"{res.meta.get('scenario', '')}: {res.steps} RK4 steps of {res.dt:g} s")
    fig.tight_layout(h_pad=0.5)
    save_figure(fig, path, dpi=110)  # whole or not at all; closes fig


def energy_labels(not_conserved: dict[str, str | None] | None,
                  scales: dict[str, float] | None) -> dict[str, str]:
    """Each figure's legend entry: "drift" when the scenario conserves it, "not conserved" when it does
    not (``not_conserved``: :func:`vscmg.sim.conserved.not_conserved`; None: every figure's change is
    called a change), and what it is divided by (``scales``: :func:`vscmg.sim.conserved.drift_scales`;
    None: :data:`LARGEST_OVER_RUN`)."""
    out = {}
    for k in ENERGY_NAMES:
        if not_conserved is None:
            kind = "change"
        else:
            kind = "drift" if not_conserved.get(k) is None else "not conserved"
        of = LARGEST_OVER_RUN if scales is None else f"{scales[k]:.4g}, {SCALE_MEANING[k]}"
        out[k] = f"{k}: {kind}; scale {of}"
    return out


def energy_panel(ax, res: SimResult, not_conserved: dict[str, str | None] | None = None,
                 scales: dict[str, float] | None = None) -> dict[str, str]:
    """The change |q - q0| of the four energy and momentum figures, each divided by its scale, on a log
    axis: solid and named "drift" when the scenario conserves the figure, dashed and marked "not
    conserved" when it does not (:func:`energy_labels`). Returns the labels drawn."""
    labels = energy_labels(not_conserved, scales)
    t = res.t
    for k in ENERGY_NAMES:
        e = res.energy[k]
        if scales is None:
            mag = np.abs(e) if np.ndim(e) == 1 else np.linalg.norm(e, axis=1)
            scale = float(np.nanmax(mag)) if np.any(np.isfinite(mag)) else 0.0
        else:
            scale = scales[k]
        d = drift(e, scale)[1:]
        conserved = not_conserved is not None and not_conserved.get(k) is None
        exact = " (exactly 0)" if not np.any(d) else ""
        labels[k] += exact
        # a figure that is exact throughout is drawn at the round-off level; isolated exact zeros are
        # left out (a gap of one sample) rather than drawn as spikes down to the axis floor
        y = np.full_like(d, ROUND_OFF) if exact else np.where(d > 0, d, np.nan)
        ax.semilogy(t[1:], y, label=labels[k], linestyle="-" if conserved or not_conserved is None else "--")
    ax.set_ylabel("change |q - q0| / scale [-]")
    ax.grid(True, which="both", alpha=0.3)
    _legend_above(ax, ncol=1)
    return labels


def _legend_above(ax, ncol: int | None = None) -> None:
    """The legend in a row above the axes, where it hides no curve."""
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=ncol or max(len(handles), 1),
              frameon=False, borderaxespad=0.2, handlelength=1.5, columnspacing=1.0)
