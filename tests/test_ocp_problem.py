"""The slew problem: the reference file, the object API, attitude helpers, the guess, the derivatives.

Nothing here solves an NLP: these run in seconds.
"""

from __future__ import annotations

import math

import casadi as cs
import numpy as np
import pytest

from vscmg.model.build import build_model, model_initial_state
from vscmg.model.initial import dcm_BN_numeric
from vscmg.model.library import pyramid
from vscmg.model.linalg import mrp_B
from vscmg.model.params import pack
from vscmg.ocp import (MultipleShooting, SlewProblem, eigen_axis_guess, eigen_axis_path, load_problem,
                       manipulability, manipulability_bound, shadow)
from vscmg.ocp.attitude import attitude_error, axis_angle_dcm, dcm_from_mrp, ep_from_dcm, mrp_from_ep
from vscmg.ocp.interval import interval_functions
from vscmg.codegen import Backend

from ocp_common import PROBLEM

REFERENCE_SLEW = dict(sigma_BN_final=(math.tan(math.radians(60) / 4), 0.0, 0.0), duration=20.0, intervals=100,
                      steps_per_interval=2, wheel_torque_weight=1.0, u_g_max=20.0, u_s_max=0.5, gammaDot_max=1.0,
                      Omega_min=1000 * math.pi / 30, Omega_max=6000 * math.pi / 30)


@pytest.fixture(scope="module")
def problem():
    return load_problem(PROBLEM)


def test_reference_file_has_the_documented_keys(problem):
    for k, v in REFERENCE_SLEW.items():
        assert getattr(problem, k) == pytest.approx(v, rel=1e-15), k
    assert problem.constraints == ()  # the manipulability bound is off unless asked for
    assert problem.spacecraft.n == 4 and problem.spacecraft.mu is None


def test_the_object_api_builds_the_same_problem(problem):
    """The library's pyramid with the same [slew] numbers is the file's problem."""
    api = SlewProblem(spacecraft=pyramid(), **REFERENCE_SLEW)
    assert np.allclose(pack(api.spacecraft), pack(problem.spacecraft), rtol=0, atol=1e-15)
    assert api.spacecraft.hub == problem.spacecraft.hub
    for k in REFERENCE_SLEW:
        assert getattr(api, k) == pytest.approx(getattr(problem, k), rel=1e-15)


def test_constraints_are_added_not_built_in(problem):
    p = problem.with_constraint(manipulability_bound(0.5))
    assert [c.name for c in p.constraints] == ["manipulability"] and problem.constraints == ()


def test_manipulability_by_hand(problem):
    """At gamma = 0 the pyramid's A A^T = diag(2/3, 2/3, 8/3): det = 32/27."""
    x = model_initial_state(build_model(problem.spacecraft), problem.spacecraft)
    assert manipulability(x, problem.spacecraft) == pytest.approx(32 / 27, rel=1e-14)
    xs = cs.SX.sym("x", x.size)
    f = cs.Function("m", [xs], [manipulability(xs, problem.spacecraft)])
    assert float(f(x)) == pytest.approx(32 / 27, rel=1e-14)
    x[12] = math.pi / 2  # device 1 turned to its singular direction: the array is still not singular
    assert float(f(x)) == pytest.approx(manipulability(x, problem.spacecraft), rel=1e-14)


# ---------------------------------------------------------------------------------------------------
# attitude


@pytest.mark.parametrize("sigma", [(0.1, -0.2, 0.3), (0.9, 0.3, -0.2), (-2.0, 0.5, 1.0)])
def test_euler_parameters_round_trip(sigma):
    C = dcm_BN_numeric(sigma)
    b = ep_from_dcm(C)
    s = mrp_from_ep(b)
    assert np.allclose(dcm_from_mrp(s), C, atol=1e-14)
    assert np.allclose(dcm_from_mrp(shadow(sigma)), C, atol=1e-14)  # the shadow set: same attitude
    assert np.linalg.norm(s) <= 1 + 1e-15  # beta0 >= 0: the short set


def test_axis_angle_matches_the_mrp_of_the_model():
    e = np.array([1.0, 2.0, -2.0]) / 3
    for phi in (0.3, 2.0, 3.0):
        assert np.allclose(axis_angle_dcm(e, phi), dcm_BN_numeric(math.tan(phi / 4) * e), atol=1e-14)


def test_attitude_error_of_a_known_rotation():
    a = (0.0, 0.0, 0.0)
    b = (math.tan(math.radians(60) / 4), 0.0, 0.0)
    assert attitude_error(a, b) == pytest.approx(math.radians(60), rel=1e-14)
    assert attitude_error(b, shadow(b)) < 1e-15


@pytest.mark.parametrize("angle_deg", [60.0, 179.0, 200.0, 300.0])
def test_eigen_axis_path_takes_the_short_way_on_mrps_away_from_the_singularity(angle_deg):
    e = np.array([0.6, 0.0, 0.8])
    target = math.tan(math.radians(angle_deg) / 4) * e  # beyond 180 deg: |sigma| > 1
    path = eigen_axis_path((0.0, 0.0, 0.0), target)
    short = min(angle_deg, 360 - angle_deg)
    assert math.degrees(path.angle) == pytest.approx(short, abs=1e-9)
    s = path.sigma(np.linspace(0, 1, 201))
    assert np.max(np.linalg.norm(s, axis=1)) <= 1 + 1e-12  # from N: never past 180 deg
    assert attitude_error(path.sigma_final, target) < 1e-12
    if angle_deg > 180:
        assert np.allclose(path.sigma_final, shadow(target), atol=1e-12)


