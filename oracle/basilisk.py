"""Basilisk oracle: run a :class:`~vscmg.model.params.Spacecraft` through Basilisk's ``vscmgStateEffector``.

Basilisk (PyPI ``bsk``) is an optional extra (``pip install -e .[oracle]``). It is imported lazily, inside
the functions that need it; :func:`available` says whether it can be imported.

The set-up mirrors Basilisk's own ``test_VSCMGStateEffector_integrated.py``:

* one ``spacecraft.Spacecraft`` hub with the scenario's mass properties and initial conditions.
  ``r_CN_NInit`` and ``v_CN_NInit`` are those of the total centre of mass C (hub plus devices, with the
  devices' initial gimbal angles); Basilisk starts the hub point B at ``r_BN = r_CN - [NB] c_B`` and
  ``v_BN = v_CN - [NB] (omega_BN_B x c_B + c'_B)``, where ``c'_B`` is the body-frame rate of the centre
  of mass (non-zero for fully coupled devices with gimbal rate or wheel speed). All outputs are of B;
* one ``VSCMGStateEffector`` holding one ``VSCMGConfigMsgPayload`` per device, in file order;
* one stand-alone ``VSCMGArrayTorqueMsg`` with the constant commanded torques ``u_s`` (wheel) and
  ``u_g`` (gimbal), subscribed to by the effector;
* optional point-mass gravity: one central ``GravBodyData`` with ``mu`` (planet at the origin, no
  ephemeris message);
* Basilisk's RK4 integrator (``svIntegratorRK4``, also its default) with a task period ``dt`` (on
  Basilisk's nanosecond clock, so ``dt`` must be a whole number of ns). The effector is scheduled
  before the spacecraft: at each task pass the effector conditions the commands
  (``ConfigureVSCMGRequests``, see :mod:`vscmg.oracle.requests`) from the states at the start of the
  step, then the spacecraft integrates one step with those torques held constant.

Energy and momentum are the spacecraft's own outputs (``totOrbEnergy``, ``totRotEnergy``,
``totOrbAngMomPntN_N``, ``totRotAngMomPntC_N``), read after the pass at t = 0 and at the end.

The output follows the JSON contract of ``vscmg simulate --json`` (README, "Command line").
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from vscmg.model.energy import ENERGY_NAMES
from vscmg.model.params import Mode, Spacecraft, Vscmg

MISSING = "Basilisk (bsk) is not installed: pip install -e .[oracle]"

#: Basilisk's ``VSCMGModel`` enumeration value for each mode.
MODE_CODE = {Mode.BALANCED: 0, Mode.JITTER_SIMPLE: 1, Mode.JITTER_FULLY_COUPLED: 2}

#: Vector fields of ``VSCMGConfigMsgPayload`` copied from :class:`Vscmg` (Basilisk wants 3x1 columns).
VECTOR_FIELDS = ("rGB_B", "gsHat0_B", "gtHat0_B", "ggHat_B", "rGcG_G")
#: Scalar fields copied as they are (same names in Basilisk and in :class:`Vscmg`).
SCALAR_FIELDS = (
    "Omega", "gamma", "gammaDot", "IW1", "IW2", "IW3", "IG1", "IG2", "IG3", "IG12", "IG13", "IG23",
    "U_s", "U_d", "l", "L", "massW", "massG",
    "u_s_max", "u_g_max", "u_s_min", "u_g_min", "Omega_max", "u_s_f", "u_g_f",
    "wheelLinearFrictionRatio", "gimbalLinearFrictionRatio", "gammaDot_max",
)



def available() -> bool:
    """Whether Basilisk's ``vscmgStateEffector`` and ``spacecraft`` can be imported."""
    try:
        _modules()
    except ImportError:
        return False
    return True


def _modules() -> dict[str, Any]:
    """Import the Basilisk modules the driver needs, or raise a clear ImportError."""
    try:
        from Basilisk.architecture import messaging
        from Basilisk.simulation import gravityEffector, spacecraft, svIntegrators, vscmgStateEffector
        from Basilisk.utilities import SimulationBaseClass, macros
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(MISSING) from exc
    return {
        "messaging": messaging, "gravityEffector": gravityEffector, "spacecraft": spacecraft,
        "svIntegrators": svIntegrators, "vscmgStateEffector": vscmgStateEffector,
        "SimulationBaseClass": SimulationBaseClass, "macros": macros,
    }


def _col(v) -> list[list[float]]:
    return [[float(x)] for x in v]


def config_payload(dev: Vscmg, messaging=None):
    """One Basilisk ``VSCMGConfigMsgPayload`` holding every field of ``dev``.

    Fields the installed payload does not have (older Basilisk versions lack ``gimbalLinearFrictionRatio``
    and the gimbal products of inertia) are skipped.
    """
    if messaging is None:
        messaging = _modules()["messaging"]
    cfg = messaging.VSCMGConfigMsgPayload()
    cfg.VSCMGModel = MODE_CODE[dev.mode]
    for name in VECTOR_FIELDS:
        setattr(cfg, name, _col(getattr(dev, name)))
    for name in SCALAR_FIELDS:
        if hasattr(cfg, name):
            setattr(cfg, name, float(getattr(dev, name)))
    return cfg


