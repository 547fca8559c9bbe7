"""The global search (vscmg.ocp.search): it reaches the best known optimum, says what it found and why it
stopped; the minimum-time objective; a duration below the minimum time is diagnosed.

Reference values (none is this search's own output):

* the reference problem's best known optimum, 6.5596806087 N^2 m^2 s: issue 20, a 32-start plain
  multi-start on the full grid (the steered sine start with null-motion gain -2); the search may find
  a lower one, never a higher one. The figure holds the bounds at the nodes, so the method here does too
  (``substep_bounds=False``).
* a problem not in the repository (75 deg about (0.3, -0.5, 0.8) in 20 s, the reference spacecraft and
  limits): 9.0983041 N^2 m^2 s, the best of an exhaustive run, every one of the search's 48 starts
  solved directly on the full grid (500 iterations each; 7 of them reach it).
* the reference problem with the path bounds held inside the intervals too (the default NLP):
  6.7269571430 N^2 m^2 s, the steered cubic and sine starts with null-motion gain -3 solved directly on
  the full grid (500 iterations; docs/slew.md). The search screens and refines on the NLP bounded at the
  nodes and polishes on this one; it may find a lower optimum, never a higher one.
* the seed's three devices (examples/problems/seed3_slew30.toml, 30 deg about (1, 1, 1) in 30 s):
  0.39720275 N^2 m^2 s, the best of an exhaustive run (0.397202746): every one of the search's 48 starts taken by
  nine routes (screened on the coarse grid with the bounds at the nodes and along the path, solved
  directly on the full grid on both NLPs, each screen refined on both and the relaxed refinements
  polished); only the path-bounded screens of the steered quintic with null gains +4 and +6, refined,
  reach it. The search's screen with the bounds at the nodes alone stops at 0.6892.
* minimum time: the reaction-wheel problem's bang-bang time sqrt(4 theta I / tau_max) (closed form,
  tests/test_ocp_free_time.py), and for the reference slew the issue's fixed 6.55 s slew that solves
  (so the minimum is at most 6.55 s, below the weighted objective's 6.5686 s).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from vscmg.codegen import Backend, compiler_available
from vscmg.ocp import MultipleShooting, load_problem
from vscmg.ocp.search import SearchSettings, global_search, resample, search_starts
from vscmg.ocp.guess import Trajectory

from ocp_common import PROBLEM, ROOT, TEST_OPT
from cli_support import run_main as run_cli

needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler: the compiled backend is tested")

BEST_KNOWN = 6.5596806087  # [N^2 m^2 s] issue 20: 32 starts on the full grid
OTHER_BEST = 9.0983041  # [N^2 m^2 s] the exhaustive run's best of the problem not in the repository
PATH_BEST = 6.7269571430  # [N^2 m^2 s] the path-bounded NLP: two starts solved directly on the full grid
SEED3 = ROOT / "examples" / "problems" / "seed3_slew30.toml"
SEED3_BEST = 0.39720275  # [N^2 m^2 s] the exhaustive run's best (module docstring), rounded up
PATH_RTOL = 1e-7  # relative: IPOPT's tolerance is 1e-8, and the tests' -O1 build may land a few ulps apart
RW = ROOT / "examples" / "problems" / "reaction_wheel_mintime.toml"
T_BANG = math.sqrt(4 * math.radians(30.0) * 20.1 / 0.1)  # [s] tests/test_ocp_free_time.py
RK4_TOL = 1e-6  # relative, as in tests/test_ocp_free_time.py


@pytest.fixture(scope="module")
def method():
    return MultipleShooting(Backend.COMPILED, opt=TEST_OPT, substep_bounds=False)


@pytest.fixture(scope="module")
def found(method):
    return global_search(method, load_problem(PROBLEM), progress=False)


@needs_cc
def test_the_default_search_reaches_the_best_known_optimum(found):
    assert found.success and found.objective <= BEST_KNOWN * (1 + 1e-9)
    assert max(found.end_condition_errors().values()) <= 1e-8 and found.gap <= 1e-8
    assert max(found.bound_excess().values()) <= 1e-8


@needs_cc
def test_the_report_names_the_optima_and_why_it_stopped(found):
    s = found.search
    assert s.optima[0].objective == found.objective and s.optima[0].count >= 1
    assert [o.objective for o in s.optima] == sorted(o.objective for o in s.optima)
    assert sum(o.count for o in s.optima) == sum(r.success for r in found.starts) == s.refined
    assert sum(o.count for o in s.screen_optima) + s.screen_failed == s.screened
    assert s.screen_intervals < s.intervals == 100 and s.refined <= SearchSettings().refine
    assert "unchanged over the last" in s.stop or "screened" in s.stop
    assert found.guess in s.optima[0].starts
    d = found.summary()["search"]
    assert d["optima"][0]["objective"] == found.objective and d["stop"] == s.stop
    assert json.dumps(d)  # JSON-ready


@needs_cc
def test_a_problem_not_in_the_repository(method):
    """As well as the exhaustive run (every start on the full grid), at a fraction of its work."""
    p = load_problem(PROBLEM)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    p = p.replace(sigma_BN_final=tuple(math.tan(math.radians(75.0) / 4) * axis))
    sol = global_search(method, p, progress=False)
    assert sol.success and sol.objective <= OTHER_BEST * (1 + 1e-7)


@pytest.fixture(scope="module")
def path_found():
    return global_search(MultipleShooting(Backend.COMPILED, opt=TEST_OPT), load_problem(PROBLEM), progress=False)


@needs_cc
def test_the_path_bounded_search_reaches_the_best_known_optimum(path_found):
    """The default NLP (bounds inside the intervals too): screened and refined on its relaxation, polished."""
    sol = path_found
    assert sol.success and sol.objective <= PATH_BEST * (1 + PATH_RTOL)
    assert max(sol.end_condition_errors().values()) <= 1e-8 and sol.gap <= 1e-8
    assert max(sol.bound_excess().values()) <= 1e-8 and sol.substep_excess <= 1e-8


@needs_cc
def test_the_path_bounded_report_names_the_relaxed_and_the_polished_optima(path_found):
    s = path_found.search
    second = s.path_search
    assert s.relaxed and s.polished >= SearchSettings().polish
    assert second is not None and not second.relaxed and 1 <= second.refined <= SearchSettings().path_refine
    assert len(path_found.starts) == s.polished + second.refined
    assert s.optima[0].objective == path_found.objective
    assert sum(o.count for o in s.optima) == sum(r.success for r in path_found.starts)
    assert sum(o.count for o in second.screen_optima) + second.screen_failed == second.screened
    assert sum(r.best for r in path_found.starts) == 1 and s.cpu_s > second.cpu_s > 0
    assert 1 <= len(s.relaxed_optima) <= s.refined <= SearchSettings().refine
    assert [o.objective for o in s.relaxed_optima] == sorted(o.objective for o in s.relaxed_optima)
    assert sum(o.count for o in s.screen_optima) + s.screen_failed == s.screened
    assert path_found.guess in s.optima[0].starts
    d = path_found.summary()["search"]
    assert d["relaxed"] is True and d["polished"] == s.polished and len(d["relaxed_optima"]) == len(s.relaxed_optima)
    assert d["path_search"]["screened"] == second.screened and d["path_search"]["path_search"] is None
    assert json.dumps(d)


@needs_cc
def test_the_seed_spacecraft_reaches_the_exhaustive_runs_best():
    """The second search, screened on the path-bounded NLP, finds what the relaxed screen misses."""
    sol = global_search(MultipleShooting(Backend.COMPILED, opt=TEST_OPT), load_problem(SEED3), progress=False)
    assert sol.success and sol.objective <= SEED3_BEST * (1 + PATH_RTOL)
    assert max(sol.bound_excess().values()) <= 1e-8 and sol.substep_excess <= 1e-8
    s = sol.search
    assert sol.guess in s.path_search.optima[0].starts  # the second search's
    assert s.relaxed_optima[0].objective > sol.objective * 1.5  # the relaxed screen's best is far off


@needs_cc
def test_the_relaxed_method_shares_the_library():
    """node_bounded(): the same method with the bounds at the nodes only, made once, compiling nothing more."""
    m = MultipleShooting(Backend.COMPILED, opt=TEST_OPT)
    p = load_problem(PROBLEM).replace(intervals=12)
    tr, _ = m.transcribe(p)
    relaxed = m.node_bounded()
    assert relaxed is m.node_bounded() and not relaxed.substep_bounds and relaxed.node_bounded() is relaxed
    before = m.compiles + relaxed.compiles
    tr_relaxed, _ = relaxed.transcribe(p)
    assert m.compiles + relaxed.compiles == before
    assert tr.path is not None and tr_relaxed.path is None and tr_relaxed.ng < tr.ng


def test_the_starts_cover_both_senses_and_every_profile():
    p = load_problem(PROBLEM)
    starts = search_starts(p, SearchSettings())
    assert starts == search_starts(p, SearchSettings())  # fixed order
    assert len({s.name for s in starts}) == len(starts) == SearchSettings().screen_max
    steered = [s.spec for s in starts if s.spec.kind == "steered"]
    assert {s.shape for s in steered} == {"cubic", "quintic", "sine"}
    assert any(s.null_gain > 0 for s in steered) and any(s.null_gain < 0 for s in steered)
    assert not any(s.spec.long_way for s in starts)  # the long way round never converged: left out
    kinds = [s.spec.kind for s in starts]
    assert kinds.index("eigen-axis") > max(k for k, kind in enumerate(kinds) if kind == "steered")  # last
    first_away = next(k for k, s in enumerate(starts) if s.spec.null_gain > 0)
    assert all(s.spec.null_gain <= 0 for s in starts[:first_away]) and first_away > 3  # towards singular first
    free = p.replace(duration="free", duration_min=4.0, duration_max=40.0)
    ds = sorted({s.duration for s in search_starts(free, SearchSettings())})
    assert len(ds) == 3 and ds[-1] == 40.0 and ds[0] > 4.0  # the longest allowed, never the shortest


def test_resample_keeps_the_ends_and_holds_the_torques():
    x = np.linspace(0.0, 1.0, 5)[:, None] * np.array([[1.0, 2.0]])
    u = np.arange(4.0)[:, None]
    r = resample(Trajectory(x, u), 8)
    assert r.x.shape == (9, 2) and r.u.shape == (8, 1)
    assert np.allclose(r.x[[0, -1]], x[[0, -1]]) and np.allclose(r.x[:, 1], np.linspace(0, 2, 9))
    assert np.array_equal(r.u[:, 0], np.repeat(u[:, 0], 2))


class _Screened:
    """What _picks and _stretches read of a screened or refined solution."""

    def __init__(self, objective, duration, success=True):
        self.objective, self.duration, self.success = objective, duration, success

    def torque_cost(self):
        return self.objective


def _free_plan():
    p = load_problem(PROBLEM).replace(duration="free", duration_min=4.0, duration_max=40.0, time_weight=0.0)
    return search_starts(p, SearchSettings())


def test_a_free_duration_refines_the_best_screen_of_every_duration():
    """Screens at different durations rank badly across them: each duration's best is refined."""
    from vscmg.ocp.search import _distinct, _picks

    plan = _free_plan()
    ds = sorted({st.duration for st in plan}, reverse=True)
    # the shortest duration's screens rank best, as the reference slew's did
    values = {ds[0]: 9.0, ds[1]: 7.0, ds[2]: 5.0}
    solved = [(st, _Screened(values[st.duration] + 0.01 * k, st.duration)) for k, st in enumerate(plan[:12])]
    optima = _distinct([(st.name, s) for st, s in solved], 1e-4)
    picks = _picks(solved, optima, 4, True)
    assert [st.duration for st, _ in picks[:3]] == ds  # one of each duration, the longest first
    assert all(s.objective == min(t.objective for u, t in solved if u.duration == st.duration)
               for st, s in picks[:3])
    assert len(picks) == 4 and picks[3][1].objective == sorted(s.objective for _, s in solved)[1]
    assert [st.duration for st, _ in _picks(solved, optima, 4, False)] == [ds[2]] * 4  # fixed: by objective


