"""A solved slew: the trajectory at the nodes, IPOPT's outcome, checks, and plain CasADi Functions."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs
import numpy as np

from vscmg.model.layout import Layout

from .attitude import attitude_error
from .guess import Trajectory
from .problem import SlewProblem, manipulability_along


SINGULAR_THRESHOLD = 1e-3
"""[-] default manipulability threshold of the singularity report: det(A A^T) below it counts as a
(nearly) singular gimbal array (the reference pyramid has 1.185 at gamma = 0)."""


@dataclass(frozen=True)
class StartReport:
    """One start of a multi-start: its guess, IPOPT's outcome and whether it reached the best value."""

    name: str
    status: str
    success: bool
    objective: float  # [N^2 m^2 s]
    iterations: int
    solve_s: float
    reached_best: bool  # solved, and within BEST_RTOL (1e-6 relative) of the best objective
    best: bool  # the start whose solution is returned

    def as_dict(self) -> dict:
        return {"name": self.name, "status": self.status, "success": self.success, "objective": self.objective,
                "iterations": self.iterations, "solve_s": self.solve_s, "reached_best": self.reached_best,
                "best": self.best}


def time_below(t: np.ndarray, values: np.ndarray, threshold: float) -> float:
    """[s] time a quantity sampled at ``t`` spends below ``threshold``, linear between the samples."""
    v = np.asarray(values, dtype=float) - threshold
    total = 0.0
    for k in range(len(t) - 1):
        a, b, h = v[k], v[k + 1], t[k + 1] - t[k]
        if a < 0 and b < 0:
            total += h
        elif a < 0 or b < 0:
            total += h * (min(a, b) / (min(a, b) - max(a, b)))
    return float(total)


def singularity_report(t: np.ndarray, m: np.ndarray, threshold: float, samples: str) -> dict:
    """The singularity figures of det(A A^T) ``m`` sampled at ``t`` (``samples``: "flown" or "nodes")."""
    k = int(np.argmin(m))
    return {"threshold": float(threshold), "manipulability_min": float(m[k]), "t_min": float(t[k]),
            "time_below": time_below(t, m, threshold), "singular": bool(m[k] < threshold),
            "dips": int(np.count_nonzero(np.diff((m < threshold).astype(int)) == 1) + int(m[0] < threshold)),
            "samples": samples}