def test_eigen_axis_path_from_a_turned_start_stays_on_the_far_cover():
    """From 170 deg about b1 to 350 deg (the short way: 180 deg on), the plain sets would pass 360 deg."""
    s0 = math.tan(math.radians(170) / 4) * np.array([1.0, 0, 0])
    s1 = math.tan(math.radians(-10) / 4) * np.array([1.0, 0, 0])
    path = eigen_axis_path(s0, s1)
    s = path.sigma(np.linspace(0, 1, 401))
    assert np.max(np.linalg.norm(s, axis=1)) < 2.42  # tan(67.5 deg) = 2.414 at worst
    assert np.all(np.linalg.norm(np.diff(s, axis=0), axis=1) < 0.05)  # continuous, no switch


def test_eigen_axis_rate_is_the_mrp_kinematics():
    """omega from the path obeys sigmaDot = 1/4 B(sigma) omega (central differences)."""
    path = eigen_axis_path((0.1, -0.2, 0.05), (0.4, 0.3, -0.2))
    s, h = 0.37, 1e-6
    sig = path.sigma(np.array([s - h, s, s + h]))
    sdot = (sig[2] - sig[0]) / (2 * h)  # per unit path fraction; ds/dt = 1
    B = np.array(cs.DM(mrp_B(cs.SX(cs.DM(sig[1])))))
    assert np.allclose(sdot, 0.25 * B @ path.omega(np.array([1.0]))[0], atol=1e-8)


def test_initial_guess_is_the_documented_one(problem):
    model = build_model(problem.spacecraft)
    lay = model.layout
    x0 = model_initial_state(model, problem.spacecraft)
    path = eigen_axis_path(problem.spacecraft.hub.sigma_BNInit, problem.sigma_BN_final)
    g = eigen_axis_guess(lay, x0, path, problem.intervals, problem.duration)
    assert np.array_equal(g.x[0], x0) and not g.u.any()
    assert np.allclose(g.x[-1, lay.sigma_BN], problem.sigma_BN_final, atol=1e-15)
    assert np.abs(g.x[[0, -1]][:, lay.omega_BN_B]).max() < 1e-15  # rest to rest
    others = np.r_[0:6, 12:lay.nx]
    assert np.array_equal(g.x[:, others], np.tile(x0[others], (problem.intervals + 1, 1)))
    mid = problem.intervals // 2  # quintic profile: peak rate 15/8 angle/duration at mid-slew
    assert g.x[mid, 9] == pytest.approx(15 / 8 * math.radians(60) / problem.duration, rel=1e-12)


# ---------------------------------------------------------------------------------------------------
# the interval derivatives against CasADi's on the whole expression


@pytest.fixture(scope="module")
def one_step(problem):
    model = build_model(problem.spacecraft)
    fns = interval_functions(model, 1, "t")
    lay = model.layout
    x, u, h, lam = (cs.SX.sym(k, n) for k, n in (("x", lay.nx), ("u", lay.nu), ("h", 1), ("lam", lay.nx)))
    e = fns.F(x, u, h)
    z = cs.vertcat(x, u)
    ref_J = cs.Function("J", [x, u, h], [cs.jacobian(e, z)])
    ref_H = cs.Function("H", [x, u, h, lam], [cs.triu(cs.hessian(cs.dot(lam, e), z)[0])])
    rng = np.random.default_rng(4)
    x0 = model_initial_state(model, problem.spacecraft) + 0.1 * rng.normal(size=lay.nx)
    return fns, ref_J, ref_H, (x0, rng.normal(size=lay.nu), 0.2, rng.normal(size=lay.nx))


def test_interval_jacobian_is_exact(one_step):
    fns, ref_J, _, (x, u, h, lam) = one_step
    J = np.array(fns.JF(x, u, h)[1])
    assert np.abs(J - np.array(ref_J(x, u, h))).max() < 1e-12 * np.abs(J).max()


def test_interval_hessian_is_exact(one_step):
    fns, _, ref_H, (x, u, h, lam) = one_step
    H = np.array(fns.HF(x, u, h, lam, np.zeros((lam.size, 0)), np.zeros((lam.size, 2))))  # no path-bound seeds
    assert np.abs(H - np.array(ref_H(x, u, h, lam))).max() < 1e-12 * np.abs(H).max()


def test_bounds_put_the_target_on_its_shadow_set_beyond_180_deg(problem):
    """A 200 deg target is reached as 160 deg the other way: the end condition is the shadow set."""
    target = (math.tan(math.radians(200) / 4), 0.0, 0.0)
    p = problem.replace(sigma_BN_final=target)
    m = MultipleShooting(Backend.CASADI)
    tr, _ = m.transcribe(p.replace(intervals=2))
    q = p.replace(intervals=2)
    path = m.path(q)
    lbx, ubx, _, _ = m.bounds(tr, q, m.start_state(q), path)
    end = tr.w_index(tr.intervals, tr.layout.sigma_BN)
    assert np.allclose(lbx[end], shadow(target)) and np.allclose(ubx[end], shadow(target))
    assert np.linalg.norm(shadow(target)) < 1
