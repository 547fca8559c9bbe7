"""Path bounds held inside every interval (ocp/path.py), checked where it matters: on the flown trajectory.

The floor (issue 20): flown with the servo on the replay's fine step, no bound is exceeded by more
than 1 % and no sample is below ``manipulability_min`` by more than 1 %, on the reference problem
(with and without a manipulability floor of 1e-3) and on a 150 deg slew. The same problems solved
with the bounds at the nodes only (the old NLP, ``substep_bounds=False``) fail that check: the gimbal
rate peaks between nodes 4 % over its bound on the reference slew, and with the floor at every node the
flown array dips more than two decades below it. The derivatives the NLP hands IPOPT for the new rows
(Jacobian, Hessian, through the interval map's reverse sweep) are checked against CasADi's own
differentiation of the same expressions.
"""

from __future__ import annotations

import math

import casadi as cs
import numpy as np
import pytest

from vscmg.codegen import Backend, compiler_available
from vscmg.model.build import build_model, model_initial_state
from vscmg.ocp import MultipleShooting, load_problem, manipulability_bound, replay
from vscmg.ocp.interval import interval_functions

from ocp_common import PROBLEM, TEST_OPT

needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler: the compiled backend is tested")

FLOOR = 0.01  # the floor: 1 % over a bound, 1 % below the manipulability floor, on the flown samples
MANIP = 1e-3  # the manipulability floor


@pytest.fixture(scope="module")
def reference():
    return load_problem(PROBLEM)


def test_interval_hessian_with_seeds_on_the_states_inside_and_the_slopes_is_exact(reference):
    """HF is the Hessian of lam' x_next + sum_j lam_sub_j' y_j + sum_j lam_slope_j' xdot(y_j): CasADi's
    own Hessian of that expression (built from F and SF) gives the same to rounding."""
    model = build_model(reference.spacecraft)
    lay = model.layout
    steps = 2
    fns = interval_functions(model, steps, "t")
    x, u, h = cs.SX.sym("x", lay.nx), cs.SX.sym("u", lay.nu), cs.SX.sym("h")
    lam, ls, lf = cs.SX.sym("lam", lay.nx), cs.SX.sym("ls", lay.nx, steps - 1), cs.SX.sym("lf", lay.nx, steps + 1)
    ys, fs = fns.SF(x, u, h)
    L = cs.dot(lam, fns.F(x, u, h)) + cs.dot(ls, ys) + cs.dot(lf, fs)
    z = cs.vertcat(x, u)
    ref = cs.Function("H", [x, u, h, lam, ls, lf], [cs.triu(cs.hessian(L, z)[0])])
    ref_jac = cs.Function("J", [x, u, h], [cs.jacobian(cs.vec(fs), z)])
    rng = np.random.default_rng(5)
    args = (model_initial_state(model, reference.spacecraft) + 0.1 * rng.normal(size=lay.nx), rng.normal(size=lay.nu),
            0.2, rng.normal(size=lay.nx), rng.normal(size=(lay.nx, steps - 1)), rng.normal(size=(lay.nx, steps + 1)))
    H = np.array(fns.HF(*args))
    assert np.abs(H - np.array(ref(*args))).max() < 1e-11 * np.abs(H).max()
    out = fns.JF(*args[:3])
    slopes, jac_slopes = np.array(out[4]), np.array(out[5])
    assert np.abs(slopes - np.array(fns.SF(*args[:3])[1])).max() < 1e-12 * np.abs(slopes).max()  # F's path, JF's
    nz = lay.nx + lay.nu
    J = np.vstack([jac_slopes[:, j * nz:(j + 1) * nz] for j in range(steps + 1)])
    assert np.abs(J - np.array(ref_jac(*args[:3]))).max() < 1e-11 * np.abs(J).max()


