"""Multi-start slews and the singularity report.

The reference problem's documented guess (eigen-axis, quintic profile) stops at a local optimum,
7.5650918688 N^2 m^2 s (IPOPT 3.14.19, MUMPS 5.8.2; the value the issue reports); other kinds of start
reach lower ones. The multi-start must find a lower optimum, keep every end condition and bound, and
give the same answer when run again. The singularity report's time below a threshold is checked
against a piecewise-linear signal whose answer is known in closed form.
"""

from __future__ import annotations

import numpy as np
import pytest

from vscmg.codegen import compiler_available
from vscmg.ocp import MultipleShooting, load_problem, manipulability_bound
from vscmg.ocp.guess import start_specs
from vscmg.ocp.solution import time_below
from vscmg.codegen import Backend

from ocp_common import PROBLEM, slew_fixtures

needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler: the compiled backend is tested")

DOCUMENTED = 7.5650918688  # [N^2 m^2 s] the documented guess's optimum (issue 11; test_ocp_solve)
TOL = 1e-8  # end conditions and bounds at the nodes, as for single starts

problem, method, best = slew_fixtures(PROBLEM, "best", starts=3)


def test_start_kinds_differ_and_are_fixed():
    a, b = start_specs(9), start_specs(9)
    assert a == b and len({s.name for s in a}) == 9
    assert a[0].name.startswith("eigen-axis quintic") and a[0].kind == "eigen-axis"
    assert {s.kind for s in a} == {"eigen-axis", "steered"} and any(s.long_way for s in a)
    assert {s.shape for s in a} >= {"quintic", "cubic", "sine"}
    assert any(s.null_gain > 0 for s in a) and any(s.null_gain < 0 for s in a)
    assert not any(s.long_way for s in start_specs(12, long_way_possible=False))


@needs_cc
def test_multi_start_beats_the_documented_guess(best):
    assert best.success and len(best.starts) == 3
    first = best.starts[0]
    assert first.name.startswith("eigen-axis quintic") and first.objective == pytest.approx(DOCUMENTED, rel=1e-6)
    assert best.objective < DOCUMENTED * (1 - 0.02)  # the issue: a better optimum about 2.5 % lower exists
    assert best.guess != first.name
    assert sum(r.best for r in best.starts) == 1
    assert best.reached_best == sum(r.reached_best for r in best.starts) >= 1
    assert min(r.objective for r in best.starts if r.success) == best.objective


@needs_cc
def test_multi_start_optimum_is_feasible(best):
    assert max(best.end_condition_errors().values()) <= TOL
    assert max(best.bound_excess().values()) <= TOL
    assert best.gap <= TOL


@needs_cc
def test_multi_start_gives_the_same_solution_twice(method, problem, best):
    built = method.transcriptions
    again = method.solve(problem, starts=3, progress=False, workers=1)  # another thread count, too
    assert method.transcriptions == built  # the NLP is built once
    assert again.objective == best.objective and again.guess == best.guess
    assert np.array_equal(again.x, best.x) and np.array_equal(again.u, best.u)
    assert [r.objective for r in again.starts] == [r.objective for r in best.starts]


@needs_cc
def test_summary_lists_every_start(best):
    s = best.summary()
    assert len(s["starts"]) == 3 and s["starts_reached_best"] == best.reached_best
    for r in s["starts"]:
        assert set(r) >= {"name", "status", "objective", "iterations", "reached_best"}


def test_multi_start_rejects_a_guess_and_bad_counts(problem):
    method = MultipleShooting(Backend.CASADI)
    with pytest.raises(ValueError, match="multi-start"):
        method.solve(problem, starts=2, guess=method.initial_guess(problem))
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="starts"):
            method.solve(problem, starts=bad)


def test_time_below_is_exact_on_a_linear_signal():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    v = np.array([1.0, -1.0, -1.0, 3.0])  # below 0 from 0.5 to 2.25
    assert time_below(t, v, 0.0) == pytest.approx(1.75, abs=1e-15)
    assert time_below(t, v, 5.0) == pytest.approx(3.0) and time_below(t, v, -2.0) == 0.0


@needs_cc
def test_singular_optimum_is_reported(best):
    s = best.singularity(1e-3)
    assert s["singular"] and s["manipulability_min"] < 1e-6 and s["time_below"] > 1.0
    assert s["manipulability_min"] == pytest.approx(best.manipulability().min())
    assert "singular gimbal array" in best.singularity_warning(1e-3)


@needs_cc
def test_bounded_optimum_is_not_reported_singular(method, problem):
    sol = method.solve(problem.with_constraint(manipulability_bound(0.1)), progress=False)
    assert sol.success
    s = sol.singularity(0.05)
    assert not s["singular"] and s["time_below"] == 0.0 and sol.singularity_warning(0.05) is None


@needs_cc
def test_multi_start_on_a_dask_client_matches_the_threads(method):
    """The starts as Dask tasks (an in-process cluster here) give the same answers as the threads
    (the small minimum-time problem: fast)."""
    from distributed import Client, LocalCluster

    from ocp_common import ROOT

    small = load_problem(ROOT / "examples" / "problems" / "reaction_wheel_mintime.toml")
    threads = method.solve(small, starts=2, progress=False)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        tasks = method.solve(small, starts=2, client=client, progress=False)
    assert [r.objective for r in tasks.starts] == [r.objective for r in threads.starts]
    assert tasks.duration == threads.duration and tasks.reached_best == threads.reached_best == 2