@dataclass
class SlewSolution:
    """The optimum found (or IPOPT's last iterate when ``success`` is False)."""

    problem: SlewProblem
    layout: Layout
    t: np.ndarray  # (N + 1,) node times [s]
    trajectory: Trajectory  # x (N + 1, nx) at the nodes, u (N, nu) held over each interval
    objective: float  # [N^2 m^2 s] integral of sum(u_g^2) + weight sum(u_s^2)
    status: str  # IPOPT's return status, e.g. "Solve_Succeeded"
    success: bool
    iterations: int
    solve_s: float  # wall seconds inside IPOPT
    construction_s: float  # wall seconds before IPOPT started (NLP, compile when not cached, solver)
    compile_s: float  # the part of construction_s spent compiling
    backend: str
    guess: str  # "eigen-axis", "given trajectory" or "warm start"
    sigma_final: np.ndarray  # the target on the MRP set the slew ran on
    w: np.ndarray  # NLP variables, constraints and multipliers (a warm start's input)
    g: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    gap: float  # largest shooting gap |F(x_k, u_k) - x_{k+1}|
    node_constraint_excess: float  # largest excess of a node constraint over its bounds
    sigma_bound: float
    substep_excess: float = 0.0  # largest excess of a bound held at the RK4 step ends inside the intervals
    starts: tuple[StartReport, ...] = ()  # every start of a multi-start (empty for a single start)
    requested: SlewProblem | None = None  # the problem as asked (free duration); ``problem`` is as flown
    search: object | None = None  # the global search's report (vscmg.ocp.search.SearchReport), when it ran
    diagnosis: str | None = None  # why there is no solution, when it is known (e.g. "infeasible: ...")

    @property
    def duration(self) -> float:
        """[s] the slew's duration (the one found, when it was free)."""
        return float(self.t[-1])

    @property
    def free_duration(self) -> bool:
        return self.requested is not None and self.requested.free_duration

    def torque_cost(self) -> float:
        """[N^2 m^2 s] the integral of sum(u_g^2) + weight sum(u_s^2) (the objective less its time term)."""
        n = self.layout.n
        h = self.duration / self.problem.intervals
        w = self.problem.wheel_torque_weight
        return float(h * (np.sum(self.u[:, :n] ** 2) + w * np.sum(self.u[:, n:] ** 2)))

    @property
    def reached_best(self) -> int:
        """How many starts reached the best objective (to 1e-6 relative); 1 for a single solved start."""
        if not self.starts:
            return int(self.success)
        return sum(s.reached_best for s in self.starts)

    def singularity(self, threshold: float = SINGULAR_THRESHOLD, flown=None) -> dict:
        """The gimbal array's nearness to singular along the slew: the smallest det(A A^T), when it is
        reached, and the time spent below ``threshold`` (linear between samples). ``flown``: a
        :class:`~vscmg.ocp.replay.ReplayResult` (or any object with ``t`` and ``manipulability()``)
        whose fine-step samples are used: the nodes alone miss what happens between them (a gimbal
        path can graze a singular array between two nodes). Without it, the nodes."""
        t, m = (flown.t, flown.manipulability()) if flown is not None else (self.t, self.manipulability())
        return singularity_report(t, m, threshold, "flown" if flown is not None else "nodes")

    def singularity_warning(self, threshold: float = SINGULAR_THRESHOLD, flown=None) -> str | None:
        """One line when the slew passes through a (nearly) singular array, else None (and None for
        fewer than three devices, whose array never spans three axes)."""
        s = self.singularity(threshold, flown)
        if not s["singular"] or self.layout.n < 3:
            return None
        where = "in flight" if flown is not None else "at the nodes"
        return (f"the slew passes through a singular gimbal array {where}: det(A A^T) is below {threshold:g} for "
                f"{s['time_below']:.3g} s of {self.t[-1]:g} s (smallest {s['manipulability_min']:.2e} at "
                f"t = {s['t_min']:.3g} s); slew.manipulability_min keeps it away, at a cost (docs/slew.md)")

    @property
    def x(self) -> np.ndarray:
        return self.trajectory.x

    @property
    def u(self) -> np.ndarray:
        return self.trajectory.u

    def series(self, name: str) -> np.ndarray:
        """A state group at the nodes, e.g. ``series("gamma")`` (N + 1, n)."""
        return self.x[:, getattr(self.layout, name)]

    def final_attitude_error(self) -> float:
        """[rad] principal angle between the final attitude and the target."""
        return attitude_error(self.x[-1, self.layout.sigma_BN], self.problem.sigma_BN_final)

    def end_condition_errors(self) -> dict[str, float]:
        lay = self.layout
        xN = self.x[-1]
        return {"sigma_BN": float(np.max(np.abs(xN[lay.sigma_BN] - self.sigma_final))),
                "omega_BN_B": float(np.max(np.abs(xN[lay.omega_BN_B]))),
                "gammaDot": float(np.max(np.abs(xN[lay.gammaDot])))}

    def bound_excess(self) -> dict[str, float]:
        """Largest absolute excess over each bound at the nodes (0 when it holds)."""
        p, lay = self.problem, self.layout
        n = lay.n
        ug, us = self.u[:, :n], self.u[:, n:]
        Om = self.series("Omega")

        def over(v, b):
            return float(max(np.max(np.abs(v)) - b, 0.0))

        return {"u_g_max": over(ug, p.u_g_max), "u_s_max": over(us, p.u_s_max),
                "gammaDot_max": over(self.series("gammaDot"), p.gammaDot_max),
                "Omega_min": float(max(p.Omega_min - Om.min(), 0.0)),
                "Omega_max": float(max(Om.max() - p.Omega_max, 0.0))}

    def violations(self) -> dict[str, float]:
        """Every kind of constraint violation: shooting gaps, bounds, end conditions, node constraints."""
        out = {"dynamics_gap": self.gap}
        out.update({f"bound {k}": v for k, v in self.bound_excess().items()})
        out.update({f"end {k}": v for k, v in self.end_condition_errors().items()})
        if self.problem.constraints:
            out["node constraints"] = self.node_constraint_excess
        out["sub-step bounds"] = self.substep_excess
        return out

    def max_violation(self) -> tuple[str, float]:
        """(name, value) of the largest entry of :meth:`violations`."""
        v = self.violations()
        k = max(v, key=v.get)
        return k, v[k]

    def manipulability(self) -> np.ndarray:
        """det(A A^T) of the gimbal array at the nodes."""
        return manipulability_along(self.x, self.problem.spacecraft)

    def functions(self) -> dict[str, cs.Function]:
        """The solution as plain CasADi Functions of time t [s]:

        ``controls``: t -> (u_g, u_s), piecewise constant (the value of the interval t falls in);
        ``states``: t -> x, linear between the nodes (the nodes are exact; in between it is an
        interpolation, not the dynamics: integrate ``controls`` through the model for that).
        """
        t = cs.SX.sym("t")
        n = self.layout.n
        tk = self.t.tolist()
        u_rows = []
        for j in range(self.layout.nu):
            vals = self.u[:, j].tolist()
            u_rows.append(cs.pw_const(t, cs.DM(tk[1:-1]), cs.DM(vals)))
        u = cs.vertcat(*u_rows)
        controls = cs.Function("slew_controls", [t], [u[:n], u[n:]], ["t"], ["u_g", "u_s"])
        interp = cs.interpolant("slew_states_interp", "linear", [self.t], self.x.T.ravel(order="F").tolist())
        states = cs.Function("slew_states", [t], [interp(t)], ["t"], ["x"])
        return {"controls": controls, "states": states}

    def summary(self, threshold: float = SINGULAR_THRESHOLD, flown=None) -> dict:
        """The solve's figures as one JSON-ready object (the singularity figures from ``flown``'s
        fine-step samples when given, :meth:`singularity`)."""
        kind, worst = self.max_violation()
        sing = self.singularity(threshold, flown)
        return {
            "status": self.status, "success": self.success, "objective": self.objective,
            "iterations": self.iterations, "solve_s": self.solve_s, "construction_s": self.construction_s,
            "compile_s": self.compile_s, "backend": self.backend, "guess": self.guess,
            "duration": self.duration, "duration_free": self.free_duration, "torque_cost": self.torque_cost(),
            "final_attitude_error": self.final_attitude_error(), "max_violation": worst,
            "max_violation_kind": kind, "violations": self.violations(),
            "sigma_BN_final": self.x[-1, self.layout.sigma_BN].tolist(),
            "manipulability_min": sing["manipulability_min"], "singularity": sing,
            "starts": [r.as_dict() for r in self.starts], "starts_reached_best": self.reached_best,
            "search": self.search.as_dict() if self.search is not None else None, "diagnosis": self.diagnosis,
            "minimum_time": self.requested is not None and self.requested.minimum_time,
        }
