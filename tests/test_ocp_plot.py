"""The slew plot's rules: panels follow their data (a flat one gets a readable scale), bounds are lines
only when near it and are named in the legend, coinciding traces are found, legends sit beside the
panels, the title is not clipped, angles are in deg, the attitude error is linear, the manipulability
axis reaches the flown minimum; the title names the problem, not its path."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from vscmg.codegen import Backend  # noqa: E402
from vscmg.ocp import MultipleShooting, load_problem, replay  # noqa: E402
from vscmg.ocp.plot import _view, coinciding, problem_name, slew_figure  # noqa: E402

from ocp_common import ROOT  # noqa: E402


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


def test_an_all_zero_panel_gets_a_readable_scale_not_1e_13():
    fig, ax = plt.subplots()
    _view(ax, np.zeros(50), (), "N m")
    lo, hi = ax.get_ylim()
    assert lo < 0 < hi and hi - lo >= 1.0
    fig.canvas.draw()
    assert ax.yaxis.get_offset_text().get_text() == ""  # no "1e-13" above the axis
    plt.close(fig)


def test_a_drawn_bound_is_named_in_the_legend():
    fig, ax = plt.subplots()
    _view(ax, [-0.9, 0.95], (-1.0, 1.0), "rad/s")
    assert "bound -1, 1 rad/s" in ax.get_legend_handles_labels()[1]
    plt.close(fig)


def test_coinciding_traces_are_found():
    t = np.linspace(0.0, 1.0, 50)
    cols = np.column_stack([np.sin(t), np.zeros(50), np.sin(t) + 1e-6, np.zeros(50), np.cos(t)])
    assert coinciding(cols) == {2: 0, 3: 1}
    assert coinciding(np.column_stack([np.sin(t), np.sin(t) + 0.05])) == {}


@pytest.fixture(scope="module")
def figure():
    """A small slew (one reaction wheel, its gimbal held: flat panels; the CasADi VM), flown, and its figure."""
    problem = load_problem(ROOT / "examples" / "problems" / "reaction_wheel_mintime.toml")
    sol = MultipleShooting(Backend.CASADI).solve(problem, progress=False)
    flown = replay(sol.problem, sol, substeps=10)
    fig = slew_figure(sol, flown)
    fig.canvas.draw()
    yield fig, sol, flown
    plt.close(fig)


def test_legends_do_not_cover_data_and_the_title_is_not_clipped(figure):
    fig, _, _ = figure
    r = fig.canvas.get_renderer()
    W, H = fig.bbox.width, fig.bbox.height
    for ax in fig.axes:
        leg = ax.get_legend().get_window_extent(r)
        assert leg.x0 >= ax.bbox.x1 - 1  # beside its panel, not over it
        assert leg.x1 <= W + 1
        for other in fig.axes:
            assert not leg.overlaps(other.bbox)
    title = fig._suptitle.get_window_extent(r)
    assert 0 <= title.x0 and title.x1 <= W and 0 <= title.y0 and title.y1 <= H


def test_angles_in_deg_the_attitude_error_linear_the_manipulability_limits_from_the_flown_data(figure):
    fig, sol, flown = figure
    labels = {ax.get_ylabel(): ax for ax in fig.axes}
    gamma = labels["gimbal angle gamma [deg]"]
    err = labels["attitude error to target [deg]"]
    assert err.get_yscale() == "linear"
    lo, hi = err.get_ylim()
    assert lo <= 0.0 and hi >= 30.0  # 30 deg to 0, linear: the whole slew in view
    top = max(abs(float(np.degrees(sol.series("gamma")).max())), abs(float(np.degrees(sol.series("gamma")).min())))
    assert max(abs(v) for v in gamma.get_ylim()) >= top
    m = labels["manipulability det(A A^T) [-]"]
    assert m.get_ylim()[0] <= max(flown.manipulability().min(), 1e-12)


def test_the_plot_evaluates_the_manipulability_numerically_not_one_symbolic_build_per_sample(figure, monkeypatch):
    import vscmg.ocp.problem as problem_module

    _, sol, flown = figure
    builds = []
    symbolic = problem_module.manipulability

    def counted(x, sc):
        builds.append(1)
        return symbolic(x, sc)

    monkeypatch.setattr(problem_module, "manipulability", counted)
    flown.meta.pop("manipulability", None)
    plt.close(slew_figure(sol, flown))
    samples = sol.t.size + flown.t.size
    assert samples > 200 and 1 <= len(builds) <= 4  # one Function per series, mapped over its samples
