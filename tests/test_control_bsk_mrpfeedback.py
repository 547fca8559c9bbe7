"""Basilisk's own mrpFeedback unit test as a peer (marker ``oracle``): its 48 parametrised cases (integral
gain on/off, reaction wheels 4/0, integral limit 0/20, control law 0/1, wheel availability message
absent/on/off), with its inputs, through ``vscmg.control.mrp_feedback``, against Basilisk's mrpFeedback
module run here on the same inputs and schedule.

The schedule is that of Basilisk's test: calls every 0.5 s at t = 0, 0.5, 1 (priorTime == 0 makes the
first two dt = 0), a Reset at 1 s (the integral cleared, priorTime = 0), then calls at 1.5 (dt = 0) and 2.
The reaction wheels are not part of the model (docs/control.md): their momentum, the sum over the
available wheels of Js (gsHat . omega_BN_B + Omega) gsHat, is the law's ``rwMomentum_B`` input, formed here
from the case's wheel configuration.

Tolerance: none, bit for bit (torqueRequestBody and intFeedbackTorque at every call of every case):
the law does Basilisk's IEEE operations in Basilisk's order. Basilisk's own test asks for 1e-8 absolute.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from vscmg.control import mrp_feedback

pytestmark = pytest.mark.oracle

K, P, KNOWN = 0.15, 150.0, (1.0, 1.0, 1.0)
SIGMA_BR, OMEGA_BR_B = (0.3, -0.5, 0.7), (0.010, -0.020, 0.015)
OMEGA_RN_B, DOMEGA_RN_B = (-0.02, -0.01, 0.005), (0.0002, 0.0003, 0.0001)
ISC = (1000.0, 0.0, 0.0, 0.0, 800.0, 0.0, 0.0, 0.0, 800.0)
WHEEL_SPEEDS = (10.0, 25.0, 50.0, 100.0)
GS = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.577350269190, 0.577350269190, 0.577350269190)
JS = (0.1, 0.1, 0.1, 0.1)
RATE = 0.5  # [s] the task's period
DT = (0.0, 0.0, RATE, 0.0, RATE)  # mrpFeedback's dt at each call (priorTime == 0 twice, Reset before the 4th)
RESET_BEFORE = 3

CASES = list(itertools.product([0.01, -1.0], [4, 0], [0.0, 20.0], [0, 1], ["NO", "ON", "OFF"]))
"""Basilisk's parametrisation: intGain, rwNum, integralLimit, ctrlLaw, useRwAvailability."""


def case_id(c) -> str:
    Ki, rw, lim, law, avail = c
    return f"Ki{Ki:g}-rw{rw}-lim{lim:g}-law{law}-avail_{avail}"


def basilisk(Ki, rw_num, limit, law, avail, known=KNOWN):
    """Basilisk's mrpFeedback, set up and stepped as its unit test does: (torqueRequestBody,
    intFeedbackTorque), one row per call."""
    from Basilisk.architecture import messaging
    from Basilisk.fswAlgorithms import mrpFeedback
    from Basilisk.utilities import SimulationBaseClass, macros

    sim = SimulationBaseClass.SimBaseClass()
    sim.CreateNewProcess("proc").addTask(sim.CreateNewTask("task", macros.sec2nano(RATE)))
    fb = mrpFeedback.mrpFeedback()
    fb.ModelTag = "mrpFeedback"
    sim.AddModelToTask("task", fb)
    fb.K, fb.P, fb.Ki, fb.integralLimit, fb.controlLawType = K, P, Ki, limit, law
    fb.knownTorquePntB_B = list(known)
    guid = messaging.AttGuidMsgPayload()
    guid.sigma_BR, guid.omega_BR_B, guid.omega_RN_B, guid.domega_RN_B = SIGMA_BR, OMEGA_BR_B, OMEGA_RN_B, DOMEGA_RN_B
    veh = messaging.VehicleConfigMsgPayload()
    veh.ISCPntB_B = list(ISC)
    speeds = messaging.RWSpeedMsgPayload()
    speeds.wheelSpeeds = list(WHEEL_SPEEDS)
    msgs = [messaging.AttGuidMsg().write(guid), messaging.VehicleConfigMsg().write(veh),
            messaging.RWSpeedMsg().write(speeds)]
    fb.guidInMsg.subscribeTo(msgs[0])
    fb.vehConfigInMsg.subscribeTo(msgs[1])
    if rw_num > 0:
        cfg = messaging.RWArrayConfigMsgPayload()
        cfg.GsMatrix_B, cfg.JsList, cfg.numRW = list(GS), list(JS), rw_num
        msgs.append(messaging.RWArrayConfigMsg().write(cfg))
        fb.rwParamsInMsg.subscribeTo(msgs[-1])
        fb.rwSpeedsInMsg.subscribeTo(msgs[2])
    if avail != "NO":
        av = messaging.RWAvailabilityMsgPayload()
        av.wheelAvailability = [messaging.AVAILABLE if avail == "ON" else messaging.UNAVAILABLE] * 4
        msgs.append(messaging.RWAvailabilityMsg().write(av))
        fb.rwAvailInMsg.subscribeTo(msgs[-1])
    cmd, integral = fb.cmdTorqueOutMsg.recorder(), fb.intFeedbackTorqueOutMsg.recorder()
    sim.AddModelToTask("task", cmd)
    sim.AddModelToTask("task", integral)
    sim.InitializeSimulation()
    sim.ConfigureStopTime(macros.sec2nano(2 * RATE))
    sim.ExecuteSimulation()
    fb.Reset(1)
    sim.ConfigureStopTime(macros.sec2nano(4 * RATE))
    sim.ExecuteSimulation()
    assert list(cmd.times()) == [macros.sec2nano(k * RATE) for k in range(5)]
    return np.array(cmd.torqueRequestBody), np.array(integral.torqueRequestBody)


