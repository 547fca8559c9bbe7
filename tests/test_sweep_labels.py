"""Sweep plots speak to people: axes carry a name and a unit, not the internal key."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from vscmg.sweep import summary  # noqa: E402
from vscmg.sweep.labels import label  # noqa: E402
from vscmg.sweep.spec import load_sweep  # noqa: E402

from conftest import ROOT  # noqa: E402


@pytest.mark.parametrize("key,text", [
    ("vscmg[0].U_s", "device 1 static imbalance U_s [kg m]"),
    ("vscmg[*].Omega", "every device's wheel speed Omega [rad/s]"),
    ("vscmg[2].rGB_B[1]", "device 3 gimbal position rGB_B[1] [m]"),
    ("hub.omega_BN_BInit[2]", "initial body rate omega_BN_BInit[2] [rad/s]"),
    ("pyramid.skew_deg", "pyramid skew angle [deg]"),
    ("slew.duration", "slew duration [s]"),
    ("integrator.dt", "integrator step dt [s]"),
    ("slew.objective", "objective [N^2 m^2 s]"),
    ("jitter.pointing_peak_rad", "peak pointing jitter [rad]"),
    ("jitter.wheel_line[0]", "body-rate jitter at wheel 1's spin frequency [rad/s]"),
    ("final.sigma_BN[2]", "final sigma_BN[2] [-]"),
    ("drift.totRotEnergy", "largest change of totRotEnergy / its scale [-]"),
    ("some.column", "some.column"),
])
def test_labels(key, text):
    assert label(key) == text


def _axis_texts(fig) -> list[str]:
    return [t for ax in fig.axes for t in (ax.get_xlabel(), ax.get_ylabel()) if t]


def test_the_trade_plot_names_its_axes_with_units():
    sweep = load_sweep(ROOT / "examples" / "sweeps" / "slew_skew_trade.toml")
    rows = [{"case": i, "status": "ok", "pyramid.skew_deg": x, "slew.objective": 1.0 + x / 100,
             "slew.success": 1.0, "slew.iterations": 20.0 + i, "slew.solve_s": 0.5} for i, x in
            enumerate((40.0, 50.0, 60.0))]
    fig = summary._plot_trade(plt, sweep, rows)
    texts = _axis_texts(fig)
    plt.close(fig)
    assert "pyramid skew angle [deg]" in texts and "objective [N^2 m^2 s]" in texts
    assert not any("pyramid.skew_deg" in t or "slew.objective" in t for t in texts)
    assert all("[" in t for t in texts if t != "IPOPT iterations")


def test_the_scatter_plot_names_its_axes_with_units():
    sweep = load_sweep(ROOT / "examples" / "sweeps" / "jitter_monte_carlo.toml")
    sweep.summary = {"x": "vscmg[0].Omega", "y": "jitter.rate_peak", "color": "vscmg[0].U_s"}
    rows = [{"case": i, "status": "ok", "vscmg[0].Omega": 200.0 + i, "vscmg[0].U_s": 1e-3 * (i + 1),
             "jitter.rate_peak": 1e-5 * (i + 1)} for i in range(4)]
    fig = summary._plot_scatter(plt, sweep, rows)
    texts = _axis_texts(fig)
    plt.close(fig)
    assert "device 1 wheel speed Omega [rad/s]" in texts and "peak body-rate jitter [rad/s]" in texts
    assert "device 1 static imbalance U_s [kg m]" in texts  # the colour bar
