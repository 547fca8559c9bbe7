"""The figures a case reports: plain numbers (and one spectrum) computed from logged trajectories.

* ``final_state``: every state entry at the final time, ``final.<state name>`` (docs/notation.md).
* ``drift``: the largest drift over the run of each energy/momentum figure against its scale,
  ``drift.<name>`` = max_t |q(t) - q(0)| / scale (norms for vectors; the scale: the sum of the
  magnitudes of the bodies' terms, :func:`vscmg.sim.conserved.drift_scales`), as ``vscmg simulate``
  reports it.
* ``jitter``: the case against its reference case (same time grid; typically the same spacecraft with
  balanced wheels). The attitude error is the rotation of the case's attitude relative to the
  reference's (4 sigma_BR, a rotation vector for small angles), the rate error omega_BN_B -
  omega_BN_B(reference).

  - ``jitter.attitude_error_peak_rad``, ``jitter.rate_error_peak`` [rad/s]: their peaks, as they are.
  - ``jitter.pointing_peak_rad``, ``jitter.pointing_rms_rad``: the pointing jitter, the attitude error
    less its quadratic trend (least squares), and ``jitter.rate_peak``, ``jitter.rate_rms``: the
    body-rate jitter, the rate error less its linear trend. Drift is what the trend holds, jitter the rest.
  - ``jitter.wheel_line[i]`` [rad/s]: the amplitude of the rate error at device i's spin frequency
    |Omega_i| / 2 pi (mean over the run), from one least-squares fit of every device's tone with the
    trend (root-sum-square over the three axes; NaN for a wheel that turns fewer than twice in the
    run, see :func:`wheel_lines`); ``jitter.wheel_line_max`` the largest.
  - the amplitude spectrum of the rate error (linear trend removed, Hann window, amplitude-corrected,
    root-sum-square over the axes): its peak ``jitter.rate_peak_hz``, ``jitter.rate_peak_amp`` [rad/s],
    and the spectrum itself max-pooled into ``spectrum_bins`` bins from 0 to ``spectrum_max_hz``
    (default the Nyquist frequency of the logged samples), ``jitter.rate_spectrum`` (bin width
    ``jitter.spectrum_df_hz``).
"""

from __future__ import annotations

import numpy as np

from vscmg.sim.conserved import drift as drift_of
from vscmg.sim.simulator import ENERGY_NAMES, SimResult


def final_state(res: SimResult) -> dict:
    names = res.layout.state_names()
    return {f"final.{n}": float(v) for n, v in zip(names, res.x[-1])}


def drift(res: SimResult, scales: dict[str, float]) -> dict:
    """``scales``: :func:`vscmg.sim.conserved.drift_scales` of the case."""
    return {f"drift.{k}": float(np.max(drift_of(res.energy[k], scales[k]))) for k in ENERGY_NAMES}


def mrp_relative(s_bn: np.ndarray, s_rn: np.ndarray) -> np.ndarray:
    """sigma_BR from sigma_BN and sigma_RN, row by row (Schaub and Junkins, MRP subtraction)."""
    b2 = np.sum(s_bn * s_bn, axis=1, keepdims=True)
    r2 = np.sum(s_rn * s_rn, axis=1, keepdims=True)
    num = (1 - r2) * s_bn - (1 - b2) * s_rn + 2 * np.cross(s_bn, s_rn)
    den = 1 + r2 * b2 + 2 * np.sum(s_rn * s_bn, axis=1, keepdims=True)
    return num / den


def principal_angle(s_bn: np.ndarray, s_rn: np.ndarray) -> np.ndarray:
    """Principal rotation angle [rad] between two attitudes, in [0, pi], accurate for small angles."""
    phi = 4 * np.arctan(np.linalg.norm(mrp_relative(s_bn, s_rn), axis=1))
    return np.where(phi > np.pi, 2 * np.pi - phi, phi)


