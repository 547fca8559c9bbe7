"""Free final time: minimum-time and weighted time-torque slews against closed-form answers.

The problem (examples/problems/reaction_wheel_mintime.toml) is a rigid body turned by one reaction
wheel about b1, everything at the centre of mass, the gimbal held by a 1e-9 rad/s rate bound: a double
integrator I_eff theta'' = -u_s with I_eff = I_11 - IW1 (the wheel's spin inertia turns with the
wheel, not the body) and |u_s| <= tau_max.

* Minimum time: no slew can beat the bang-bang time sqrt(4 theta I_eff / tau_max), and with an even
  number of intervals piecewise-constant torques reach it exactly (switch at the middle node).
* Weighted time and torque: for each T the piecewise-constant minimum of h sum u_k^2 that turns theta
  and stops is a least-norm problem, h b' (A A')^-1 b; adding W T and minimising over T gives the
  reference, computed here in numpy without the NLP.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vscmg.codegen import compiler_available

from ocp_common import ROOT, slew_fixtures

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler: the compiled backend is tested")

PROBLEM = ROOT / "examples" / "problems" / "reaction_wheel_mintime.toml"
THETA = math.radians(30.0)
TAU = 0.1  # [N m] u_s_max
I_EFF = 20.0 + 0.1 + 0.1 - 0.1  # [kg m^2] hub I_11 + gimbal IG1 + wheel IW1, less the wheel's spin IW1
T_BANG = math.sqrt(4 * THETA * I_EFF / TAU)
RK4_TOL = 1e-6  # relative: the MRP kinematics is nonlinear, RK4 (2 steps per interval) is not exact for it

problem, method, fastest = slew_fixtures(PROBLEM, "fastest")


def test_the_file_asks_for_a_free_duration(problem):
    assert problem.free_duration and problem.duration == pytest.approx(math.sqrt(5.0 * 60.0))
    assert problem.time_weight == 1.0


def test_inertia_of_the_bound_is_the_models(method, problem):
    x0 = method.start_state(problem)
    I = np.array(method.model_of(problem)["mass_properties"](x0)[3])
    assert I[0, 0] - problem.spacecraft.vscmgs[0].IW1 == pytest.approx(I_EFF, rel=1e-12)


def test_minimum_time_is_the_bang_bang_bound(fastest, problem):
    assert fastest.success and fastest.free_duration
    assert fastest.duration >= T_BANG * (1 - RK4_TOL)  # no slew beats it
    assert fastest.duration == pytest.approx(T_BANG, rel=RK4_TOL)  # and the optimum reaches it
    us = fastest.u[:, 1]
    N = problem.intervals
    assert np.allclose(np.abs(us), TAU, rtol=1e-6)  # bang-bang: the torque bound all the way
    assert np.all(np.sign(us[: N // 2]) == np.sign(us[0])) and np.all(np.sign(us[N // 2:]) == -np.sign(us[0]))


def test_minimum_time_meets_every_end_condition_and_bound(fastest):
    assert max(fastest.end_condition_errors().values()) <= 1e-8
    assert max(fastest.bound_excess().values()) <= 1e-8 and fastest.gap <= 1e-8
    assert fastest.t[-1] == fastest.duration and fastest.problem.duration == fastest.duration
    assert fastest.objective == pytest.approx(fastest.torque_cost() + fastest.duration, rel=1e-12)


def test_a_duration_bound_below_the_bang_bang_time_is_infeasible(method, problem):
    short = method.solve(problem.replace(duration=0.9 * T_BANG, duration_max=0.95 * T_BANG), progress=False)
    assert not short.success


def discrete_optimum(N: int, W: float) -> float:
    """argmin over T of  h b'(A A')^-1 b + W T  for the piecewise-constant double integrator."""
    k = np.arange(N)

    def cost(T):
        h = T / N
        A = np.vstack([np.full(N, h / I_EFF), h * h / I_EFF * (N - k - 0.5)])  # omega_N, theta_N of u
        b = np.array([0.0, THETA])
        return h * b @ np.linalg.solve(A @ A.T, b) + W * T

    lo, hi = 5.0, 120.0
    for _ in range(200):  # golden section: the cost is convex in T
        a, c = lo + 0.382 * (hi - lo), lo + 0.618 * (hi - lo)
        lo, hi = (lo, c) if cost(a) < cost(c) else (a, hi)
    return 0.5 * (lo + hi)


def test_weighted_time_and_torque_match_the_double_integrator(method, problem):
    W = 1e-3
    p = problem.replace(time_weight=W, duration_max=120.0, duration=40.0)
    sol = method.solve(p, progress=False)
    T_ref = discrete_optimum(p.intervals, W)
    assert 1.5 * T_BANG < T_ref < 110.0  # an interior optimum, the torque bound inactive
    assert sol.success and sol.duration == pytest.approx(T_ref, rel=10 * RK4_TOL)  # RK4 error, amplified by the flat optimum
    assert np.abs(sol.u[:, 1]).max() < TAU
    assert method.transcriptions == 1  # the weight and the bounds are data: one NLP for both problems