def spacecraft_with_vscmgs(m: dict, sc: Spacecraft):
    """Basilisk's spacecraft with the hub of ``sc`` (integrated by RK4) and its VSCMG effector holding
    every device: (scObject, integrator, effector, the devices' config payloads), all to be kept alive."""
    scObject = m["spacecraft"].Spacecraft()
    scObject.ModelTag = "spacecraftBody"
    hub = sc.hub
    scObject.hub.mHub = float(hub.mHub)
    scObject.hub.r_BcB_B = _col(hub.r_BcB_B)
    scObject.hub.IHubPntBc_B = [[float(x) for x in row] for row in hub.IHubPntBc_B]
    scObject.hub.r_CN_NInit = _col(hub.r_CN_NInit)
    scObject.hub.v_CN_NInit = _col(hub.v_CN_NInit)
    scObject.hub.sigma_BNInit = _col(hub.sigma_BNInit)
    scObject.hub.omega_BN_BInit = _col(hub.omega_BN_BInit)
    integrator = m["svIntegrators"].svIntegratorRK4(scObject)
    scObject.setIntegrator(integrator)
    eff = m["vscmgStateEffector"].VSCMGStateEffector()
    eff.ModelTag = "VSCMGs"
    configs = [config_payload(dev, m["messaging"]) for dev in sc.vscmgs]
    for cfg in configs:
        eff.AddVSCMG(cfg)
    scObject.addStateEffector(eff)
    return scObject, integrator, eff, configs


def add_gravity(m: dict, scObject, mu: float | None):
    """A point-mass central body of ``mu`` on the spacecraft (None without gravity); keep it alive."""
    if mu is None:
        return None
    grav = m["gravityEffector"].GravBodyData()
    grav.planetName = "earth_planet_data"
    grav.mu = float(mu)
    grav.isCentralBody = True
    scObject.gravField.gravBodies = m["spacecraft"].GravBodyVector([grav])
    return grav


def energy_of(scObject) -> dict[str, Any]:
    """The spacecraft's current energy and momentum outputs (valid once a task pass has run)."""
    return {k: (float(getattr(scObject, k)) if k.endswith("Energy")
                else np.asarray(getattr(scObject, k), dtype=float).ravel().tolist()) for k in ENERGY_NAMES}


def state_of(scObject, name: str) -> np.ndarray:
    return np.asarray(scObject.dynManager.getStateObject(name).getState(), dtype=float).ravel()


def final_states(scObject, eff) -> dict[str, list]:
    """The hub's and the devices' states of the JSON contract (``vscmg simulate --json``), now."""
    hub = scObject.hub
    return {k: state_of(scObject, name).tolist() for k, name in (
        ("r_BN_N", hub.nameOfHubPosition), ("v_BN_N", hub.nameOfHubVelocity), ("sigma_BN", hub.nameOfHubSigma),
        ("omega_BN_B", hub.nameOfHubOmega), ("gamma", eff.nameOfVSCMGGammasState),
        ("gammaDot", eff.nameOfVSCMGGammaDotsState), ("Omega", eff.nameOfVSCMGOmegasState))}


def execute_two_passes(sim, stop_ns: int, scObject) -> tuple[dict, dict, float]:
    """The pass at t = 0 (which integrates nothing but computes the initial energy and momentum), then
    the run to ``stop_ns``: (initial figures, final figures, seconds in ``ExecuteSimulation`` only)."""
    sim.ConfigureStopTime(0)
    t0 = time.perf_counter()
    sim.ExecuteSimulation()
    wall = time.perf_counter() - t0
    initial = energy_of(scObject)
    sim.ConfigureStopTime(stop_ns)
    t0 = time.perf_counter()
    sim.ExecuteSimulation()
    wall += time.perf_counter() - t0
    return initial, energy_of(scObject), wall