def wheel_momentum(rw_num, avail) -> np.ndarray:
    """The available wheels' spin momentum, sum of Js (gsHat . omega_BN_B + Omega) gsHat (the law's input)."""
    h = np.zeros(3)
    if rw_num == 0 or avail == "OFF":
        return h
    omega_BN_B = np.add(OMEGA_BR_B, OMEGA_RN_B)
    gs = np.reshape(GS, (4, 3))
    for i in range(rw_num):
        h += gs[i] * (JS[i] * (omega_BN_B @ gs[i] + WHEEL_SPEEDS[i]))
    return h


def ours(Ki, rw_num, limit, law, avail, known=KNOWN, wheels=True):
    f = mrp_feedback()
    I = np.reshape(ISC, (3, 3))
    z = np.zeros(3)
    L, Li = [], []
    for k, dt in enumerate(DT):
        if k == RESET_BEFORE:
            z = np.zeros(3)
        out = f(SIGMA_BR, OMEGA_BR_B, OMEGA_RN_B, DOMEGA_RN_B, I, z, dt, K, P, Ki, limit, law, known,
                wheel_momentum(rw_num, avail) if wheels else np.zeros(3))
        L.append(np.array(out[0], dtype=float).ravel())
        z = np.array(out[1], dtype=float).ravel()
        Li.append(np.array(out[2], dtype=float).ravel())
    return np.array(L), np.array(Li)


def relative(a, b) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max()) if np.abs(b).max() > 0 else float(np.abs(a).max())


def test_the_cases_are_basilisks_48():
    assert len(CASES) == 48 == len(set(CASES))


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_mrp_feedback_matches_basilisks_module(case):
    L_ref, int_ref = basilisk(*case)
    L, Li = ours(*case)
    assert np.array_equal(L, L_ref), relative(L, L_ref)
    assert np.array_equal(Li, int_ref), relative(Li, int_ref)
    assert np.any(Li != 0) == (case[0] > 0)  # z_u = z + [I] omega_BR: nonzero whenever the integral is on


@pytest.mark.parametrize("case", [CASES[0], CASES[-1]], ids=case_id)
def test_without_the_known_torque_every_call_misses_by_it(case):
    """The check can fail: a law that ignores the known torque (1, 1, 1) N m is off by exactly that in
    every component of every call, far outside the tolerance."""
    L_ref, _ = basilisk(*case)
    L, _ = ours(*case, known=(0.0, 0.0, 0.0))
    assert not np.array_equal(L, L_ref)
    assert np.allclose(L - L_ref, 1.0, rtol=0, atol=1e-12)


def test_the_wheel_cases_need_the_wheels_momentum():
    """The 16 cases with wheels on (4 wheels, availability absent or on) are not the wheel-less law: with
    rwMomentum_B = 0 they miss; the cases with wheels off do not depend on it."""
    on = [c for c in CASES if c[1] == 4 and c[4] != "OFF"]
    assert len(on) == 16
    for c in on:
        L_ref, _ = basilisk(*c)
        assert relative(ours(*c, wheels=False)[0], L_ref) > 1e-6, c
    off = [c for c in CASES if c not in on]
    for c in off[:4]:
        assert np.array_equal(ours(*c, wheels=False)[0], basilisk(*c)[0])
