"""Basilisk oracle for closed-loop scenarios: Basilisk's own VSCMG FSW chain flying vscmgStateEffector.

Tasks and modules, as docs/control.md describes them: one process with a ``dyn`` task (rate dt:
vscmgStateEffector, then spacecraft) and an ``fsw`` task (rate fsw_dt: simpleNav without noise,
inertial3D, attTrackingError, mrpFeedback, vscmgVelocitySteering, vscmgGimbalRateServo, then a
recorder of the servo's commands). The schedule ``dyn_first`` adds the dyn task first, ``fsw_first``
the fsw task first. With dyn_first the servo's command message is seeded with a zero command (the
effector reads it at t = 0, over a step of length 0). The FSW configuration message comes from
Basilisk's ``fswSetupVSCMGs`` (Js = IG1 + IW1, Jt = IG2 + IW2, Jg = IG3 + IW3, Iws = IW1);
mrpFeedback's ``ISCPntB_B`` is given by the caller (the cases use the whole spacecraft's inertia about
B at t = 0).

:func:`run` returns the open-loop oracle's JSON contract plus ``closed_loop``: the final sigma_BR, the
peak commanded torques (every FSW call), ``u`` (the commands, one row per call) and ``fsw_steps``.
"""

from __future__ import annotations

import time

import numpy as np

from vscmg.model.control_table import ControlConfig, NominalMomentum, Sampling, Schedule
from vscmg.model.energy import ENERGY_NAMES
from vscmg.model.params import Spacecraft

from .basilisk import _modules, add_gravity, execute_two_passes, final_states, spacecraft_with_vscmgs


def _fsw_modules():
    from Basilisk.architecture import messaging
    from Basilisk.fswAlgorithms import (attTrackingError, inertial3D, mrpFeedback, vscmgGimbalRateServo,
                                        vscmgVelocitySteering)
    from Basilisk.simulation import simpleNav
    from Basilisk.utilities import fswSetupVSCMGs

    return {"messaging": messaging, "attTrackingError": attTrackingError, "inertial3D": inertial3D,
            "mrpFeedback": mrpFeedback, "vscmgGimbalRateServo": vscmgGimbalRateServo,
            "vscmgVelocitySteering": vscmgVelocitySteering, "simpleNav": simpleNav, "fswSetupVSCMGs": fswSetupVSCMGs}


