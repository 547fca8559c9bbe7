"""The ``[control]`` table of a scenario file: Basilisk's VSCMG flight-software chain, validated.

A scenario with a ``[control]`` table is flown closed loop (``vscmg.control``, docs/control.md):
``inertial3D`` -> ``attTrackingError`` -> ``mrpFeedback`` -> ``vscmgVelocitySteering`` ->
``vscmgGimbalRateServo`` every ``fsw_dt``, the commands held over the RK4 steps of ``[integrator]``.
Keys use Basilisk's names, SI units, angles in rad. This module only reads numbers (it is part of the
parameter layer); the laws themselves are in ``vscmg.control``.

Two project options select textbook variants of Basilisk's behaviour (never the default):
``sampling = "synchronous"`` samples the devices at the same instant as the hub (Basilisk's device
sample is one dynamics step stale), ``h_bar = "Iws"`` takes the steering's nominal momentum from the
wheel inertia Iws instead of Basilisk's Js = IG1 + IW1.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

from . import validate
from .validate import MAX_STEPS, InputError, Reader

Vec3 = tuple[float, float, float]


class Schedule(enum.Enum):
    """Which Basilisk task runs first at a common time stamp (docs/control.md, the schedule table)."""

    DYN_FIRST = "dyn_first"
    """Dynamics task first (default): the FSW at t_k sees the hub at t_k and the devices at t_k - dt."""
    FSW_FIRST = "fsw_first"
    """FSW task first: the FSW at t_k sees the hub at t_k - dt and the devices at t_k - 2 dt."""


class Sampling(enum.Enum):
    """Which device sample the FSW sees."""

    BASILISK = "basilisk"
    """As Basilisk (default): the effector's speed message is one dynamics step stale."""
    SYNCHRONOUS = "synchronous"
    """Textbook: the devices are sampled at the same instant as the hub."""


class NominalMomentum(enum.Enum):
    """Which inertia the steering's nominal wheel momentum h_bar_i = J Omega0_i uses."""

    JS = "Js"
    """As Basilisk (default): Js = IG1 + IW1, the whole device about the spin axis."""
    IWS = "Iws"
    """Textbook (Basilisk's documentation): Iws = IW1, the wheel alone."""


@dataclass(frozen=True)
class ControlConfig:
    """The parameters of the FSW chain (Basilisk names; one entry per device for the weights)."""

    sigma_RN: Vec3  # [-] fixed inertial target attitude; omega_RN = 0
    K: float  # [N m] mrpFeedback attitude gain
    P: float  # [N m s] mrpFeedback rate gain
    Ki: float  # [1/s] integral gain; <= 0 turns the integral off
    mu: float  # [-] steering: W_s = W0_s exp(-mu delta)
    W0_s: tuple[float, ...]  # [-] wheel-mode weights, one per device
    W_g: tuple[float, ...]  # [-] gimbal-mode weights, one per device
    K_gammaDot: float  # [1/s] servo gimbal-rate gain
    fsw_dt: float  # [s] FSW period, a whole number of integrator steps
    steps_per_fsw: int  # fsw_dt / dt
    integralLimit: float = 0.0  # [N m s] clip of each integral component (Basilisk: 0 clips to 0)
    controlLawType: int = 0  # 0 or 1 (mrpFeedback)
    knownTorquePntB_B: Vec3 = (0.0, 0.0, 0.0)  # [N m] known external torque on the body, in B (mrpFeedback)
    schedule: Schedule = Schedule.DYN_FIRST
    sampling: Sampling = Sampling.BASILISK
    h_bar: NominalMomentum = NominalMomentum.JS

    @property
    def integral_on(self) -> bool:
        return self.Ki > 0

    @property
    def fsw_period(self) -> float:
        """fsw_dt on Basilisk's clock, which counts whole nanoseconds: the dt mrpFeedback sees."""
        return round(self.fsw_dt * 1e9) * 1e-9


REQUIRED = ("sigma_RN", "K", "P", "Ki", "mu", "W0_s", "W_g", "K_gammaDot", "fsw_dt")
OPTIONAL = ("integralLimit", "controlLawType", "knownTorquePntB_B", "schedule", "sampling", "h_bar")


