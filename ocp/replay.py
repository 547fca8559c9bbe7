"""Fly a solved slew as flight software would: feedforward torques plus servo loops, on a fine step.

Torque-driven gimbals are open-loop unstable on this spacecraft (a real eigenvalue near 3 /s on the
reference slew), so the optimal torques alone, replayed open loop, miss the target by tens of degrees.
The replay therefore closes two loops around the optimal trajectory, per device and per fine step
(the feedback is computed from the state at the step's start and held over the step):

    u_g = u_g_ff + k_gammaDot (gammaDot_ref - gammaDot) + k_gamma (gamma_ref - gamma)   gimbal servo
    u_s = u_s_ff + k_Omega (Omega_ref - Omega)                                          wheel-speed loop

``u_ff`` is the optimal torque of the interval the step lies in; the reference is the optimal
trajectory on the fine step (each interval integrated from its node with its torque). The steps are
the model's own ``rk4_step`` (the simulator's step), folded into one call per block of steps
(``mapaccum``), never one Python call per step. ``coupled=True`` flies the same slew on the fully
coupled model of the same spacecraft (every device's wheel imbalance as internal forces; the step is
shortened to resolve the wheel's turn), to show what the imbalance does to the slew's end.

Default gains (:class:`ServoGains`) come from bandwidths and each device's inertia about its gimbal
axis, J_g = IG3 + IW3: a critically damped gimbal loop at 10 rad/s (k_gammaDot = 2 zeta w J_g,
k_gamma = w^2 J_g, well above the 3 /s instability) and a 5 rad/s wheel-speed loop (k_Omega = w IW1).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as cs
import numpy as np

from vscmg.model.build import Model, build_model, model_initial_state, rk4_sum
from vscmg.model.layout import Layout
from vscmg.model.params import Mode, Spacecraft

from .attitude import attitude_error, attitude_errors
from .problem import SlewProblem, manipulability_along
from .solution import SlewSolution

BLOCK_STEPS = 2000  # steps per call (as the simulator): keeps the per-call overhead negligible
COUPLED_STEPS_PER_TURN = 16  # fully coupled replays: at least this many steps per wheel revolution
RK4_GROUPS = ("sigma_BN", "omega_BN_B", "gamma", "gammaDot", "Omega")  # the states the RK4 check compares
RK4_WARN = 5e-3
"""The RK4 check's threshold (:func:`rk4_error`): an interval integrated on the fine step ending more than
this fraction of a state group's range along the plan from the next node. The plan's own RK4 steps are
then too coarse for the motion, and its figures and its flight part ways. Measured (20 fine steps per
interval): the reference optimum (60 deg in 20 s, 0.1 s steps) 4.7e-4, the gimbal rates the largest;
flown with the servo it ends 5.2e-5 rad from the target. The same slew's free-duration optimum at 40 s
(0.2 s steps) 1.4e-2, and it ends 3.3e-3 rad from the target with a gimbal feedback peak of 35 % of the
feedforward's."""


