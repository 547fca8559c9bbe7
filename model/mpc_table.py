"""The ``[mpc]`` table of a scenario file: the onboard nonlinear MPC that flies the slew (docs/mpc.md).

A scenario with an ``[mpc]`` table (instead of ``[control]``) is flown closed loop by the MPC of
``vscmg.mpc``: every ``period`` it samples the state (with the FSW chain's sampling and scheduling
rules), re-optimises the rest of the slew on the model and holds the first torques over the period.
This module only reads and checks numbers (the parameter layer); the MPC itself is ``vscmg.mpc``.

Two forms (``form``):

* ``"shrinking"``: the minimum-torque slew to the target at the fixed end time ``intervals * period``
  (the ``vscmg slew`` problem, re-solved from where the spacecraft is), its horizon shrinking by one
  interval per call; from the end time on, a hold at the target ``hold_intervals`` periods ahead.
* ``"receding"``: ``intervals`` intervals ahead every call, a tracking cost on the attitude error, the
  body rates and the torques, and a terminal cost: arrivals without a fixed time, and holding.

The bounds are those of a slew problem's ``[slew]`` table, with the same keys and meaning. The flight
holds them; the prediction holds the state bounds (gimbal rate, wheel band, manipulability floor)
``bound_margin`` inside them, the margin that absorbs what one real-time iteration leaves of the
nonlinearity between two calls (docs/mpc.md measures it).

The first call's plan (``warm_start``): the warm-up from the constant guess (``"warm-up"``, the
default), the ground optimum of the shrinking form's slew computed before the flight (``"slew"``: what
``vscmg slew`` gives for the same problem), or such an optimum read from a ``vscmg slew --out`` file
(``.npz`` or ``.csv``, a path relative to the scenario file). The file is only named here; what it
holds is checked against the MPC's problem where it is read (``vscmg.mpc.plan``).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import validate
from .control_table import Sampling, Schedule, read_schedule, whole_steps
from .validate import InputError, Reader

Vec3 = tuple[float, float, float]


class Form(enum.Enum):
    SHRINKING = "shrinking"
    RECEDING = "receding"


class Hessian(enum.Enum):
    GAUSS_NEWTON = "gauss-newton"
    """The cost's Gauss-Newton Hessian (constraint curvature left out): positive semi-definite, no
    multipliers needed."""
    EXACT = "exact"
    """The Lagrangian's Hessian (cost, shooting gaps and path constraints with the QP's multipliers),
    its torque block kept positive definite."""


class WarmStart(enum.Enum):
    """Where the first call's plan comes from (``[mpc] warm_start``)."""

    WARM_UP = "warm-up"
    """``warmup_iterations`` SQP iterations from the constant guess (every node at the start, no torque)."""
    SLEW = "slew"
    """The ground optimum of the shrinking form's slew (``vscmg slew``'s global search of the same problem),
    computed before the flight."""
    FILE = "file"
    """A ``vscmg slew --out`` solution file of the same slew (``MpcConfig.warm_start_file``)."""


PLAN_SUFFIXES = (".npz", ".csv")
"""The files ``vscmg slew --out`` writes: a plan is read from either."""

MAX_INTERVALS = 10_000
MAX_ITERATIONS = 1000
BOUND_KEYS = ("u_g_max", "u_s_max", "gammaDot_max", "Omega_min", "Omega_max")