def test_the_best_refined_slew_is_stretched_to_the_other_durations():
    from vscmg.ocp.search import _stretches

    plan = _free_plan()
    ds = sorted({st.duration for st in plan}, reverse=True)
    refined = [_Screened(7.0, 40.0), _Screened(6.2, 25.8), _Screened(1.0, 9.0, success=False)]
    more = _stretches(refined, plan)
    assert [st.duration for st, _ in more] == ds and all(s is refined[1] for _, s in more)
    assert all(st.spec.kind == "given" for st, _ in more)
    near = [_Screened(6.2, ds[1] * 1.01)]  # within 5 % of a screened duration: not stretched to it
    assert [st.duration for st, _ in _stretches(near, plan)] == [ds[0], ds[2]]
    assert _stretches([_Screened(1.0, 9.0, success=False)], plan) == []


def test_settings_are_checked():
    with pytest.raises(ValueError, match="patience"):
        SearchSettings(patience=0)


@needs_cc
def test_minimum_time_is_the_bang_bang_bound(method):
    """objective = "time": the final time first (the bang-bang bound), the torque cost a tie-break."""
    p = load_problem(RW).replace(time_weight=0.0, objective="time")
    sol = method.solve(p, progress=False)
    assert sol.success and sol.duration == pytest.approx(T_BANG, rel=RK4_TOL) and sol.duration >= T_BANG * (1 - RK4_TOL)
    assert sol.summary()["minimum_time"] is True