def amplitude_spectrum(y: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum of the columns of y (trend removed, Hann window), RSS over columns.

    A sinusoid of amplitude A at a bin frequency shows as A.
    """
    n = y.shape[0]
    t = np.arange(n)
    if n >= 2:
        coef = np.polyfit(t, y, 1)
        y = y - (np.outer(t, coef[0]) + coef[1])
    w = np.hanning(n) if n > 2 else np.ones(n)
    Y = np.fft.rfft(y * w[:, None], axis=0)
    amp = 2 * np.abs(Y) / max(np.sum(w), 1e-300)
    amp[0] /= 2
    f = np.fft.rfftfreq(n, dt)
    return f, np.sqrt(np.sum(amp ** 2, axis=1))


def pooled(f: np.ndarray, a: np.ndarray, bins: int, fmax: float) -> np.ndarray:
    """Max of ``a`` over each of ``bins`` equal bins of [0, fmax] (0 where a bin holds no frequency)."""
    edges = np.linspace(0.0, fmax, bins + 1)
    idx = np.searchsorted(edges, f, side="right") - 1
    out = np.zeros(bins)
    ok = (idx >= 0) & (idx < bins) & (f <= fmax)
    np.maximum.at(out, idx[ok], a[ok])
    return out


def detrend(y: np.ndarray, t: np.ndarray, degree: int) -> np.ndarray:
    """y less its least-squares polynomial trend of ``degree`` in t (column by column)."""
    if y.shape[0] <= degree + 1:
        return y - y.mean(axis=0)
    tn = (t - t[0]) / max(t[-1] - t[0], 1e-300) * 2 - 1
    V = np.vander(tn, degree + 1)
    coef, *_ = np.linalg.lstsq(V, y, rcond=None)
    return y - V @ coef


MIN_CYCLES = 2.0
"""A wheel's line is measured only when the run holds at least this many turns of it (NaN otherwise)."""


def wheel_lines(y: np.ndarray, t: np.ndarray, freqs_hz: np.ndarray) -> np.ndarray:
    """Amplitude of each tone ``freqs_hz`` in the columns of y (root-sum-square over the columns).

    One least-squares fit of every tone with a quadratic trend. Tones closer together than the run's
    resolution 1 / T cannot be told apart: they are fitted as one tone (at their mean frequency) and
    each gets that amplitude. A tone with fewer than :data:`MIN_CYCLES` turns in the run is NaN.
    """
    n = y.shape[0]
    tn = t - t[0]
    T = float(tn[-1]) if n > 1 else 0.0
    out = np.full(len(freqs_hz), np.nan)
    order = [i for i in np.argsort(freqs_hz) if freqs_hz[i] * T >= MIN_CYCLES]
    groups: list[list[int]] = []
    for i in order:
        if groups and freqs_hz[i] - freqs_hz[groups[-1][-1]] < 1.0 / T:
            groups[-1].append(i)
        else:
            groups.append([i])
    if not groups or n <= 3 + 2 * len(groups):
        return out
    cols = [np.ones(n), tn, tn ** 2]
    for g in groups:
        w = 2 * np.pi * float(np.mean(freqs_hz[g]))
        cols += [np.cos(w * tn), np.sin(w * tn)]
    A = np.stack(cols, axis=1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    for j, g in enumerate(groups):
        c, s = coef[3 + 2 * j], coef[4 + 2 * j]
        out[g] = float(np.sqrt(np.sum(c ** 2 + s ** 2)))
    return out


def jitter(res: SimResult, ref: SimResult, bins: int = 128, fmax: float | None = None) -> dict:
    if res.t.shape != ref.t.shape or not np.array_equal(res.t, ref.t):
        raise ValueError("the case and its reference case were logged on different time grids")
    t = res.t
    rot = 4 * mrp_relative(res.series("sigma_BN"), ref.series("sigma_BN"))  # rotation vector, small angles
    ang = principal_angle(res.series("sigma_BN"), ref.series("sigma_BN"))
    dw = res.series("omega_BN_B") - ref.series("omega_BN_B")
    pj = np.linalg.norm(detrend(rot, t, 2), axis=1)
    rj = np.linalg.norm(detrend(dw, t, 1), axis=1)
    dt_log = float(t[1] - t[0]) if t.size > 1 else res.dt
    # the spectrum wants evenly spaced samples: drop a trailing partial sample (steps % log_every)
    even = np.isclose(np.diff(t), dt_log, rtol=1e-9, atol=0.0)
    n_even = int(np.argmin(even)) + 1 if not even.all() else t.size
    f, amp = amplitude_spectrum(dw[:n_even], dt_log)
    nyq = 0.5 / dt_log
    fmax = nyq if fmax is None else float(fmax)
    k = 1 + int(np.argmax(amp[1:])) if amp.size > 1 else 0
    spin_hz = np.abs(np.mean(res.series("Omega"), axis=0)) / (2 * np.pi)
    lines = wheel_lines(dw, t, spin_hz)
    out = {
        "jitter.attitude_error_peak_rad": float(np.max(ang)),
        "jitter.rate_error_peak": float(np.max(np.linalg.norm(dw, axis=1))),
        "jitter.pointing_peak_rad": float(np.max(pj)),
        "jitter.pointing_rms_rad": float(np.sqrt(np.mean(pj ** 2))),
        "jitter.rate_peak": float(np.max(rj)),
        "jitter.rate_rms": float(np.sqrt(np.mean(rj ** 2))),
    }
    for i, a in enumerate(lines):
        out[f"jitter.wheel_line[{i}]"] = float(a)
    out["jitter.wheel_line_max"] = float(np.nanmax(lines)) if np.isfinite(lines).any() else float("nan")
    out.update({
        "jitter.rate_peak_hz": float(f[k]),
        "jitter.rate_peak_amp": float(amp[k]),
        "jitter.spectrum_df_hz": fmax / bins,
        "jitter.rate_spectrum": pooled(f, amp, bins, fmax).tolist(),
    })
    return out