@dataclass(frozen=True)
class MpcConfig:
    """The MPC's parameters (SI units, Basilisk's names for the attitude)."""

    form: Form
    sigma_RN: Vec3  # [-] target attitude (MRP); omega_RN = 0
    period: float  # [s] MPC sampling period = the prediction's interval length
    steps_per_period: int  # period / integrator.dt
    intervals: int  # prediction intervals (shrinking: the slew ends at intervals * period)
    steps_per_interval: int  # RK4 steps of the prediction inside each interval
    u_g_max: float  # [N m] |gimbal torque| bound
    u_s_max: float  # [N m] |wheel torque| bound
    gammaDot_max: float  # [rad/s] |gimbal rate| bound
    Omega_min: float  # [rad/s] wheel speed band
    Omega_max: float  # [rad/s]
    manipulability_min: float | None = None  # [-] det(A A^T) floor (off when None)
    wheel_torque_weight: float = 1.0  # [-] shrinking: integral of |u_g|^2 + weight |u_s|^2
    terminal_weight: float = 1e8  # [N^2 m^2 s] shrinking: penalty on the end conditions
    hold_intervals: int = 10  # shrinking: after the end time, the hold's horizon (intervals)
    Q_sigma: float = 1e4  # [N^2 m^2] receding: attitude error (|sigma_BR|^2)
    Q_omega: float = 1e3  # [N^2 m^2 s^2] receding: body rates
    R_g: float = 2.0  # [-] receding: gimbal torques
    R_s: float = 2.0  # [-] receding: wheel torques
    Q_sigma_N: float | None = None  # [N^2 m^2 s] receding terminal: attitude (None: Q_sigma)
    Q_omega_N: float | None = None  # [N^2 m^2 s^3] receding terminal: rates (None: Q_omega)
    bound_margin: float = 0.02  # [-] the prediction holds the state bounds this fraction inside them
    hessian: Hessian = Hessian.GAUSS_NEWTON
    sqp_iterations: int = 1  # SQP iterations per call (1: real-time iteration)
    qp_iterations: int = 15  # cap on the interior-point iterations per QP (it stops once converged)
    warmup_iterations: int = 20  # SQP iterations of the first call, from the constant guess
    schedule: Schedule = Schedule.DYN_FIRST
    sampling: Sampling = Sampling.BASILISK
    warm_start: WarmStart = WarmStart.WARM_UP  # the first call's plan (not a part of the MPC's Functions)
    warm_start_file: str | None = None  # WarmStart.FILE: the solution file, as a path from the working folder

    @property
    def steps_per_fsw(self) -> int:
        """The integrator steps per MPC period, under the name the FSW schedule reads."""
        return self.steps_per_period

    @property
    def terminal_sigma(self) -> float:
        return self.Q_sigma if self.Q_sigma_N is None else self.Q_sigma_N

    @property
    def terminal_omega(self) -> float:
        return self.Q_omega if self.Q_omega_N is None else self.Q_omega_N

    @property
    def end_time(self) -> float:
        """[s] shrinking: when the slew is to be done."""
        return self.intervals * self.period


REQUIRED = ("form", "sigma_RN", "period", "intervals", "steps_per_interval", *BOUND_KEYS)
OPTIONAL = ("manipulability_min", "bound_margin", "wheel_torque_weight", "terminal_weight", "hold_intervals", "Q_sigma", "Q_omega",
            "R_g", "R_s", "Q_sigma_N", "Q_omega_N", "hessian", "sqp_iterations", "qp_iterations",
            "warmup_iterations", "schedule", "sampling", "warm_start")
ONLY = {"shrinking": ("wheel_torque_weight", "terminal_weight", "hold_intervals"),
        "receding": ("Q_sigma", "Q_omega", "R_g", "R_s", "Q_sigma_N", "Q_omega_N")}


