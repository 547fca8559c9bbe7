"""Basilisk's FSW chain side by side (marker ``oracle``): vscmg.oracle.control builds Basilisk's own
modules (simpleNav, inertial3D, attTrackingError, mrpFeedback, vscmgVelocitySteering,
vscmgGimbalRateServo) in their task order against vscmgStateEffector, and our closed loop flies the same
case.

Tolerances: every final state vector within 1e-9 relative to its norm (1e-12 absolute below a norm of
1e-3), and every commanded torque of every FSW call within 1e-9 of the largest one (the commands show
the sampling and hold intervals call by call, not only their end result). Each random case is first
shown to be well conditioned, as the open-loop oracle tests do: a 1e-12 relative nudge of the initial
body rate moves the end by less than 1/100 of the tolerance.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from vscmg.model.build import build_model
from vscmg.model.scenario import load_scenario
from vscmg.sim.closed_loop import ClosedLoop

from control_cases import (CONTROL_CASES, SPECS, STATE_KEYS, STATE_TOL, case_path, random_case, spec_id,
                           state_error)

pytestmark = pytest.mark.oracle


def basilisk(scn, ISCPntB_B):
    from vscmg.oracle.control import run

    return run(scn.spacecraft, scn.control, scn.integrator.dt, scn.integrator.steps, ISCPntB_B)


@pytest.mark.parametrize("name", CONTROL_CASES)
def test_recorded_closed_loop_results_are_reproduced(name):
    """The shipped *.bsk.json are what this Basilisk chain gives now (the oracle driver is right)."""
    scn = load_scenario(case_path(name))
    ref = json.loads(case_path(name).with_suffix(".bsk.json").read_text())
    cl = ClosedLoop(build_model(scn.spacecraft), scn)
    live = basilisk(scn, cl.numbers.ISCPntB_B)
    for k in STATE_KEYS:
        assert state_error(live[k], ref[k]) < 1e-14, k
    assert live["closed_loop"]["fsw_steps"] == ref["closed_loop"]["fsw_steps"]
    assert live["closed_loop"]["peak_gimbal_torque"] == ref["closed_loop"]["peak_gimbal_torque"]


def nudged_amplification(cl: ClosedLoop, res) -> float:
    x0 = cl.x0.copy()
    lay = cl.model.layout
    cl.x0 = x0.copy()
    cl.x0[lay.omega_BN_B] *= 1 + 1e-12
    try:
        other = cl.run()
    finally:
        cl.x0 = x0
    return max(state_error(other.state(k), res.state(k)) for k in STATE_KEYS)


def test_the_random_cases_cover_the_brief():
    assert len(SPECS) >= 10
    assert {s.n for s in SPECS} == {1, 2, 3, 4, 5, 6}
    assert len({s.modes for s in SPECS if s.modes is not None}) == 3 and any(s.modes is None for s in SPECS)
    assert {s.schedule.value for s in SPECS} == {"dyn_first", "fsw_first"}
    assert {s.law for s in SPECS} == {0, 1}
    assert {s.integral for s in SPECS} == {"off", "limited", "unlimited"}
    assert {s.gravity for s in SPECS} == {True, False}
    assert min(s.steps_per_fsw for s in SPECS) == 1 and max(s.steps_per_fsw for s in SPECS) == 50


@pytest.mark.parametrize("spec", SPECS, ids=spec_id)
def test_random_closed_loop_matches_basilisk(spec):
    # the longest horizon (halving from the nominal one) where the run is well conditioned
    model = build_model(random_case(spec).spacecraft)
    for steps in (600, 300, 150):
        scn = random_case(spec, steps=steps)
        cl = ClosedLoop(model, scn)
        ours = cl.run()
        amplification = nudged_amplification(cl, ours)
        if amplification < STATE_TOL / 100:
            break
    else:
        pytest.fail(f"ill-conditioned even over {steps} steps (a 1e-12 nudge moved the end by {amplification:.2e})")
    ref = basilisk(scn, cl.numbers.ISCPntB_B)
    for k in STATE_KEYS:
        assert state_error(ours.state(k), ref[k]) < STATE_TOL, k
    u_ref = ref["closed_loop"]["u"]
    assert ours.fsw["u"].shape == u_ref.shape
    assert np.abs(ours.fsw["u"] - u_ref).max() < STATE_TOL * np.abs(u_ref).max()
    z = np.abs(ours.fsw["z"])
    if spec.integral == "limited":
        assert np.isclose(z.max(), scn.control.integralLimit, rtol=1e-12), "the integral limit must be reached"
    elif spec.integral == "unlimited":
        assert 0 < z.max() < scn.control.integralLimit
    else:
        assert z.max() == 0