@pytest.mark.parametrize("steps, floor, free", [(1, True, False), (2, True, False), (3, False, False), (2, True, True)])
def test_the_nlp_derivatives_with_path_bounds_are_exact(reference, steps, floor, free):
    """jac_g and hess_lag (hand-assembled, the path rows included) against CasADi's differentiation of
    the NLP's own g and f, at a random point near the guess with random multipliers."""
    p = reference.replace(intervals=6, steps_per_interval=steps, duration=3.0)
    if floor:
        p = p.with_constraint(manipulability_bound(MANIP))
    if free:
        p = p.replace(duration_min=2.0, duration_max=6.0, time_weight=1.0)
    m = MultipleShooting(Backend.CASADI)
    tr, _ = m.transcribe(p)
    assert tr.n_path > 0
    rng = np.random.default_rng(steps)
    w0 = tr.pack(m.initial_guess(p), p.duration) + 0.01 * rng.normal(size=tr.nw)
    par = tr.parameters(p)
    w, P, g = tr.nlp["x"], tr.nlp["p"], tr.nlp["g"]
    g_ad, J_ad = cs.Function("g", [w, P], [g, cs.jacobian(g, w)])(w0, par)
    g_h, J_h = tr.jac_g(w0, par)
    assert float(cs.mmax(cs.fabs(g_ad - g_h))) < 1e-12 * float(cs.mmax(cs.fabs(g_ad)))
    assert float(cs.mmax(cs.fabs(J_ad - J_h))) < 1e-12 * float(cs.mmax(cs.fabs(J_ad)))
    lam = rng.normal(size=tr.ng)
    L = 0.7 * tr.nlp["f"] + cs.dot(cs.DM(lam), g)
    H_ad = np.array(cs.densify(cs.Function("H", [w, P], [cs.triu(cs.hessian(L, w)[0])])(w0, par)))
    H_h = np.array(cs.densify(tr.hess_lag(w0, par, 0.7, lam)))
    assert np.abs(H_ad - H_h).max() < 1e-12 * np.abs(H_ad).max()


def problems(reference):
    return {"reference": reference,
            "reference, manipulability_min 1e-3": reference.with_constraint(manipulability_bound(MANIP)),
            "150 deg in 40 s": reference.replace(sigma_BN_final=(math.tan(math.radians(150) / 4), 0.0, 0.0),
                                                 duration=40.0)}


def flown_excess(problem, substep_bounds: bool) -> tuple[dict, object]:
    """Solved from the steered cubic start (the multi-start's second; fast to converge), flown with the
    servo: every bound's excess over it on the fine step, relative (ReplayResult.bound_excess, with the
    manipulability floor's shortfall when there is one)."""
    method = MultipleShooting(Backend.COMPILED, opt=TEST_OPT, substep_bounds=substep_bounds)
    spec, guess, _, _ = method.start_guesses(problem, 2)[1]
    assert spec.name == "steered cubic"
    sol = method.solve(problem, guess=guess, progress=False)
    assert sol.success, sol.status
    flown = replay(problem, sol)
    return flown.bound_excess(), flown


CASES = ["reference", "reference, manipulability_min 1e-3", "150 deg in 40 s"]


@needs_cc
@pytest.mark.parametrize("name", CASES)
def test_flown_with_the_servo_no_bound_is_exceeded_by_more_than_1_percent(reference, name):
    problem = problems(reference)[name]
    excess, flown = flown_excess(problem, True)
    assert max(excess.values()) <= FLOOR, excess
    if problem.constraints:
        assert "manipulability_min" in excess
        assert flown.manipulability().min() >= (1 - FLOOR) * MANIP
    assert flown.final_attitude_error() < 1e-2  # and the slew is flown to its target


@needs_cc
@pytest.mark.parametrize("name", CASES)
def test_the_node_only_nlp_fails_that_check(reference, name):
    excess, flown = flown_excess(problems(reference)[name], False)
    assert max(excess.values()) > FLOOR, excess
