"""The slew problem: what is asked, not how it is solved (the transcription method is ``vscmg.ocp.method``).

A slew problem is a spacecraft whose file state is the start (scenario tables ``[hub]``, ``[[vscmg]]``,
optional ``[gravity]``) and a ``[slew]`` table (examples/problems/slew_pyramid.toml):

======================  =======  ===============================================================
key                     unit     meaning
======================  =======  ===============================================================
sigma_BN_final          -        target attitude (MRP; beyond 180 deg is taken by its shadow set)
duration                s        fixed final time, or "free" (then duration_min, duration_max)
duration_min, _max      s        free final time: its bounds (the initial guess is their geometric mean)
time_weight             N^2 m^2  objective weight on the final time (free time only; default 0)
intervals               -        control intervals (piecewise-constant torques)
steps_per_interval      -        RK4 steps inside each interval
wheel_torque_weight     -        objective: integral of sum(u_g^2) + weight * sum(u_s^2) dt
u_g_max                 N m      |gimbal torque| bound
u_s_max                 N m      |wheel torque| bound
gammaDot_max            rad/s    |gimbal rate| bound
Omega_min, Omega_max    rad/s    wheel speed band
manipulability_min      -        optional: lower bound on det(A A^T) at every node (off if absent)
starts                  -        optional: starts of a plain multi-start (``vscmg slew`` default: the global search)
objective               -        optional: "torque" (default) or "time" (minimum time, torque as tie-break; free duration)
solver                  -        optional: "ipopt" (default) or "fatrop"
======================  =======  ===============================================================

End conditions (rest to rest): ``sigma_BN = sigma_BN_final``, ``omega_BN_B = 0``, ``gammaDot = 0``;
gimbal angles and wheel speeds are free. Devices must be ``balanced`` (the imbalance of the jitter
modes turns at wheel speed, far faster than a slew's time step; the servo replay can still fly the
slew on the fully coupled model) and carry no command conditioning (the bounds are the slew's own).

:class:`SlewProblem` is the same problem built from objects; :meth:`SlewProblem.with_constraint` adds
constraints evaluated at the nodes, such as :func:`manipulability_bound`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import casadi as cs
import numpy as np

from vscmg.model.bodies import gimbal_array
from vscmg.model.layout import Layout
from vscmg.model.params import CONDITIONING_FIELDS, Mode, Spacecraft, pack
from vscmg.model.pview import ParamView
from vscmg.model import validate as validate_
from vscmg.model.scenario import parse_spacecraft, read_toml
from vscmg.model.validate import InputError, Reader

Vec3 = tuple[float, float, float]

SLEW_KEYS = {
    "sigma_BN_final": "vec3", "duration": "duration", "intervals": "int", "steps_per_interval": "int",
    "wheel_torque_weight": "scalar", "u_g_max": "scalar", "u_s_max": "scalar", "gammaDot_max": "scalar",
    "Omega_min": "scalar", "Omega_max": "scalar",
}
SLEW_OPTIONAL = {"manipulability_min": "scalar", "starts": "int", "duration_min": "scalar",
                 "duration_max": "scalar", "time_weight": "scalar", "solver": "str", "objective": "str"}
OBJECTIVES = ("torque", "time")
MIN_TIME_WEIGHT = 1e3
"""The minimum-time objective's weight on the final time, per unit of the largest torque-cost rate
q_max = n (u_g_max^2 + wheel_torque_weight u_s_max^2) [N^2 m^2]: the objective is torque cost +
1e3 q_max T, so one second of duration outweighs a thousand seconds of every torque at its bound and
the torque cost only chooses among the fastest slews (a tie-break): at the optimum the torque cost's
slope in T is -1e3 q_max (the reference problem: -1.6e6 N^2 m^2, against the -1000 of the time_weight
1000 that stops 0.02 s above the minimum)."""
SOLVERS = ("ipopt", "fatrop")
MAX_STARTS = 1000
MAX_INTERVALS = 100_000
MAX_STEPS_PER_INTERVAL = 1000


# ---------------------------------------------------------------------------------------------------
# Constraints at the nodes


@dataclass(frozen=True)
class NodeConstraint:
    """``lower <= c(x) <= upper`` at every node after the first (the first is the fixed start state).

    ``function(x, spacecraft)`` returns c as a CasADi SX column from the SX state ``x`` (layout:
    docs/notation.md). ``key`` names the constraint in messages (e.g. ``slew.manipulability_min``).
    Changing only the bounds of a constraint does not rebuild the NLP: they are NLP bounds.
    """

    name: str
    function: Callable[[cs.SX, Spacecraft], cs.SX]
    lower: float | tuple[float, ...] = -math.inf
    upper: float | tuple[float, ...] = math.inf
    key: str = ""

    def expression(self, x: cs.SX, sc: Spacecraft) -> cs.SX:
        c = cs.SX(self.function(x, sc))
        return cs.vec(c)

    def bounds(self, size: int) -> tuple[np.ndarray, np.ndarray]:
        lo = np.broadcast_to(np.asarray(self.lower, dtype=float), (size,)).copy()
        hi = np.broadcast_to(np.asarray(self.upper, dtype=float), (size,)).copy()
        return lo, hi


def _gimbal_array(x, sc: Spacecraft):
    """The model's gimbal array (``vscmg.model.bodies.gimbal_array``) at state x, numbers baked; whether x
    was numbers."""
    lay = Layout(sc.shape)
    num = not isinstance(x, (cs.SX, cs.MX))
    pv = ParamView(sc.shape, cs.SX(cs.DM(pack(sc))))
    xs = cs.SX(cs.DM(np.asarray(x, dtype=float))) if num else x
    return gimbal_array(pv, sc.shape, xs[lay.gamma]), num


def gimbal_torque_axes(x, sc: Spacecraft):
    """A = [gtHat_1 ... gtHat_N] (3 x N, B components): the directions of the gimbal-rate torques.

    The frames are the model's (``vscmg.model.bodies.gimbal_array``); works on SX and on numbers.
    """
    (_, A, _, _), num = _gimbal_array(x, sc)
    return np.array(cs.evalf(A), dtype=float) if num else A


def manipulability(x, sc: Spacecraft):
    """Gimbal-array manipulability det(A A^T), A from :func:`gimbal_torque_axes` (0 at a singularity):
    the model's (``vscmg.model.bodies.gimbal_array``, also its ``gimbal_frame`` Function).

    For the reference pyramid it is 1.185 at gamma = 0 and at most (N/3)^3.
    """
    (_, _, _, m), num = _gimbal_array(x, sc)
    return float(cs.evalf(m)) if num else m


def manipulability_function(sc: Spacecraft) -> cs.Function:
    """det(A A^T) as one SX Function of the state x (built once; map it over samples:
    :func:`manipulability_along`)."""
    xs = cs.SX.sym("x", Layout(sc.shape).nx)
    return cs.Function("manipulability", [xs], [manipulability(xs, sc)])


def manipulability_along(X: np.ndarray, sc: Spacecraft) -> np.ndarray:
    """det(A A^T) at every row of ``X`` (samples x at least the balanced layout's nx), numerically: one
    Function mapped over the samples, not one symbolic build per sample."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    nx = Layout(sc.shape).nx
    if X.shape[0] == 0:
        return np.zeros(0)
    return np.array(manipulability_function(sc).map(X.shape[0])(X[:, :nx].T), dtype=float).ravel()


def manipulability_bound(minimum: float) -> NodeConstraint:
    """The singularity-avoidance constraint det(A A^T) >= minimum at every node (default: not used)."""
    return NodeConstraint("manipulability", manipulability, lower=float(minimum), upper=math.inf,
                          key="slew.manipulability_min")


# ---------------------------------------------------------------------------------------------------
# The problem


@dataclass(frozen=True)
class SlewProblem:
    """A rest-to-rest, minimum-torque slew of ``spacecraft`` from its own initial state, of fixed duration
    or (``duration_min`` and ``duration_max`` given) free duration, with ``time_weight`` on the final time.

    With a free duration, ``duration`` is the initial guess's (``"free"``: the geometric mean of the bounds).
    """

    spacecraft: Spacecraft
    sigma_BN_final: Vec3  # [-] target attitude (MRP, either set)
    duration: float  # [s] fixed final time; or the guess of a free one
    u_g_max: float  # [N m]
    u_s_max: float  # [N m]
    gammaDot_max: float  # [rad/s]
    Omega_min: float  # [rad/s]
    Omega_max: float  # [rad/s]
    intervals: int = 100
    steps_per_interval: int = 2
    wheel_torque_weight: float = 1.0  # [-]
    constraints: tuple[NodeConstraint, ...] = ()
    starts: int | None = None  # multi-start starts (None: the caller's default)
    duration_min: float | None = None  # [s] free final time: lower bound
    duration_max: float | None = None  # [s] free final time: upper bound
    time_weight: float = 0.0  # [N^2 m^2] objective: + time_weight * duration (free final time)
    solver: str = "ipopt"  # NLP solver: "ipopt" or "fatrop" (fixed duration, no node constraints)
    objective: str = "torque"  # "torque" (time_weight on T when free) or "time" (minimum time, free duration)
    source: str = "<memory>"

    def __post_init__(self):
        lo, hi = self.duration_min, self.duration_max
        if isinstance(self.duration, str) and self.duration == "free" and _positive(lo) and _positive(hi):
            object.__setattr__(self, "duration", math.sqrt(lo * hi) if lo < hi else lo)
        object.__setattr__(self, "sigma_BN_final", tuple(float(v) for v in self.sigma_BN_final))
        object.__setattr__(self, "constraints", tuple(self.constraints))
        validate(self)

    @property
    def layout(self) -> Layout:
        return Layout(self.spacecraft.shape)

    @property
    def interval(self) -> float:
        """[s] length of one control interval (of the guess, when the duration is free)."""
        return self.duration / self.intervals

    @property
    def free_duration(self) -> bool:
        """Whether the final time is a decision (``duration_min`` and ``duration_max`` given)."""
        return self.duration_min is not None or self.duration_max is not None

    def fixed(self, duration: float) -> "SlewProblem":
        """The same slew with the final time fixed at ``duration`` (what a free-time optimum flies)."""
        return dataclasses.replace(self, duration=float(duration), duration_min=None, duration_max=None,
                                   time_weight=0.0, objective="torque")

    @property
    def minimum_time(self) -> bool:
        """Whether the objective is the final time (torque cost as a tie-break)."""
        return self.objective == "time"

    @property
    def effective_time_weight(self) -> float:
        """[N^2 m^2] the weight on the final time the NLP uses: ``time_weight``, or for the minimum-time
        objective MIN_TIME_WEIGHT q_max."""
        if self.minimum_time:
            return MIN_TIME_WEIGHT * self.spacecraft.n * (self.u_g_max ** 2 + self.wheel_torque_weight * self.u_s_max ** 2)
        return self.time_weight

    def replace(self, **changes) -> "SlewProblem":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def with_constraint(self, constraint: NodeConstraint) -> "SlewProblem":
        return dataclasses.replace(self, constraints=self.constraints + (constraint,))

    def limits(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in ("u_g_max", "u_s_max", "gammaDot_max", "Omega_min", "Omega_max")}


def _positive(v) -> bool:
    return validate_.is_real(v) and math.isfinite(v) and v > 0


def _validate_duration(p: SlewProblem) -> None:
    lo, hi = p.duration_min, p.duration_max
    if not p.free_duration:
        if p.duration == "free":
            raise _err(p, "slew.duration_min", 'duration = "free" needs duration_min and duration_max')
        if p.time_weight != 0:
            raise _err(p, "slew.time_weight", 'weights the final time: only with duration = "free"')
        return
    for key, v in (("duration_min", lo), ("duration_max", hi)):
        if v is None:
            raise _err(p, f"slew.{key}", 'missing: a free duration needs duration_min and duration_max')
        validate_.number(p.source, f"slew.{key}", v, positive=True)
    if not lo < hi:
        raise _err(p, "slew.duration_max", f"must exceed duration_min: the bounds are reversed or equal "
                                           f"(duration_min = {lo}, duration_max = {hi})")
    validate_.number(p.source, "slew.time_weight", p.time_weight, nonnegative=True)
    if validate_.is_real(p.duration) and p.duration > 0 and not lo <= p.duration <= hi:
        raise _err(p, "slew.duration", f"the guess {p.duration} s is outside [duration_min, duration_max] = "
                                       f"[{lo}, {hi}]")


def _err(p: SlewProblem, key: str, problem: str) -> InputError:
    return InputError(p.source, key, problem)


def validate(p: SlewProblem) -> None:
    """Raise :class:`InputError` (file, key, problem) for anything a solve could not honour."""
    if not isinstance(p.spacecraft, Spacecraft):
        raise _err(p, "spacecraft", "must be a vscmg.model.params.Spacecraft")
    validate_.vector(p.source, "slew.sigma_BN_final", list(p.sigma_BN_final), (3,))
    _validate_duration(p)
    if p.objective not in OBJECTIVES:
        raise _err(p, "slew.objective", f"unknown objective {p.objective!r}: one of {', '.join(OBJECTIVES)}")
    if p.objective == "time":
        if not p.free_duration:
            raise _err(p, "slew.objective", '"time" (minimum time) needs duration = "free" with duration_min and '
                                            'duration_max')
        if p.time_weight != 0:
            raise _err(p, "slew.time_weight", 'objective = "time" weighs the final time itself: leave out time_weight')
    if p.solver not in SOLVERS:
        raise _err(p, "slew.solver", f"unknown solver {p.solver!r}: one of {', '.join(SOLVERS)}")
    if p.solver == "fatrop" and (p.free_duration or p.constraints):
        raise _err(p, "slew.solver", 'fatrop is offered for fixed-duration slews without node constraints '
                                     '(manipulability_min): use "ipopt"')
    for key in ("duration", "u_g_max", "u_s_max", "gammaDot_max"):
        validate_.number(p.source, f"slew.{key}", getattr(p, key), positive=True)
    for key in ("wheel_torque_weight", "Omega_min", "Omega_max"):
        validate_.number(p.source, f"slew.{key}", getattr(p, key))
    if p.wheel_torque_weight <= 0:
        raise _err(p, "slew.wheel_torque_weight",
                   f"must be positive (with 0 the wheel torques are not determined), got {p.wheel_torque_weight}")
    if not p.Omega_min < p.Omega_max:
        raise _err(p, "slew.Omega_max", f"the wheel speed band is empty: Omega_min = {p.Omega_min} >= "
                                        f"Omega_max = {p.Omega_max}")
    for key, top in (("intervals", MAX_INTERVALS), ("steps_per_interval", MAX_STEPS_PER_INTERVAL)):
        validate_.integer(p.source, f"slew.{key}", getattr(p, key), 1, top)
    _check_enough_intervals(p)
    if p.starts is not None:
        validate_.integer(p.source, "slew.starts", p.starts, 1, MAX_STARTS)
    sc = p.spacecraft
    for i, v in enumerate(sc.vscmgs):
        if v.mode is not Mode.BALANCED:
            raise _err(p, f"vscmg[{i}].model",
                       f"slews are planned on balanced devices, got {v.mode.value!r} (the servo replay can "
                       "fly the slew on the fully coupled model: --coupled)")
        for f in CONDITIONING_FIELDS:
            if getattr(v, f) > 0:
                raise _err(p, f"vscmg[{i}].{f}", "command conditioning is not used by slews: the torque and "
                                                 "rate limits are the [slew] table's")
        for f in ("u_g", "u_s"):
            if getattr(v, f) != 0:
                raise _err(p, f"vscmg[{i}].{f}", "a slew's torques are what it solves for: leave out the "
                                                 "constant command")
        if abs(v.gammaDot) > p.gammaDot_max:
            raise _err(p, f"vscmg[{i}].gammaDot",
                       f"initial gimbal rate {v.gammaDot} is beyond slew.gammaDot_max = {p.gammaDot_max}")
        if not p.Omega_min <= v.Omega <= p.Omega_max:
            raise _err(p, f"vscmg[{i}].Omega", f"initial wheel speed {v.Omega} is outside the band "
                                               f"[slew.Omega_min, slew.Omega_max] = [{p.Omega_min}, {p.Omega_max}]")
    for c in p.constraints:
        if not isinstance(c, NodeConstraint):
            raise _err(p, "constraints", f"expected NodeConstraint objects, got {type(c).__name__}")
        _check_constraint_at_start(p, c)


def _check_enough_intervals(p: SlewProblem) -> None:
    """Refuse a grid too coarse to meet the rest-to-rest end (sigma_BN, omega_BN_B and every gammaDot
    fixed: 6 + n numbers) with its free torques (2 n an interval, plus the duration when it is free):
    such an NLP has more equality constraints than unknowns and no solution."""
    n = p.spacecraft.n
    ends = 6 + n
    free = 1 if p.free_duration and p.duration_min != p.duration_max else 0
    need = -(-(ends - free) // (2 * n))
    if p.intervals < need:
        raise _err(p, "slew.intervals", f"{p.intervals} interval(s) of {2 * n} torques{' and a free duration' if free else ''} "
                                        f"cannot meet the {ends} end conditions (sigma_BN, omega_BN_B, gammaDot of "
                                        f"{n} device(s)): at least {need} needed")


def _check_constraint_at_start(p: SlewProblem, c: NodeConstraint) -> None:
    """The start state is fixed: a constraint it breaks can never be met."""
    lay = p.layout
    x = cs.SX.sym("x", lay.nx)
    try:
        expr = c.expression(x, p.spacecraft)
    except Exception as exc:  # a user's function: report it as bad input, naming the constraint
        raise _err(p, c.key or c.name, f"cannot be built: {exc}") from None
    x0 = np.zeros(lay.nx)
    x0[lay.sigma_BN] = p.spacecraft.hub.sigma_BNInit
    x0[lay.omega_BN_B] = p.spacecraft.hub.omega_BN_BInit
    x0[lay.gamma] = [v.gamma for v in p.spacecraft.vscmgs]
    x0[lay.gammaDot] = [v.gammaDot for v in p.spacecraft.vscmgs]
    x0[lay.Omega] = [v.Omega for v in p.spacecraft.vscmgs]
    val = np.array(cs.Function("c", [x], [expr])(x0), dtype=float).ravel()
    lo, hi = c.bounds(val.size)
    if np.any(val < lo) or np.any(val > hi):
        raise _err(p, c.key or c.name, f"the start state breaks it: value {val.tolist()} outside "
                                       f"[{lo.tolist()}, {hi.tolist()}]")


# ---------------------------------------------------------------------------------------------------
# Files


def _bad_duration(r: Reader, v: str):
    raise r.err("duration", f'expected a number of seconds or "free", got {v!r}')


def parse_slew(source: str, table: Any, sc: Spacecraft) -> SlewProblem:
    r = Reader(source, "slew", table)
    r.check_keys(SLEW_KEYS, SLEW_OPTIONAL)
    vals: dict[str, Any] = {}
    for k, kind in {**SLEW_KEYS, **SLEW_OPTIONAL}.items():
        if k not in r.table:
            continue
        if kind == "int":
            vals[k] = validate_.integer(source, f"slew.{k}", r.table[k])
        elif kind == "duration":
            v = r.table[k]
            vals[k] = v if isinstance(v, str) and v == "free" else r.get(k, "scalar") if not isinstance(v, str) \
                else _bad_duration(r, v)
        else:
            vals[k] = r.get(k, kind)
    mmin = vals.pop("manipulability_min", None)
    constraints = ()
    if mmin is not None:
        if mmin < 0:
            raise r.err("manipulability_min", f"must not be negative, got {mmin}")
        constraints = (manipulability_bound(mmin),)
    return SlewProblem(spacecraft=sc, constraints=constraints, source=source, **vals)


def problem_from_dict(data: dict, source: str = "<dict>") -> SlewProblem:
    sc = parse_spacecraft(source, data, {"hub", "vscmg", "gravity", "slew"}, kind="slew")
    if "slew" not in data:
        raise InputError(source, "slew", "missing: a slew problem needs a [slew] table")
    return parse_slew(source, data["slew"], sc)


def load_problem(path: str | Path) -> SlewProblem:
    """Load and validate a slew problem file (keys: this module's docstring)."""
    source, data = read_toml(path)
    return problem_from_dict(data, source)
