"""The global search with a free duration (vscmg.ocp.search): the duration is searched as part of the
multi-start, and the answer is an optimum of the path-bounded NLP at the duration it reports.

Reference values (none is this search's own output):

* the reference slew on 50 intervals (a 40 s slew on 0.8 s intervals, as the fixed 20 s slew's screen:
  half the work of the file's 100, so that the search takes seconds) with no time weight over [4, 40] s:
  its torque cost cannot rise with the duration in continuous time (a slew that ends early can rest),
  so the search should end at the bound, 40 s, below 7.400102029 N^2 m^2 s, the best 20 s slew
  (a slew of the free problem) of two direct solves on this grid: the steered cubic and sine starts with
  null-motion gain -3 (7.400102029 and 15.1185074), which reach the path-bounded reference optimum on
  the file's grid (tests/test_ocp_search.py);
* a time weight: the reaction-wheel slew's piecewise-constant double integrator, whose optimum over
  the duration is computed in numpy without the NLP (tests/test_ocp_free_time.py): an interior duration,
  none of the durations the search screens at.
"""

from __future__ import annotations

import json

import pytest

from vscmg.codegen import Backend, compiler_available
from vscmg.ocp import MultipleShooting, load_problem
from vscmg.ocp.search import global_search, search_starts, SearchSettings

from ocp_common import PROBLEM, TEST_OPT
from test_ocp_free_time import PROBLEM as RW, RK4_TOL, discrete_optimum

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler: the compiled backend is tested")

AT_20 = 7.400102029  # [N^2 m^2 s] 50 intervals: the best of two direct 20 s solves (module docstring)
INTERVALS = 50
PATH_RTOL = 1e-7  # relative: IPOPT's tolerance is 1e-8, and the tests' -O1 build may land a few ulps apart
ENDS = 1e-8  # end conditions, shooting gaps and bounds: IPOPT's constraint tolerance


@pytest.fixture(scope="module")
def method():
    return MultipleShooting(Backend.COMPILED, opt=TEST_OPT)  # the default: path bounds inside the intervals


@pytest.fixture(scope="module")
def free():
    return load_problem(PROBLEM).replace(duration="free", duration_min=4.0, duration_max=40.0, time_weight=0.0,
                                         intervals=INTERVALS)


@pytest.fixture(scope="module")
def found(method, free):
    return global_search(method, free, progress=False)


def test_no_time_weight_ends_at_the_longest_duration(found):
    assert found.success and found.duration == pytest.approx(40.0, rel=1e-6)
    assert found.objective <= AT_20 * (1 + PATH_RTOL)
    assert max(found.end_condition_errors().values()) <= ENDS and found.gap <= ENDS
    assert max(found.bound_excess().values()) <= ENDS and found.substep_excess <= ENDS


def test_the_optimum_is_the_path_bounded_nlps_at_its_duration(method, found):
    """Not an optimum of the relaxed NLP (bounds at the nodes only): solved again on the path-bounded NLP
    it came from (the free one, or the fixed one at the duration found), warm-started from itself (primal
    and dual), it stays where it is."""
    free_nlp = found.w.size == method.transcribe(found.requested)[0].nw  # the duration a variable of it
    again = method.solve(found.requested if free_nlp else found.problem, warm_start=found, progress=False)
    assert again.success and again.iterations <= 5
    assert again.objective == pytest.approx(found.objective, rel=PATH_RTOL)
    assert found.problem.duration == pytest.approx(found.duration, rel=1e-12) and not found.problem.free_duration


def test_the_report_says_what_was_screened_refined_and_polished(found, free):
    s = found.search
    assert s.relaxed and s.polished == len(found.starts) >= SearchSettings().polish + 1
    assert any("duration free" in r.name for r in found.starts)  # the free polish from the best polished slew
    screened = {st.duration for st in search_starts(free, SearchSettings())}
    assert {o.duration for o in s.screen_optima} <= screened  # screened at fixed durations
    assert all(4.0 <= o.duration <= 40.0 for o in s.relaxed_optima + s.optima)
    assert s.optima[0].objective == found.objective and found.guess in s.optima[0].starts
    assert "unchanged over the last" in s.stop or "screened" in s.stop
    assert found.requested.replace(duration=free.duration) == free and found.summary()["duration_free"] is True
    assert json.dumps(found.summary()["search"])


@pytest.fixture(scope="module")
def weighted():
    p = load_problem(RW)
    return p.replace(time_weight=1e-3, duration_max=200.0, duration=40.0)


@pytest.mark.parametrize("path_bounds", [True, False])
def test_a_time_weight_moves_the_duration_off_the_screened_ones(method, weighted, path_bounds):
    """The free solve from the best fixed-duration slew (polished, or refined with the bounds at the nodes
    only): the optimum is interior, at none of the screened durations."""
    method = method if path_bounds else method.node_bounded()
    sol = global_search(method, weighted, progress=False)
    assert any("duration free" in r.name for r in sol.starts)
    T_ref = discrete_optimum(weighted.intervals, weighted.time_weight)
    screened = sorted({st.duration for st in search_starts(weighted, SearchSettings())})
    assert all(abs(d - T_ref) > 0.1 * T_ref for d in screened)  # the screens alone cannot land on it
    assert sol.success and sol.duration == pytest.approx(T_ref, rel=10 * RK4_TOL)  # as tests/test_ocp_free_time.py
    again = global_search(method, weighted, progress=False)
    assert (again.objective, again.duration) == (sol.objective, sol.duration)  # the same answer every run
