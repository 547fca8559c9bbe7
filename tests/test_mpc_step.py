"""The MPC's step (vscmg.mpc.nlp): its problem is vscmg slew's, its QP solver solves QPs, its fallback is
the documented one, its interval lengths shrink as the docs say.

The reference optima come from IPOPT (vscmg slew's NLP, and a plain QP), never from the MPC itself."""

from __future__ import annotations

import math
from pathlib import Path

import casadi as cs
import numpy as np
import pytest

from vscmg.model.build import model_initial_state
from vscmg.model.scenario import read_toml, scenario_from_dict
from vscmg.mpc.nlp import STATUS, MpcFunctions
from vscmg.ocp import MultipleShooting, SlewProblem

ROOT = Path(__file__).resolve().parents[1]
SHRINKING = ROOT / "examples" / "mpc" / "pyramid_slew60_shrinking.toml"


def small_shrinking(**mpc) -> "Scenario":  # noqa: F821
    """The reference pyramid, 10 deg about b1 in 10 s: 20 intervals of 0.5 s, 2 RK4 steps each (its
    gimbal-rate bound is active, so the path samples matter), without a bound margin: vscmg slew's
    problem."""
    src, data = read_toml(SHRINKING)
    data["mpc"].update({"intervals": 20, "period": 0.5, "steps_per_interval": 2, "terminal_weight": 1e10,
                        "bound_margin": 0.0,
                        "sigma_RN": [math.tan(math.radians(10) / 4), 0.0, 0.0], **mpc})
    data["integrator"]["duration"] = 12.0
    return scenario_from_dict(data, src)


@pytest.fixture(scope="module")
def slew_and_mpc():
    sc = small_shrinking()
    cfg = sc.mpc
    problem = SlewProblem(sc.spacecraft, cfg.sigma_RN, cfg.intervals * cfg.period, cfg.u_g_max, cfg.u_s_max,
                          cfg.gammaDot_max, cfg.Omega_min, cfg.Omega_max, intervals=cfg.intervals,
                          steps_per_interval=cfg.steps_per_interval)
    solution = MultipleShooting(backend="casadi").solve(problem)
    assert solution.success, solution.status
    return sc, solution, MpcFunctions(sc.spacecraft, cfg)


def test_the_first_step_from_the_slew_optimum_is_the_slew_optimum(slew_and_mpc):
    """From vscmg slew's optimum (IPOPT, tolerance 1e-8) as the warm start, the MPC's first real-time
    iteration moves no torque by more than 1e-5 N m: the two problems are the same (dynamics, cost,
    bounds at the same path samples, with the gimbal-rate bound active). Tolerance: the MPC holds the end
    conditions with a penalty of weight 1e10 instead of exactly (its error scales as 1/sqrt(weight):
    2.8e-5 N m at 1e8) and its QP stops at a mean complementarity of 1e-8."""
    sc, sol, mf = slew_and_mpc
    X = np.array(sol.trajectory.x)[:, list(mf.states)].T
    U = np.array(sol.trajectory.u).T
    assert np.abs(X[mf.slices["gammaDot"]]).max() > 0.999 * sc.mpc.gammaDot_max  # the bound is active
    x0 = mf.prediction_state(model_initial_state(mf.model, mf.spacecraft))
    out = mf.step()(x0, X, U, 0, np.zeros((mf.sizes.ny, mf.cfg.intervals + 1)))
    assert STATUS[int(out[3])] == "converged"
    assert np.abs(np.array(out[0]).ravel() - U[:, 0]).max() < 1e-5
    assert np.abs(np.array(out[8]) - U).max() < 1e-4


def test_a_wrong_prediction_moves_the_first_step(slew_and_mpc):
    """The check above can fail: the same MPC with the wheel-torque weight doubled (another objective)
    moves the first torques by far more than its tolerance."""
    sc, sol, _ = slew_and_mpc
    other = MpcFunctions(sc.spacecraft, small_shrinking(wheel_torque_weight=2.0).mpc)
    X = np.array(sol.trajectory.x)[:, list(other.states)].T
    U = np.array(sol.trajectory.u).T
    x0 = other.prediction_state(model_initial_state(other.model, other.spacecraft))
    out = other.step()(x0, X, U, 0, np.zeros((other.sizes.ny, other.cfg.intervals + 1)))
    assert np.abs(np.array(out[0]).ravel() - U[:, 0]).max() > 1e-3


def test_a_failed_qp_takes_the_fallback(slew_and_mpc):
    """A sample the bounds cannot accommodate (a gimbal rate of 5 rad/s against a 1 rad/s bound, with
    gimbal torques of at most 1e-3 N m) makes the QP infeasible: status "fallback", the torques are the
    warm start's first (the previous plan's for this period, within their bounds), the plan is the warm
    start shifted, and nothing is NaN."""
    sc, sol, _ = slew_and_mpc
    mf = MpcFunctions(sc.spacecraft, small_shrinking(u_g_max=1e-3).mpc)
    X = np.array(sol.trajectory.x)[:, list(mf.states)].T
    U = np.clip(np.array(sol.trajectory.u).T, -1e-3, 1e-3)
    x0 = mf.prediction_state(model_initial_state(mf.model, mf.spacecraft))
    x0[mf.slices["gammaDot"][0]] = 5.0
    out = [np.array(v, dtype=float) for v in mf.step()(x0, X, U, 0, np.zeros((mf.sizes.ny, mf.cfg.intervals + 1)))]
    assert STATUS[int(out[3].item())] == "fallback"
    assert np.array_equal(out[0].ravel(), U[:, 0])
    assert np.array_equal(out[2], np.hstack([U[:, 1:], np.zeros((U.shape[0], 1))]))
    assert np.array_equal(out[1][:, :-1], X[:, 1:])
    assert all(np.all(np.isfinite(v)) for v in out)


def test_the_shrinking_horizon_keeps_its_end_time():
    """Call k < N: the first N - k intervals last a period, the rest nothing (the end time stays);
    from k = N on, the hold's intervals."""
    sc = small_shrinking(hold_intervals=3)
    mf = MpcFunctions(sc.spacecraft, sc.mpc)
    N, p = sc.mpc.intervals, sc.mpc.period
    for k in (0, 1, 7, N - 1, N, N + 5):
        h = np.array(cs.evalf(mf.lengths(cs.DM(k)))).ravel()
        active = N - k if k < N else 3
        assert np.array_equal(h, np.r_[np.full(active, p), np.zeros(N - active)]), k