def parse_control(source: str, table: Any, n_devices: int, dt: float) -> ControlConfig:
    """Validate ``[control]`` of ``source`` for ``n_devices`` devices and integrator step ``dt``.

    Every problem is an ``InputError``: one ``file: control.key: what`` line.
    """

    r = Reader(source, "control", table)
    r.check_keys(dict.fromkeys(REQUIRED, ""), dict.fromkeys(OPTIONAL, ""))
    t = r.table
    vals: dict[str, Any] = {"sigma_RN": r.get("sigma_RN", "vec3")}
    for k in ("K", "P", "K_gammaDot", "fsw_dt"):
        vals[k] = r.get(k, "scalar", positive=True)
    vals["Ki"] = r.get("Ki", "scalar")
    vals["mu"] = r.get("mu", "scalar", nonnegative=True)
    for k in ("W0_s", "W_g"):
        vals[k] = _weights(r, k, t[k], n_devices)
    if "integralLimit" in t:
        vals["integralLimit"] = r.get("integralLimit", "scalar", nonnegative=True)
    if "controlLawType" in t:
        vals["controlLawType"] = validate.integer(r.source, r.full_key("controlLawType"), t["controlLawType"], 0, 1)
    if "knownTorquePntB_B" in t:
        vals["knownTorquePntB_B"] = r.get("knownTorquePntB_B", "vec3")
    if "h_bar" in t:
        vals["h_bar"] = validate.member(r.source, r.full_key("h_bar"), NominalMomentum, r.get("h_bar", "str"))
    vals.update(read_schedule(r))
    vals["steps_per_fsw"] = whole_steps(r, "fsw_dt", vals["fsw_dt"], dt)
    return ControlConfig(**vals)


def read_schedule(r: Reader) -> dict:
    """The optional ``schedule`` and ``sampling`` keys of a table that runs on the FSW task ([control],
    [mpc]): the members given, checked together."""
    vals = {}
    for key, enum_cls in (("schedule", Schedule), ("sampling", Sampling)):
        if key in r.table:
            vals[key] = validate.member(r.source, r.full_key(key), enum_cls, r.get(key, "str"))
    if vals.get("sampling") is Sampling.SYNCHRONOUS and vals.get("schedule") is Schedule.FSW_FIRST:
        raise r.err("sampling", "'synchronous' sampling has no fsw_first variant (leave schedule out)")
    return vals


def whole_steps(r: Reader, key: str, period: float, dt: float) -> int:
    """``period`` (the value of ``key``) as a whole number of integrator steps ``dt``."""
    ratio = period / dt
    if not ratio <= MAX_STEPS:  # (also inf: 1e300 / 1e-9 overflows)
        raise r.err(key, f"{period:g} s is {ratio:.3g} steps of integrator.dt = {dt:g} s: more "
                         f"than the {MAX_STEPS:.0e} RK4 steps one run takes")
    m = round(ratio)
    if m < 1 or abs(ratio - m) > 1e-9 * max(1.0, ratio):
        raise r.err(key, f"must be a whole multiple of integrator.dt = {dt} (got {ratio:.9g} steps)")
    return int(m)


def _weights(r, key: str, value, n: int) -> tuple[float, ...]:
    if isinstance(value, list):
        if len(value) != n:
            raise r.err(key, f"expected {n} weights (one per [[vscmg]]) or one number, got {len(value)}")
        return tuple(validate.number(r.source, r.full_key(f"{key}[{j}]"), v, positive=True)
                     for j, v in enumerate(value))
    return (r.get(key, "scalar", positive=True),) * n


def nominal_momentum(sc, ctrl: ControlConfig) -> float:
    """vscmgVelocitySteering's h_bar: the signed mean over the devices of J_i Omega0_i, with the
    initial wheel speeds and J = Js = IG1 + IW1 (Basilisk) or Iws = IW1 (``h_bar = "Iws"``)."""
    if ctrl.h_bar is NominalMomentum.JS:
        h = [(v.IG1 + v.IW1) * v.Omega for v in sc.vscmgs]
    else:
        h = [v.IW1 * v.Omega for v in sc.vscmgs]
    return sum(h) / len(h)


def check_nominal_momentum(source: str, sc, ctrl: ControlConfig) -> None:
    """A zero signed mean of the initial wheel momenta leaves the steering's delta undefined."""

    h = nominal_momentum(sc, ctrl)
    if not abs(h) > 0:
        raise InputError(source, "vscmg.Omega", "the signed mean of J Omega over the devices (the steering's "
                         "nominal momentum h_bar) is zero: delta = det(D1 D1^T / h_bar^2) is undefined")