class ClosedLoopSim:
    """A built Basilisk simulation of ``sc`` flown by the FSW chain of ``ctrl``."""

    def __init__(self, sc: Spacecraft, ctrl: ControlConfig, dt: float, steps: int, ISCPntB_B, record: bool = True):
        if ctrl.sampling is not Sampling.BASILISK or ctrl.h_bar is not NominalMomentum.JS:
            raise ValueError("Basilisk has only its own sampling and nominal momentum (the defaults)")
        m, f = _modules(), _fsw_modules()
        msg = f["messaging"]
        self.sc, self.ctrl, self.steps = sc, ctrl, int(steps)
        self.dt_ns = int(round(dt * 1e9))
        self.fsw_ns = self.dt_ns * ctrl.steps_per_fsw
        if abs(self.dt_ns * 1e-9 - dt) > 1e-12 * dt:
            raise ValueError(f"dt = {dt!r} s is not a whole number of nanoseconds (Basilisk's clock)")
        sim = m["SimulationBaseClass"].SimBaseClass()
        proc = sim.CreateNewProcess("oracleProcess")
        order = [("dyn", self.dt_ns), ("fsw", self.fsw_ns)]
        if ctrl.schedule is Schedule.FSW_FIRST:
            order.reverse()
        for name, rate in order:
            proc.addTask(sim.CreateNewTask(name, rate))

        scObject, self.integrator, eff, self.configs = spacecraft_with_vscmgs(m, sc)
        self.grav = add_gravity(m, scObject, sc.mu)
        sim.AddModelToTask("dyn", eff)
        sim.AddModelToTask("dyn", scObject)

        nav = f["simpleNav"].SimpleNav()
        nav.ModelTag = "simpleNav"
        nav.scStateInMsg.subscribeTo(scObject.scStateOutMsg)
        ref = f["inertial3D"].inertial3D()
        ref.ModelTag = "inertial3D"
        ref.sigma_R0N = [float(v) for v in ctrl.sigma_RN]
        err = f["attTrackingError"].attTrackingError()
        err.ModelTag = "attTrackingError"
        err.attNavInMsg.subscribeTo(nav.attOutMsg)
        err.attRefInMsg.subscribeTo(ref.attRefOutMsg)
        veh = msg.VehicleConfigMsgPayload()
        veh.ISCPntB_B = np.asarray(ISCPntB_B, dtype=float).ravel().tolist()
        self.vehMsg = msg.VehicleConfigMsg().write(veh)
        fb = f["mrpFeedback"].mrpFeedback()
        fb.ModelTag = "mrpFeedback"
        fb.K, fb.P, fb.Ki = float(ctrl.K), float(ctrl.P), float(ctrl.Ki)
        fb.integralLimit = float(ctrl.integralLimit)
        fb.controlLawType = int(ctrl.controlLawType)
        fb.knownTorquePntB_B = [float(v) for v in ctrl.knownTorquePntB_B]
        fb.guidInMsg.subscribeTo(err.attGuidOutMsg)
        fb.vehConfigInMsg.subscribeTo(self.vehMsg)

        setup = f["fswSetupVSCMGs"]
        setup.clearSetup()
        for d in sc.vscmgs:
            setup.create(np.array(d.gsHat0_B), np.array(d.gtHat0_B), np.array(d.ggHat_B), d.IG1, d.IG2, d.IG3,
                         d.IW1, d.IW2, d.IW3, d.Omega, d.gamma, d.gammaDot)
        self.paramsMsg = setup.writeConfigMessage()
        setup.clearSetup()
        steer = f["vscmgVelocitySteering"].VscmgVelocitySteering()
        steer.ModelTag = "vscmgVelocitySteering"
        steer.setMu(float(ctrl.mu))
        steer.setW0_s([float(v) for v in ctrl.W0_s])
        steer.setW_g([float(v) for v in ctrl.W_g])
        steer.vscmgParamsInMsg.subscribeTo(self.paramsMsg)
        steer.vehControlInMsg.subscribeTo(fb.cmdTorqueOutMsg)
        steer.attNavInMsg.subscribeTo(nav.attOutMsg)
        steer.attGuideInMsg.subscribeTo(err.attGuidOutMsg)
        steer.speedsInMsg.subscribeTo(eff.speedOutMsg)
        servo = f["vscmgGimbalRateServo"].VscmgGimbalRateServo()
        servo.ModelTag = "vscmgGimbalRateServo"
        servo.setK_gammaDot(float(ctrl.K_gammaDot))
        servo.vsmcgParamsInMsg.subscribeTo(self.paramsMsg)
        servo.vscmgRefStatesInMsg.subscribeTo(steer.vscmgRefStatesOutMsg)
        servo.attInMsg.subscribeTo(nav.attOutMsg)
        servo.speedsInMsg.subscribeTo(eff.speedOutMsg)
        eff.cmdsInMsg.subscribeTo(servo.cmdsOutMsg)
        if ctrl.schedule is Schedule.DYN_FIRST:
            servo.cmdsOutMsg.write(msg.VSCMGArrayTorqueMsgPayload())  # read at t = 0, over a zero-length step
        for mod in (nav, ref, err, fb, steer, servo):
            sim.AddModelToTask("fsw", mod)
        self.cmdLog = self.guidLog = None
        if record:  # the commands and the guidance of every FSW call (off for timing)
            self.cmdLog = servo.cmdsOutMsg.recorder()
            self.guidLog = err.attGuidOutMsg.recorder()
            sim.AddModelToTask("fsw", self.cmdLog)
            sim.AddModelToTask("fsw", self.guidLog)
        self.sim, self.scObject, self.eff = sim, scObject, eff
        self.keep = (nav, ref, err, fb, steer, servo)

    def execute(self) -> tuple[dict, dict, float]:
        self.sim.InitializeSimulation()
        return execute_two_passes(self.sim, self.dt_ns * self.steps, self.scObject)


def run(sc: Spacecraft, ctrl: ControlConfig, dt: float, steps: int, ISCPntB_B) -> dict:
    """Fly ``sc`` with Basilisk's chain for ``steps`` RK4 steps of ``dt``; the open-loop JSON contract
    plus ``closed_loop`` (see the module docstring)."""
    s = ClosedLoopSim(sc, ctrl, dt, steps, ISCPntB_B)
    initial, final, wall = s.execute()
    n = sc.n
    out = final_states(s.scObject, s.eff)
    for key in ENERGY_NAMES:
        out[key] = {"initial": initial[key], "final": final[key]}
    out["steps"] = int(steps)
    out["wall_s"] = wall
    ug = np.asarray(s.cmdLog.gimbalTorque, dtype=float)[:, :n]
    us = np.asarray(s.cmdLog.wheelTorque, dtype=float)[:, :n]
    sig = np.asarray(s.guidLog.sigma_BR, dtype=float)
    out["closed_loop"] = {
        "sigma_BR_last_fsw": sig[-1].tolist(),
        "peak_gimbal_torque": float(np.abs(ug).max()), "peak_wheel_torque": float(np.abs(us).max()),
        "u": np.hstack([ug, us]), "fsw_steps": int(ug.shape[0]),
    }
    return out


def time_per_step(sc: Spacecraft, ctrl: ControlConfig, dt: float, steps: int, ISCPntB_B) -> tuple[float, float]:
    """(wall, CPU) seconds per dynamics step of Basilisk's ExecuteSimulation, FSW calls included, no
    recorders (building and initialising excluded)."""
    s = ClosedLoopSim(sc, ctrl, dt, steps, ISCPntB_B, record=False)
    s.sim.InitializeSimulation()
    s.sim.ConfigureStopTime(s.dt_ns * steps)
    w0, c0 = time.perf_counter(), time.process_time()
    s.sim.ExecuteSimulation()
    return (time.perf_counter() - w0) / steps, (time.process_time() - c0) / steps