class _Sim:
    """A built (not yet initialised) Basilisk simulation of one spacecraft."""

    def __init__(self, sc: Spacecraft, dt: float, steps: int, log_every: int = 0):
        m = _modules()
        self.m, self.sc, self.dt, self.steps = m, sc, float(dt), int(steps)
        macros = m["macros"]
        self.dt_ns = int(macros.sec2nano(self.dt))
        if self.dt_ns <= 0:
            raise ValueError(f"dt = {dt} s is below Basilisk's 1 ns clock resolution")
        if abs(self.dt_ns * 1e-9 - self.dt) > 1e-12 * self.dt:
            raise ValueError(f"dt = {dt!r} s is not a whole number of nanoseconds (Basilisk's clock)")

        self.sim = m["SimulationBaseClass"].SimBaseClass()
        proc = self.sim.CreateNewProcess("oracleProcess")
        proc.addTask(self.sim.CreateNewTask("oracleTask", self.dt_ns))

        scObject, self.integrator, eff, self.configs = spacecraft_with_vscmgs(m, sc)

        cmd = m["messaging"].VSCMGArrayTorqueMsgPayload()
        # The payload holds fixed-size arrays (MAX_EFF_CNT); pad with zeros.
        n_max = len(cmd.wheelTorque)
        if sc.n > n_max:
            raise ValueError(f"Basilisk supports at most {n_max} VSCMGs per effector, got {sc.n}")
        pad = [0.0] * (n_max - sc.n)
        cmd.wheelTorque = [float(d.u_s) for d in sc.vscmgs] + pad
        cmd.gimbalTorque = [float(d.u_g) for d in sc.vscmgs] + pad
        self.cmdMsg = m["messaging"].VSCMGArrayTorqueMsg().write(cmd)
        eff.cmdsInMsg.subscribeTo(self.cmdMsg)

        # Effector first, then the spacecraft (as Basilisk's integrated test does).
        self.sim.AddModelToTask("oracleTask", eff)
        self.sim.AddModelToTask("oracleTask", scObject)

        self.grav = add_gravity(m, scObject, sc.mu)

        # Energy and momentum are read from the spacecraft's attributes after the t = 0 pass and at the end
        # (a ``scObject.logger`` is a Python module called every step: it would slow the run down).

        self.stateLog = None
        if log_every > 0:
            self.stateLog = scObject.scStateOutMsg.recorder(self.dt_ns * int(log_every))
            self.sim.AddModelToTask("oracleTask", self.stateLog)

        self.scObject, self.eff = scObject, eff
        self.initial: dict[str, Any] = {}
        self.final: dict[str, Any] = {}

    def initialize(self) -> None:
        self.sim.InitializeSimulation()

    def execute(self) -> float:
        """Run the simulation (:func:`execute_two_passes`: initial figures in :attr:`initial`, final ones
        in :attr:`final`); return the wall time of ``ExecuteSimulation`` alone."""
        self.initial, self.final, wall = execute_two_passes(self.sim, self.dt_ns * self.steps, self.scObject)
        return wall

    def state(self, name: str) -> np.ndarray:
        return state_of(self.scObject, name)


def run(sc: Spacecraft, dt: float, steps: int, log_every: int = 0) -> dict:
    """Simulate ``sc`` with Basilisk for ``steps`` RK4 steps of ``dt`` seconds.

    Returns the JSON contract of ``vscmg simulate --json``: ``r_BN_N``, ``v_BN_N``, ``sigma_BN``, ``omega_BN_B``
    (final 3-lists, of the hub point B), ``gamma``, ``gammaDot``, ``Omega`` (final, one per device, in
    file order), ``theta`` (an extra: final wheel angles of the jitter devices only, in file order),
    ``totOrbEnergy``, ``totRotEnergy``, ``totOrbAngMomPntN_N``, ``totRotAngMomPntC_N`` (each
    ``{"initial": ..., "final": ...}``, Basilisk's spacecraft outputs at t = 0 and at the end), ``steps``
    and ``wall_s`` (seconds in ``ExecuteSimulation`` only). With ``log_every > 0`` also ``"log"``: numpy
    arrays ``t`` [s], ``sigma_BN``, ``omega_BN_B``, ``r_BN_N`` (one row every ``log_every`` steps,
    starting at t = 0).
    """
    s = _Sim(sc, dt, steps, log_every)
    s.initialize()
    wall = s.execute()
    eff = s.eff
    out: dict[str, Any] = final_states(s.scObject, eff)
    # Extra (not in the CLI contract): wheel angles of the devices that carry theta, in file order.
    out["theta"] = s.state(eff.nameOfVSCMGThetasState).tolist() if any(d.mode.has_theta for d in sc.vscmgs) else []
    for key in ENERGY_NAMES:
        out[key] = {"initial": s.initial[key], "final": s.final[key]}
    out["steps"] = int(steps)
    out["wall_s"] = wall
    if s.stateLog is not None:
        rec = s.stateLog
        out["log"] = {
            "t": np.asarray(rec.times(), dtype=float) * 1e-9,
            "sigma_BN": np.asarray(rec.sigma_BN, dtype=float),
            "omega_BN_B": np.asarray(rec.omega_BN_B, dtype=float),
            "r_BN_N": np.asarray(rec.r_BN_N, dtype=float),
        }
    return out


def time_per_step(sc: Spacecraft, dt: float, steps: int) -> float:
    """Seconds per step of Basilisk's ``ExecuteSimulation`` alone (building and initialising excluded)."""
    if steps <= 0:
        raise ValueError("steps must be positive")
    s = _Sim(sc, dt, steps)
    s.initialize()
    return s.execute() / steps