@dataclass(frozen=True)
class ServoGains:
    """Gains of the replay's servo loops (see the module docstring); explicit gains override the
    bandwidth-derived ones (a number for every device, or one per device)."""

    gimbal_bandwidth: float = 10.0  # [rad/s] natural frequency of the gimbal-angle loop
    gimbal_damping: float = 1.0  # [-] its damping ratio
    wheel_bandwidth: float = 5.0  # [rad/s] bandwidth of the wheel-speed loop
    k_gammaDot: float | tuple[float, ...] | None = None  # [N m s/rad]
    k_gamma: float | tuple[float, ...] | None = None  # [N m/rad]
    k_Omega: float | tuple[float, ...] | None = None  # [N m s/rad]

    def gains(self, sc: Spacecraft) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(k_gammaDot, k_gamma, k_Omega), one entry per device."""
        Jg = np.array([v.IG3 + v.IW3 for v in sc.vscmgs])
        Jw = np.array([v.IW1 for v in sc.vscmgs])
        w, z, ww = self.gimbal_bandwidth, self.gimbal_damping, self.wheel_bandwidth

        def pick(given, default):
            return default if given is None else np.broadcast_to(np.asarray(given, dtype=float), default.shape).copy()

        return pick(self.k_gammaDot, 2 * z * w * Jg), pick(self.k_gamma, w * w * Jg), pick(self.k_Omega, ww * Jw)

    def as_dict(self, sc: Spacecraft) -> dict:
        kd, kp, ko = self.gains(sc)
        return {"k_gammaDot": kd.tolist(), "k_gamma": kp.tolist(), "k_Omega": ko.tolist(),
                "gimbal_bandwidth": self.gimbal_bandwidth, "gimbal_damping": self.gimbal_damping,
                "wheel_bandwidth": self.wheel_bandwidth}


@dataclass
class ReplayResult:
    """The flown slew, sampled at every fine step."""

    problem: SlewProblem
    layout: Layout  # of the model flown (the fully coupled one has theta states)
    t: np.ndarray  # (K + 1,)
    x: np.ndarray  # (K + 1, nx)
    x_ref: np.ndarray  # (K + 1, nx of the balanced model): the optimal trajectory on the fine step
    u_ff: np.ndarray  # (K, nu) feedforward
    u_fb: np.ndarray  # (K, nu) feedback (zero when the servo is off)
    dt: float
    servo: bool
    coupled: bool
    gains: dict
    wall_s: float  # seconds integrating
    meta: dict = field(default_factory=dict)
    rk4: dict = field(default_factory=dict)  # :func:`rk4_error` of the plan on the replay's fine step

    @property
    def u(self) -> np.ndarray:
        """Torques applied: feedforward plus feedback."""
        return self.u_ff + self.u_fb

    def series(self, name: str) -> np.ndarray:
        return self.x[:, getattr(self.layout, name)]

    def attitude_errors(self) -> np.ndarray:
        """[rad] principal angle to the target at every sample."""
        return attitude_errors(self.series("sigma_BN"), self.problem.sigma_BN_final)

    def final_attitude_error(self) -> float:
        return attitude_error(self.x[-1, self.layout.sigma_BN], self.problem.sigma_BN_final)

    def final_rate_error(self) -> float:
        """[rad/s] |omega_BN_B| at the end (the target is rest)."""
        return float(np.linalg.norm(self.x[-1, self.layout.omega_BN_B]))

    def final_gimbal_rate_error(self) -> float:
        return float(np.max(np.abs(self.x[-1, self.layout.gammaDot])))

    def torque_stats(self) -> dict[str, dict[str, float]]:
        """Peak and RMS of the feedforward and the feedback, gimbal and wheel torques [N m]."""
        n = self.layout.n
        out = {}
        for kind, sl in (("gimbal", slice(0, n)), ("wheel", slice(n, 2 * n))):
            ff, fb = self.u_ff[:, sl], self.u_fb[:, sl]
            out[kind] = {"feedforward_peak": float(np.max(np.abs(ff))), "feedforward_rms": _rms(ff),
                         "feedback_peak": float(np.max(np.abs(fb))), "feedback_rms": _rms(fb)}
            out[kind]["feedback_peak_ratio"] = (out[kind]["feedback_peak"] / out[kind]["feedforward_peak"]
                                                if out[kind]["feedforward_peak"] > 0 else None)
        return out

    def bound_excess(self) -> dict[str, float]:
        """Largest excess over each bound along the replay, relative to the bound (0.04 = 4 %)."""
        p = self.problem
        n = self.layout.n
        u = self.u
        Om = self.series("Omega")

        def rel(excess, scale):
            return float(max(excess, 0.0) / scale)

        band = p.Omega_max - p.Omega_min
        out = {"u_g_max": rel(np.max(np.abs(u[:, :n])) - p.u_g_max, p.u_g_max),
               "u_s_max": rel(np.max(np.abs(u[:, n:])) - p.u_s_max, p.u_s_max),
               "gammaDot_max": rel(np.max(np.abs(self.series("gammaDot"))) - p.gammaDot_max, p.gammaDot_max),
               "Omega_min": rel(p.Omega_min - Om.min(), abs(p.Omega_min) or band),
               "Omega_max": rel(Om.max() - p.Omega_max, abs(p.Omega_max) or band)}
        if any(c.name == "manipulability" for c in p.constraints):
            out["manipulability_min"] = self.manipulability_excess()
        return out

    def largest_bound_excess(self) -> tuple[str, float]:
        b = self.bound_excess()
        k = max(b, key=b.get)
        return k, b[k]

    def manipulability(self) -> np.ndarray:
        """det(A A^T) at every fine step (computed once, numerically)."""
        if "manipulability" not in self.meta:
            self.meta["manipulability"] = manipulability_along(self.x, self.problem.spacecraft)
        return self.meta["manipulability"]

    def manipulability_excess(self) -> float:
        """How far the flown array goes below the problem's manipulability floor, relative to the
        floor (0.01 = 1 % below; 0 when it holds or there is no floor)."""
        floors = [float(np.min(c.lower)) for c in self.problem.constraints if c.name == "manipulability"]
        if not floors or floors[0] <= 0:
            return 0.0
        return float(max(floors[0] - self.manipulability().min(), 0.0) / floors[0])

    def summary(self) -> dict:
        k, v = self.largest_bound_excess()
        return {"model": "fully coupled" if self.coupled else "balanced", "servo": self.servo, "dt": self.dt,
                "steps": int(self.u_ff.shape[0]), "final_attitude_error": self.final_attitude_error(),
                "final_rate_error": self.final_rate_error(),
                "final_gimbal_rate_error": self.final_gimbal_rate_error(), "torques": self.torque_stats(),
                "bound_excess": self.bound_excess(), "largest_bound_excess": v, "largest_bound_excess_kind": k,
                "gains": self.gains, "wall_s": self.wall_s}


@dataclass
class FinePlan:
    """The optimum on the fine step without flying it (each interval integrated from its node with its
    torque, :func:`reference`): what the reports use when there is no replay."""

    problem: SlewProblem
    t: np.ndarray
    x: np.ndarray
    meta: dict = field(default_factory=dict)
    rk4: dict = field(default_factory=dict)  # :func:`rk4_error` on the same fine step

    def manipulability(self) -> np.ndarray:
        if "manipulability" not in self.meta:
            self.meta["manipulability"] = manipulability_along(self.x, self.problem.spacecraft)
        return self.meta["manipulability"]


def fine_plan(problem: SlewProblem, solution: SlewSolution, substeps: int = 20) -> FinePlan:
    """The optimum sampled on ``substeps`` fine steps per interval (:class:`FinePlan`)."""
    x, ends = _fine(problem, solution, substeps, build_model(problem.spacecraft))
    return FinePlan(problem, np.linspace(0.0, problem.duration, x.shape[0]), x,
                    rk4=_rk4_error(solution.layout, solution.x, ends, substeps, problem.interval))


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a)))) if a.size else 0.0


def reference(problem: SlewProblem, solution: SlewSolution, substeps: int, model: Model) -> np.ndarray:
    """The optimal trajectory on the fine step, (N substeps + 1, nx): each interval integrated with
    RK4 on xdot from its node with its torque (all intervals in one mapped call)."""
    return _fine(problem, solution, substeps, model)[0]


def rk4_error(problem: SlewProblem, solution: SlewSolution, substeps: int = 20, model: Model | None = None) -> dict:
    """The plan's RK4 check: each interval integrated from its node with its torque on ``substeps`` fine
    RK4 steps (the replay's), against the next node, for each state group of :data:`RK4_GROUPS`: the
    largest gap over the intervals relative to the group's range along the plan (at least 1e-9). The
    NLP's shooting gaps are closed on its own, coarser, RK4 steps, so this is their discretisation
    error, which a flight inherits. ``{"groups": {name: relative gap}, "largest": name, "value": gap,
    "substeps": substeps, "dt": fine step [s], "warn": value > RK4_WARN}``."""
    _, ends = _fine(problem, solution, substeps, model or build_model(problem.spacecraft))
    return _rk4_error(solution.layout, solution.x, ends, substeps, problem.interval)


def _rk4_error(layout: Layout, X: np.ndarray, ends: np.ndarray, substeps: int, interval: float) -> dict:
    groups = {}
    for name in RK4_GROUPS:
        idx = getattr(layout, name)
        span = float(np.max(np.ptp(X[:, idx], axis=0)))
        groups[name] = float(np.max(np.abs(ends[:, idx] - X[1:, idx]))) / max(span, 1e-9)
    largest = max(groups, key=groups.get)
    return {"groups": groups, "largest": largest, "value": groups[largest], "substeps": int(substeps),
            "dt": interval / substeps, "warn": groups[largest] > RK4_WARN}


def _fine(problem: SlewProblem, solution: SlewSolution, substeps: int, model: Model) -> tuple[np.ndarray, np.ndarray]:
    """(:func:`reference`'s trajectory, each interval's fine-step end (N, nx))."""
    lay = model.layout
    nx, nu, N = lay.nx, lay.nu, problem.intervals
    x = cs.SX.sym("x", nx)
    u = cs.SX.sym("u", nu)
    dt = cs.SX.sym("dt")
    xd = model["xdot"]
    extra = model.extra_args()
    step = cs.Function("ref_step", [x, u, dt], [x + rk4_sum(xd, x, u, dt, extra)])
    xm, um, dm = cs.MX.sym("x", nx), cs.MX.sym("u", nu), cs.MX.sym("dt")
    acc = step.mapaccum(substeps)
    seg = cs.Function("ref_interval", [xm, um, dm], [acc(xm, cs.repmat(um, 1, substeps), cs.repmat(dm, 1, substeps))])
    X = solution.x
    R = np.array(seg.map(N)(X[:-1].T, solution.u.T, problem.interval / substeps), dtype=float)  # nx x N*S
    ref = np.empty((N * substeps + 1, nx))
    for k in range(N):
        ref[k * substeps] = X[k]
        ref[k * substeps + 1:(k + 1) * substeps] = R[:, k * substeps:(k + 1) * substeps - 1].T
    ref[-1] = R[:, -1]
    return ref, R[:, substeps - 1::substeps].T


def closed_loop_step(model: Model, gains: tuple[np.ndarray, np.ndarray, np.ndarray], servo: bool) -> cs.Function:
    """(x, x_ref, u_ff, dt) -> (x_next, u_fb): the servo, then one step of the model's rk4_step."""
    lay = model.layout
    nref = lay.devices.stop  # the hub and the devices: the balanced layout, which every layout starts with
    x = cs.MX.sym("x", lay.nx)
    xr = cs.MX.sym("x_ref", nref)
    uff = cs.MX.sym("u_ff", lay.nu)
    dt = cs.MX.sym("dt")
    kd, kp, ko = (cs.DM(k) for k in gains)
    if servo:
        fb_g = kd * (xr[lay.gammaDot] - x[lay.gammaDot]) + kp * (xr[lay.gamma] - x[lay.gamma])
        fb_s = ko * (xr[lay.Omega] - x[lay.Omega])
        fb = cs.vertcat(fb_g, fb_s)
    else:
        fb = cs.MX.zeros(lay.nu)
    xn = model["rk4_step"](x, uff + fb, dt, *model.extra_args())
    return cs.Function("servo_step", [x, xr, uff, dt], [xn, fb], ["x", "x_ref", "u_ff", "dt"], ["x_next", "u_fb"])


def replay(problem: SlewProblem, solution: SlewSolution, gains: ServoGains = ServoGains(), substeps: int = 20,
           servo: bool = True, coupled: bool = False, model: Model | None = None) -> ReplayResult:
    """Fly ``solution`` with ``substeps`` fine steps per interval (more when ``coupled`` needs them).

    ``model``: the model to fly (default: the problem's spacecraft, or its fully coupled twin, built
    symbolically; pass a compiled one from ``vscmg.codegen.compile_model`` to run on C).
    """
    if substeps < 1:
        raise ValueError("substeps must be >= 1")
    sc = problem.spacecraft
    N = problem.intervals
    balanced = build_model(sc)
    if coupled:
        om = float(np.max(np.abs(solution.series("Omega"))))
        per_turn = problem.interval * om / (2 * math.pi) * COUPLED_STEPS_PER_TURN
        substeps = max(substeps, int(math.ceil(per_turn)))
    ref, ends = _fine(problem, solution, substeps, balanced)
    fly_sc = sc.with_devices(mode=Mode.JITTER_FULLY_COUPLED) if coupled else sc
    if model is None:
        model = build_model(fly_sc) if coupled else balanced
    lay = model.layout
    x0 = np.asarray(model_initial_state(model, fly_sc), dtype=float)
    x0[lay.sigma_BN] = solution.x[0, lay.sigma_BN]  # the MRP set the slew was planned on
    if not coupled:
        x0 = solution.x[0].copy()
    k = gains.gains(sc)
    step = closed_loop_step(model, k, servo)
    dt = problem.interval / substeps
    K = N * substeps
    uff = np.repeat(solution.u, substeps, axis=0)  # (K, nu)
    nref = lay.devices.stop
    blocks: dict[int, cs.Function] = {}
    xs, fbs = [], []
    x = cs.DM(x0)
    done = 0
    wall = 0.0
    while done < K:
        m = min(BLOCK_STEPS, K - done)
        if m not in blocks:
            blocks[m] = step.mapaccum(m)
        t0 = time.perf_counter()
        X, FB = blocks[m](x, ref[done:done + m, :nref].T, uff[done:done + m].T, dt)
        wall += time.perf_counter() - t0
        xs.append(np.array(X, dtype=float).T)
        fbs.append(np.array(FB, dtype=float).T)
        x = X[:, -1]
        done += m
    xall = np.vstack([x0[None, :]] + xs)
    return ReplayResult(problem, lay, np.linspace(0.0, problem.duration, K + 1), xall, ref, uff, np.vstack(fbs), dt,
                        servo, coupled, gains.as_dict(sc) if servo else {}, wall,
                        rk4=_rk4_error(solution.layout, solution.x, ends, substeps, problem.interval))
