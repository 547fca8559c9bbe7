"""The slew plot's scaling rules: panels follow their data, bounds are lines only when near it, the
title names the problem, not its path."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from vscmg.ocp.plot import _view, problem_name  # noqa: E402


def test_a_far_bound_does_not_stretch_the_panel():
    fig, ax = plt.subplots()
    _view(ax, [-1.5, 0.3, 1.5], (-20.0, 20.0), "N m")
    lo, hi = ax.get_ylim()
    assert -2.0 < lo < -1.5 and 1.5 < hi < 2.0
    assert not [line for line in ax.lines if len(line.get_ydata())]  # no bound line drawn
    assert any("off scale" in t for t in ax.get_legend_handles_labels()[1])
    plt.close(fig)


def test_a_near_bound_is_drawn_and_in_view():
    fig, ax = plt.subplots()
    _view(ax, [-0.9, 0.95], (-1.0, 1.0), "rad/s")
    lo, hi = ax.get_ylim()
    assert lo < -1.0 and hi > 1.0
    drawn = sorted(float(line.get_ydata()[0]) for line in ax.lines if len(line.get_ydata()))
    assert drawn == [-1.0, 1.0]
    assert not any("off scale" in t for t in ax.get_legend_handles_labels()[1])
    plt.close(fig)


def test_title_uses_the_problem_name():
    assert problem_name("examples/problems/slew_pyramid.toml") == "slew_pyramid"
    assert problem_name("/a/b/slew_pyramid.toml (skew 50.0)") == "slew_pyramid (skew 50.0)"
    assert problem_name("<memory>") == "<memory>"
