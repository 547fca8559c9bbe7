"""The slew NLP without the translation: r_BN_N and v_BN_N are a cyclic coordinate of a slew without
gravity, so the NLP leaves them out and the solution recovers them by flying the full model.

Checks: the decision is structural (the reference spacecraft leaves the translation out; with gravity,
or with a node constraint on r, every state is carried); on a small problem the reduced NLP reaches the
full NLP's optimum from the same guess (1e-6 relative, the multi-start's "same optimum"); the recovered
trajectory satisfies the full model's shooting gaps at every node, flown by the model's own RK4 step,
and its translation is the one the full NLP solves for.
"""

from __future__ import annotations

import copy
import math

import casadi as cs
import numpy as np
import pytest

from vscmg.codegen import Backend
from vscmg.model.build import build_model
from vscmg.model.scenario import read_toml
from vscmg.ocp import MultipleShooting, NodeConstraint, problem_from_dict
from vscmg.ocp.interval import TRANSLATION, carried_states

from ocp_common import PROBLEM, TEST_OPT

GAP_TOL = 1e-8  # the NLP's tolerance on its gaps (IPOPT tol 1e-8, constraint violation far below it)


def small(intervals: int = 20, **slew):
    """The reference spacecraft on a coarse grid (fast), a 20 deg slew about b1 in 20 s (on coarse grids
    the 60 deg slew's path from the guess is chaotic: rounding alone picks the local optimum), with
    other [slew] keys as given."""
    source, data = read_toml(PROBLEM)
    data = copy.deepcopy(data)
    data["slew"]["intervals"] = intervals
    data["slew"]["sigma_BN_final"] = [math.tan(math.radians(20.0) / 4), 0.0, 0.0]
    data["slew"].update(slew)
    return data, source


@pytest.fixture(scope="module")
def problem():
    data, source = small()
    return problem_from_dict(data, f"{source} (20 deg, 20 intervals)")


@pytest.fixture(scope="module")
def solutions(problem):
    reduced = MultipleShooting(Backend.COMPILED, opt=TEST_OPT)
    full = MultipleShooting(Backend.COMPILED, opt=TEST_OPT, reduce=False)
    return reduced.solve(problem, progress=False), full.solve(problem, progress=False), reduced, full


def test_the_reference_spacecraft_leaves_the_translation_out(problem):
    model = build_model(problem.spacecraft)
    states = carried_states(model)
    assert set(states) == set(range(model.layout.nx)) - set(TRANSLATION)
    assert len(states) == 18


def test_gravity_keeps_every_state(problem):
    data, source = small()
    data["gravity"] = {"mu": 3.986004418e14}
    data["hub"]["r_CN_NInit"] = [7.0e6, 0.0, 0.0]
    data["hub"]["v_CN_NInit"] = [0.0, 7.5e3, 0.0]
    p = problem_from_dict(data, f"{source} (gravity)")
    model = build_model(p.spacecraft)
    assert carried_states(model) == tuple(range(model.layout.nx))
    tr, _ = MultipleShooting(Backend.CASADI).transcribe(p)
    assert not tr.reduced and tr.nx_node == model.layout.nx


def test_a_node_constraint_on_r_keeps_every_state(problem):
    on_r = NodeConstraint("r_BN_N", lambda x, sc: cs.sumsqr(x[0:3]), upper=1.0, key="test.r")
    tr, _ = MultipleShooting(Backend.CASADI).transcribe(problem.with_constraint(on_r))
    assert not tr.reduced and tr.nx_node == problem.layout.nx
    tr, _ = MultipleShooting(Backend.CASADI).transcribe(problem)
    assert tr.reduced and tr.nx_node == 18


def test_the_reduced_nlp_reaches_the_full_optimum_from_the_same_guess(solutions):
    red, full, mr, mf = solutions
    assert red.success and full.success
    assert red.w.size < full.w.size
    assert abs(red.objective - full.objective) <= 1e-6 * abs(full.objective)
    assert np.abs(red.u - full.u).max() <= 1e-4 * np.abs(full.u).max()
    assert np.abs(red.x - full.x).max() <= 1e-4 * np.abs(full.x).max()


def test_the_recovered_translation_satisfies_the_full_gaps(problem, solutions):
    """Each interval flown by the model's own RK4 step (``rk4_step``, the simulator's: not the
    transcription's code) from the recovered node lands on the next node, translation included."""
    red, full, _, _ = solutions
    model = build_model(problem.spacecraft)
    M = problem.steps_per_interval
    dt = problem.interval / M
    x, u = red.x, red.u
    gaps = []
    for k in range(problem.intervals):
        y = x[k]
        for _ in range(M):
            y = np.array(model["rk4_step"](y, u[k], dt)).ravel()
        gaps.append(y - x[k + 1])
    gaps = np.array(gaps)
    assert np.abs(gaps).max() <= GAP_TOL
    moved = np.abs(x[:, TRANSLATION] - x[0, TRANSLATION]).max()
    assert moved > 1e-3  # the translation moved (the hub turns about the system's centre of mass)
    # and it is the full NLP's translation, there a decision variable, here recovered
    assert np.abs(x[:, TRANSLATION] - full.x[:, TRANSLATION]).max() <= 1e-6 * moved