@needs_cc
def test_a_duration_below_the_minimum_time_is_diagnosed(tmp_path):
    """The reaction-wheel slew fixed at 15 s, below its bang-bang time: one line, exit 1, the time named."""
    text = RW.read_text().replace('duration = "free"', "duration = 15.0")
    text = "\n".join(ln for ln in text.splitlines()
                     if not ln.startswith(("duration_min", "duration_max", "time_weight")))
    f = tmp_path / "too_fast.toml"
    f.write_text(text + "\n")
    status, out, err = run_cli(["slew", str(f), f"--opt={TEST_OPT}", "--no-progress", "--no-replay"])
    assert status == 1 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err and "infeasible: these limits need at least" in lines[0]
    need = float(lines[0].split("at least ")[1].split(" s")[0])
    assert need == pytest.approx(T_BANG, rel=1e-4)


@pytest.mark.parametrize("edit, key", [
    ({"objective": '"fastest"'}, "slew.objective"),
    ({"objective": '"time"'}, "slew.objective"),  # a fixed duration
])
def test_bad_objective_is_refused(tmp_path, edit, key):
    text = PROBLEM.read_text().replace("[slew]\n", "[slew]\n" + "".join(f"{k} = {v}\n" for k, v in edit.items()))
    f = tmp_path / "p.toml"
    f.write_text(text)
    status, out, err = run_cli(["slew", str(f), "--no-progress"])
    assert status == 2 and key in err and len(err.strip().splitlines()) == 1
