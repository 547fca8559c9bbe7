"""The jitter figures on signals whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from vscmg.sweep import figures as fig


def test_wheel_lines_recover_tone_amplitudes():
    t = np.arange(2000) * 1e-3  # 2 s at 1 kHz
    rng = np.random.default_rng(0)
    a = np.array([[1e-3, 0, 0], [0, 2e-4, 3e-4]])
    f = np.array([37.3, 81.9])
    y = 1e-2 + 5e-3 * t[:, None] + 1e-3 * t[:, None] ** 2  # a quadratic trend
    for k in range(2):
        y = y + np.outer(np.cos(2 * np.pi * f[k] * t + 0.7 * k), a[k])
    y = y + 1e-7 * rng.normal(size=y.shape)
    got = fig.wheel_lines(y, t, f)
    np.testing.assert_allclose(got, np.linalg.norm(a, axis=1), rtol=1e-3)
    # too few turns in the run: not measured
    assert np.isnan(fig.wheel_lines(y[:20], t[:20], f)).all()
    # two wheels closer than the resolution share one fit and one amplitude
    close = fig.wheel_lines(y, t, np.array([37.3, 37.4]))
    assert close[0] == close[1] == pytest.approx(1e-3, rel=3e-2)  # fitted 0.05 Hz off the tone


def test_spectrum_amplitude_and_principal_angle():
    dt = 1e-3
    t = np.arange(1000) * dt
    y = np.stack([2e-3 * np.sin(2 * np.pi * 50 * t), np.zeros_like(t), np.zeros_like(t)], axis=1)
    f, amp = fig.amplitude_spectrum(y, dt)
    k = int(np.argmax(amp))
    assert f[k] == pytest.approx(50.0) and amp[k] == pytest.approx(2e-3, rel=1e-2)
    pooled = fig.pooled(f, amp, 10, 100.0)
    assert pooled.shape == (10,) and pooled[5] == pytest.approx(amp[k])
    # a small rotation about b3 by phi: the principal angle is phi, to full precision
    for phi in (1e-9, 1e-4, 2.0):
        s_b = np.array([[0.0, 0.0, np.tan(phi / 4)]])
        assert fig.principal_angle(s_b, np.zeros((1, 3)))[0] == pytest.approx(phi, rel=1e-12)


def test_detrend_removes_the_polynomial_only():
    t = np.linspace(0, 1, 500)
    tone = 1e-6 * np.sin(2 * np.pi * 20 * t)
    y = (3 + 2 * t - 7 * t ** 2 + tone)[:, None]
    r = fig.detrend(y, t, 2)[:, 0]
    assert np.max(np.abs(r - tone)) < 5e-8
