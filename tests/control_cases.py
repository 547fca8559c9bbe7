"""Closed-loop cases for the tests: the shipped two and random ones (shared by the oracle tests)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from vscmg.model.control_table import ControlConfig, Schedule
from vscmg.model.library import random_spacecraft
from vscmg.model.params import Integrator, Mode, Scenario

ROOT = Path(__file__).resolve().parents[1]
CONTROL_CASES = ("pyramid_slew60", "seed3_slew30")
STATE_KEYS = ("r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B", "gamma", "gammaDot", "Omega")
STATE_TOL, SMALL_NORM, SMALL_ABS = 1e-9, 1e-3, 1e-12


def case_path(name: str) -> Path:
    return ROOT / "examples" / "control" / f"{name}.toml"


def state_error(ours, ref) -> float:
    """Relative error of one final vector (absolute, scaled to the tolerance, for vectors of norm below
    1e-3), as the open-loop oracle tests measure it."""
    ours, ref = np.asarray(ours, float), np.asarray(ref, float)
    n = np.linalg.norm(ref)
    d = np.linalg.norm(ours - ref)
    return d / n if n >= SMALL_NORM else d * STATE_TOL / SMALL_ABS


@dataclasses.dataclass(frozen=True)
class Spec:
    n: int
    modes: Mode | None  # None: mixed
    schedule: Schedule
    law: int
    integral: str  # "off", "limited" (the limit is reached), "unlimited" (a limit never reached)
    gravity: bool
    steps_per_fsw: int
    seed: int
    known_torque: bool = False  # a non-zero knownTorquePntB_B (mrpFeedback)


SPECS = (
    Spec(1, Mode.BALANCED, Schedule.DYN_FIRST, 0, "off", False, 1, 11),
    Spec(2, Mode.JITTER_SIMPLE, Schedule.FSW_FIRST, 1, "unlimited", True, 5, 12),
    Spec(3, Mode.JITTER_FULLY_COUPLED, Schedule.DYN_FIRST, 0, "limited", False, 10, 13, known_torque=True),
    Spec(4, None, Schedule.FSW_FIRST, 0, "off", True, 50, 14),
    Spec(5, Mode.BALANCED, Schedule.DYN_FIRST, 1, "limited", True, 20, 15),
    Spec(6, Mode.JITTER_SIMPLE, Schedule.FSW_FIRST, 0, "unlimited", False, 2, 16),
    Spec(4, Mode.BALANCED, Schedule.DYN_FIRST, 1, "off", False, 50, 17),
    Spec(3, Mode.JITTER_FULLY_COUPLED, Schedule.FSW_FIRST, 1, "limited", True, 1, 18),
    Spec(2, None, Schedule.DYN_FIRST, 0, "unlimited", False, 25, 19),
    Spec(6, None, Schedule.DYN_FIRST, 1, "limited", True, 3, 20, known_torque=True),
    Spec(1, Mode.JITTER_FULLY_COUPLED, Schedule.FSW_FIRST, 1, "unlimited", False, 7, 21),
)


def spec_id(s: Spec) -> str:
    mode = "mixed" if s.modes is None else s.modes.value
    return (f"n{s.n}-{mode}-{s.schedule.value}-law{s.law}-int_{s.integral}-{'grav' if s.gravity else 'nograv'}"
            f"-M{s.steps_per_fsw}" + ("-known" if s.known_torque else ""))


def random_case(s: Spec, dt: float = 1e-3, steps: int = 600) -> Scenario:
    """A random spacecraft flown to a random target by a random (stable) FSW chain.

    The wheels all spin the same way (a non-zero nominal momentum h_bar); the single-device case has its
    gimbal axis along b3 (the one case where Basilisk's singular 3x3 solve is well defined).
    """
    rng = np.random.default_rng(s.seed)
    sc = random_spacecraft(rng, s.n, s.modes, gravity=s.gravity, omega_scale=0.02)
    devs = []
    for k, d in enumerate(sc.vscmgs):
        # realistic imbalances (the library's random ones, up to 0.06 kg m at 400 rad/s, shake the hub
        # with kN: no attitude controller is meant for that)
        ch = dict(Omega=float(rng.uniform(150, 400)), gamma=float(rng.uniform(-0.5, 0.5)),
                  gammaDot=float(rng.uniform(-0.02, 0.02)), U_s=float(rng.uniform(0, 2e-5)),
                  U_d=float(rng.uniform(0, 2e-6)))
        if s.n == 1:
            ch.update(gsHat0_B=(1.0, 0.0, 0.0), gtHat0_B=(0.0, 1.0, 0.0), ggHat_B=(0.0, 0.0, 1.0))
        devs.append(dataclasses.replace(d, **ch))
    sc = dataclasses.replace(sc, vscmgs=tuple(devs))
    sc = dataclasses.replace(sc, hub=dataclasses.replace(sc.hub, sigma_BNInit=tuple(rng.uniform(-0.1, 0.1, 3))))
    I = np.array(sc.hub.IHubPntBc_B).trace() / 3
    target = rng.normal(size=3)
    target *= math.tan(math.radians(rng.uniform(5, 20)) / 4) / np.linalg.norm(target)
    Ki = {"off": -1.0, "limited": 0.05, "unlimited": 0.05}[s.integral]
    limit = {"off": 0.0, "limited": 0.002, "unlimited": 1e6}[s.integral]
    K = float(rng.uniform(0.5, 1.5) * 0.02 * I)
    # the known torque from its own generator (the other cases' numbers stay as they were): a bias of
    # about K * 0.01, which the loop holds against with an attitude offset of that order
    known = np.random.default_rng(1000 + s.seed).normal(size=3) * 0.01 * K if s.known_torque else np.zeros(3)
    ctrl = ControlConfig(
        sigma_RN=tuple(target.tolist()), K=K, P=float(rng.uniform(0.5, 1.5) * 0.2 * I),
        Ki=Ki, mu=float(rng.uniform(0.5, 5)), W0_s=tuple(rng.uniform(50, 200, s.n).tolist()),
        W_g=tuple(rng.uniform(0.5, 2, s.n).tolist()), K_gammaDot=float(rng.uniform(2, 10)),
        fsw_dt=s.steps_per_fsw * dt, steps_per_fsw=s.steps_per_fsw, integralLimit=limit, controlLawType=s.law,
        schedule=s.schedule, knownTorquePntB_B=tuple(float(v) for v in known))
    return Scenario(sc, Integrator("rk4", dt, steps * dt), source=f"random:{spec_id(s)}", name=spec_id(s), control=ctrl)