def parse_mpc(source: str, table: Any, sc, dt: float) -> MpcConfig:
    """Validate ``[mpc]`` of ``source`` for the spacecraft ``sc`` and integrator step ``dt``.

    Every problem is an ``InputError``: one ``file: mpc.key: what`` line.
    """
    r = Reader(source, "mpc", table)
    r.check_keys(dict.fromkeys(REQUIRED, ""), dict.fromkeys(OPTIONAL, ""))
    t = r.table
    form = validate.member(source, r.full_key("form"), Form, r.get("form", "str"))
    for other, keys in ONLY.items():
        if other != form.value:
            for k in keys:
                if k in t:
                    raise r.err(k, f"is a {other}-horizon key; form = {form.value!r}")
    vals: dict[str, Any] = {"form": form, "sigma_RN": r.get("sigma_RN", "vec3")}
    vals["period"] = r.get("period", "scalar", positive=True)
    vals["steps_per_period"] = whole_steps(r, "period", vals["period"], dt)
    vals["intervals"] = validate.integer(source, r.full_key("intervals"), t["intervals"], 1, MAX_INTERVALS)
    vals["steps_per_interval"] = validate.integer(source, r.full_key("steps_per_interval"), t["steps_per_interval"],
                                                  1, 1000)
    for k in ("u_g_max", "u_s_max", "gammaDot_max"):
        vals[k] = r.get(k, "scalar", positive=True)
    for k in ("Omega_min", "Omega_max"):
        vals[k] = r.get(k, "scalar")
    if not vals["Omega_min"] < vals["Omega_max"]:
        raise r.err("Omega_max", f"the wheel speed band is empty: Omega_min = {vals['Omega_min']} >= "
                                 f"Omega_max = {vals['Omega_max']}")
    if "manipulability_min" in t:
        vals["manipulability_min"] = r.get("manipulability_min", "scalar", positive=True)
    for k in ("wheel_torque_weight", "Q_sigma", "Q_omega", "R_g", "R_s", "Q_sigma_N", "Q_omega_N"):
        if k in t:
            vals[k] = r.get(k, "scalar", nonnegative=True)
    if "bound_margin" in t:
        vals["bound_margin"] = r.get("bound_margin", "scalar", nonnegative=True)
        if not vals["bound_margin"] < 0.5:
            raise r.err("bound_margin", f"{vals['bound_margin']} leaves less than half of every bound: at most 0.5")
    for k in ("terminal_weight",):
        if k in t:
            vals[k] = r.get(k, "scalar", positive=True)
    for k in ("R_g", "R_s"):
        if k in t and not vals[k] > 0:
            raise r.err(k, "must be > 0: the torques' weight keeps the QP strictly convex in them")
    caps = {"hold_intervals": (1, vals["intervals"]), "sqp_iterations": (1, MAX_ITERATIONS),
            "qp_iterations": (1, MAX_ITERATIONS), "warmup_iterations": (0, MAX_ITERATIONS)}
    for k, (lo, hi) in caps.items():
        if k in t:
            vals[k] = validate.integer(source, r.full_key(k), t[k], lo, hi)
    if "hessian" in t:
        vals["hessian"] = validate.member(source, r.full_key("hessian"), Hessian, r.get("hessian", "str"))
    vals.update(read_schedule(r))
    if "warm_start" in t:
        vals["warm_start"], vals["warm_start_file"] = _read_warm_start(r, form)
    cfg = MpcConfig(**vals)
    _check_start(source, sc, cfg)
    return cfg


def _read_warm_start(r: Reader, form: Form) -> tuple[WarmStart, str | None]:
    """``warm_start``: "warm-up", "slew" or the path of a ``vscmg slew --out`` file (relative to the
    scenario file's folder). A ground plan is a slew to the end time: the shrinking form only."""
    value = r.get("warm_start", "str")
    words = {w.value for w in WarmStart if w is not WarmStart.FILE}
    if value in words:
        kind, path = WarmStart(value), None
    elif Path(value).suffix.lower() in PLAN_SUFFIXES:
        kind = WarmStart.FILE
        path = Path(value)
        if not path.is_absolute():
            path = Path(r.source).parent / path
        if path.is_dir():
            raise r.err("warm_start", f"{str(path)!r} is a directory, not a vscmg slew solution file")
        if not path.is_file():
            raise r.err("warm_start", f"the vscmg slew solution file {str(path)!r} is not found")
        path = str(path)
    else:
        raise r.err("warm_start", f'unknown warm start {value!r}: "warm-up", "slew" or a vscmg slew --out file '
                                  f'({", ".join(PLAN_SUFFIXES)})')
    if kind is not WarmStart.WARM_UP and form is not Form.SHRINKING:
        raise r.err("warm_start", f"{value!r} is a ground plan of the slew to the end time: only with "
                                  f'form = "shrinking" (the receding form starts from its warm-up)')
    return kind, path


def _check_start(source: str, sc, cfg: MpcConfig) -> None:
    """The prediction model is the balanced one; the start must lie within the bounds (as a slew's)."""
    for i, v in enumerate(sc.vscmgs):
        if not cfg.Omega_min <= v.Omega <= cfg.Omega_max:
            raise InputError(source, f"vscmg[{i}].Omega", f"initial wheel speed {v.Omega} is outside the MPC's "
                             f"band [{cfg.Omega_min}, {cfg.Omega_max}]")
        if abs(v.gammaDot) > cfg.gammaDot_max:
            raise InputError(source, f"vscmg[{i}].gammaDot", f"initial gimbal rate {v.gammaDot} is beyond "
                             f"mpc.gammaDot_max = {cfg.gammaDot_max}")
    if not math.isfinite(cfg.period * cfg.intervals):
        raise InputError(source, "mpc.intervals", "the horizon is not a finite time")
