"""The reference slew, solved: convergence, end conditions, bounds, reuse, warm start, the two
backends, the duration trend, node constraints, and the servo replay."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vscmg.codegen import compiler_available
from vscmg.ocp import MultipleShooting, Trajectory, manipulability_bound, replay
from vscmg.ocp.nlp import SIGMA_BOUND
from vscmg.codegen import Backend

from ocp_common import NODE_ONLY, slew_fixtures

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler: the compiled backend is tested")

TOL = 1e-8  # the tolerance for the end conditions and the bounds at the nodes

problem, method, solution = slew_fixtures()


@pytest.fixture(scope="module")
def flown(problem, solution):
    return replay(problem, solution)


def test_reference_converges_from_the_documented_guess(solution):
    assert solution.status == "Solve_Succeeded" and solution.success
    assert solution.guess == "eigen-axis"
    assert solution.iterations < 100
    assert solution.objective == pytest.approx(7.5650918688, rel=1e-6)  # measured: IPOPT 3.14.19, MUMPS 5.8.2


def test_end_conditions_hold(solution):
    ends = solution.end_condition_errors()
    assert set(ends) == {"sigma_BN", "omega_BN_B", "gammaDot"}
    assert max(ends.values()) <= TOL
    assert solution.final_attitude_error() <= TOL


@pytest.mark.parametrize("bound", ["u_g_max", "u_s_max", "gammaDot_max", "Omega_min", "Omega_max"])
def test_bounds_hold_at_the_nodes(solution, bound):
    assert solution.bound_excess()[bound] <= TOL


def test_shooting_gaps_are_closed(solution):
    assert solution.gap <= TOL
    assert np.abs(solution.x[:, 6:9]).max() < SIGMA_BOUND


def test_the_optimum_uses_the_limits(solution, problem):
    """Not a trivial optimum: the gimbal-rate bound is active (the slew is as fast as it may be)."""
    assert np.abs(solution.series("gammaDot")).max() == pytest.approx(problem.gammaDot_max, rel=1e-6)


def test_warm_start_from_the_solution_converges_in_at_most_5_iterations(method, problem, solution):
    again = method.solve(problem, warm_start=solution, progress=False)
    assert again.success and again.iterations <= 5
    assert again.objective == pytest.approx(solution.objective, rel=1e-7)


def test_a_new_target_reuses_the_nlp(method, problem, solution):
    built = method.transcriptions
    other = method.solve(problem.replace(sigma_BN_final=(math.tan(math.radians(45) / 4), 0.0, 0.0)), progress=False)
    assert other.success and method.transcriptions == built
    assert other.compile_s == 0.0 and other.construction_s < 0.5
    assert other.objective < solution.objective  # a smaller slew in the same time


def test_a_shorter_slew_costs_more(method, problem, solution):
    """15 s from the documented guess costs more than 20 s; 25 s, started from the 20 s optimum stretched
    in time, less. (From the eigen-axis guess IPOPT may stop at a worse local minimum: the slew is not
    convex; see docs/slew.md.)"""
    built = method.transcriptions
    short = method.solve(problem.replace(duration=15.0), progress=False)
    assert short.success and short.objective > solution.objective
    long = method.solve(problem.replace(duration=25.0), guess=stretched(solution, problem, 25.0), progress=False)
    assert long.success and long.objective < solution.objective
    assert method.transcriptions == built  # the duration is an NLP parameter


def stretched(sol, problem, duration) -> Trajectory:
    """The solution slowed down to ``duration``: rates times r, torques times r^2, r = old/new."""
    r = problem.duration / duration
    lay = sol.layout
    x = sol.x.copy()
    x[:, lay.omega_BN_B] *= r
    x[:, lay.gammaDot] *= r
    return Trajectory(x, sol.u * r * r)


def test_compiled_and_symbolic_backends_agree(problem, solution):
    symbolic = MultipleShooting(Backend.CASADI, **NODE_ONLY).solve(problem, progress=False)
    assert symbolic.success and symbolic.backend == "casadi" and solution.backend == "compiled"
    assert abs(symbolic.objective - solution.objective) <= 1e-8 * abs(solution.objective)
    assert np.abs(symbolic.x - solution.x).max() < 1e-6


def test_manipulability_bound_is_honoured(method, problem, solution):
    """The unconstrained optimum passes through a singular gimbal array; a bound keeps it away."""
    assert solution.manipulability().min() < 1e-3
    p = problem.with_constraint(manipulability_bound(0.1))
    sol = method.solve(p, progress=False)
    assert sol.success
    assert sol.manipulability()[1:].min() >= 0.1 - TOL
    assert sol.objective > solution.objective


def test_solution_functions(solution):
    f = solution.functions()
    k = 37
    tm = 0.5 * (solution.t[k] + solution.t[k + 1])
    ug, us = f["controls"](tm)
    assert np.allclose(np.array(ug).ravel(), solution.u[k, :4]) and np.allclose(np.array(us).ravel(), solution.u[k, 4:])
    assert np.allclose(np.array(f["states"](solution.t[k])).ravel(), solution.x[k], atol=1e-12)
    assert f["controls"].name_out() == ["u_g", "u_s"] and f["states"].name_in() == ["t"]


# ---------------------------------------------------------------------------------------------------
# replay


def test_replay_reaches_the_target(flown):
    assert flown.final_attitude_error() < 1e-4
    assert flown.final_rate_error() < 1e-4


def test_replay_feedback_is_small(flown):
    g = flown.torque_stats()["gimbal"]
    assert g["feedback_peak"] < 0.05 * g["feedforward_peak"]


@pytest.mark.parametrize("bound", ["u_g_max", "u_s_max", "gammaDot_max", "Omega_min", "Omega_max"])
def test_replay_bounds_within_10_percent(flown, bound):
    assert flown.bound_excess()[bound] < 0.10


def test_open_loop_replay_misses(problem, solution):
    """Why the servo: the torque-driven gimbals are unstable, so the feedforward alone misses by far."""
    loose = replay(problem, solution, servo=False)
    assert not loose.u_fb.any()
    assert loose.final_attitude_error() > math.radians(10)


def test_replay_gains_are_settable(problem, solution):
    from vscmg.ocp import ServoGains

    stiff = replay(problem, solution, ServoGains(gimbal_bandwidth=20.0))
    assert stiff.gains["k_gamma"][0] == pytest.approx(4 * replay(problem, solution).gains["k_gamma"][0])
    explicit = replay(problem, solution, ServoGains(k_gammaDot=5.0, k_gamma=30.0, k_Omega=1.0))
    assert explicit.gains["k_gamma"] == [30.0] * 4
    assert explicit.final_attitude_error() < 1e-4


def test_the_progress_line_gets_every_iteration_and_no_line_costs_no_callback(method, problem, solution, capsys):
    """With the progress line on, IPOPT's iteration callback sees iterations 0..n; with it off the
    solver has no Python callback at all (the solve is the same)."""
    shown = method.solve(problem, progress=True)
    tr, _ = method.transcribe(problem)
    cbs = {key[-1]: cb for key, (_, cb) in tr._solvers.items() if not key[0] and not key[1]}
    assert cbs[True] is not None and cbs[True].iterations == shown.iterations + 1
    assert cbs[False] is None  # the fixture's solution: progress=False
    assert shown.objective == solution.objective and shown.iterations == solution.iterations
    assert "IPOPT: iteration" in capsys.readouterr().err
