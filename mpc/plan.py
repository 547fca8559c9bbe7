"""The first call's plan from the ground (``[mpc] warm_start``, docs/mpc.md): the optimum of the shrinking
form's slew, solved by ``vscmg.ocp`` before the flight (``"slew"``) or read from a ``vscmg slew --out``
file, resampled onto the MPC's N intervals.

The slew is the problem the shrinking form re-solves at its first call, posed as ``vscmg slew`` poses it
(:func:`slew_problem`): the prediction's spacecraft (every device balanced, no command conditioning) from
the scenario's start, to ``sigma_RN`` at rest by the end time ``intervals * period``, on the MPC's
intervals and RK4 steps, with the table's bounds, wheel-torque weight and manipulability floor. The bounds
are the table's, not the prediction's narrowed ones (``bound_margin``): the same problem as a ``vscmg
slew`` file of the same numbers, so that computing the plan here and reading it from that file give one
plan; the first call moves the plan inside the margin.

The plan (:func:`resample`) is the solution's nodes linearly interpolated at the MPC's node times (exact
on the same grid) in the prediction state's layout, and per MPC interval the mean of the solution's
piecewise-constant torques over it (exact on the same grid; a mean of torques within their bounds is
within them). A file is checked against the MPC's problem before anything is flown or compiled
(:func:`read_plan`): the same states, the end time, the start, the target, and the bounds.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from vscmg.codegen import Backend
from vscmg.model.build import model_initial_state
from vscmg.model.mpc_table import WarmStart
from vscmg.model.params import CONDITIONING_FIELDS, Scenario
from vscmg.model.validate import InputError
from vscmg.ocp.attitude import attitude_error
from vscmg.ocp.output import read_nodes
from vscmg.ocp.problem import SlewProblem, manipulability_bound

from .nlp import MpcFunctions

KEY = "mpc.warm_start"
TIME_RTOL = 1e-9
"""Relative tolerance of the file's end time against ``intervals * period`` (what %.17g and a product keep)."""
START_TOL = 1e-9
"""Tolerance of the file's start on the scenario's, relative to 1 + |entry| (the slew's start is fixed:
``vscmg slew`` writes it as given)."""
TARGET_DEG = 0.01
"""[deg] how close the file's end attitude must be to ``sigma_RN`` (the flight's settling threshold; a
slew's end condition holds to IPOPT's tolerance, about 1e-7 deg)."""
BOUND_RTOL = 1e-6
"""Relative excess of a bound the file may show (IPOPT holds bounds to about 1e-8 relative)."""


class GroundPlanFailed(RuntimeError):
    """The ground slew found no solution (``vscmg simulate`` says why, exit status 1)."""


@dataclass(frozen=True)
class GroundPlan:
    """The first call's plan: X (nx x (N + 1)) at the MPC's nodes in the prediction state's layout, U
    (nu x N) per interval, Y (ny x (N + 1)) its multipliers (zero: the exact-Hessian MPC's first call
    then has the cost's Hessian alone; none with Gauss-Newton); where it came from and its torque cost
    on the MPC's grid [N^2 m^2 s]."""

    X: np.ndarray
    U: np.ndarray
    Y: np.ndarray
    source: str  # "slew" or the file's path
    cost: float

    def summary(self) -> dict:
        return {"from": self.source, "cost": self.cost}


def slew_problem(scenario: Scenario, functions: MpcFunctions) -> SlewProblem:
    """The shrinking form's slew as ``vscmg slew``'s problem (see the module's docstring)."""
    cfg = scenario.mpc
    quiet = {f: 0.0 for f in CONDITIONING_FIELDS} | {"u_g": 0.0, "u_s": 0.0}
    sc = functions.spacecraft.with_devices(**quiet)
    cons = () if cfg.manipulability_min is None else (manipulability_bound(cfg.manipulability_min),)
    try:
        return SlewProblem(sc, cfg.sigma_RN, cfg.end_time, cfg.u_g_max, cfg.u_s_max, cfg.gammaDot_max, cfg.Omega_min,
                           cfg.Omega_max, intervals=cfg.intervals, steps_per_interval=cfg.steps_per_interval,
                           wheel_torque_weight=cfg.wheel_torque_weight, constraints=cons, source=scenario.source)
    except InputError as exc:  # e.g. too few intervals to meet the end conditions, a zero wheel weight
        raise InputError(scenario.source, KEY, f'"slew": the ground slew cannot be posed ({exc.key}: {exc.problem})') \
            from None


def first_plan(scenario: Scenario, functions: MpcFunctions, backend: Backend = Backend.CASADI,
               notice=None) -> GroundPlan | None:
    """The first call's plan the table asks for; None for the warm-up (the MPC's own)."""
    cfg = scenario.mpc
    if cfg.warm_start is WarmStart.FILE:
        return read_plan(scenario, functions, cfg.warm_start_file)
    if cfg.warm_start is WarmStart.SLEW:
        return solve_plan(scenario, functions, backend, notice)
    return None


def solve_plan(scenario: Scenario, functions: MpcFunctions, backend: Backend = Backend.CASADI,
               notice=None) -> GroundPlan:
    """``vscmg slew``'s optimum (its global search) of :func:`slew_problem`, as the plan."""
    from vscmg.ocp.method import MultipleShooting
    from vscmg.ocp.search import global_search

    problem = slew_problem(scenario, functions)
    if notice is not None:
        notice("solving the ground slew (vscmg slew's global search) for the first plan")
    sol = global_search(MultipleShooting(backend, notice=notice), problem, progress=False)
    if sol.diagnosis or not sol.success:
        why = sol.diagnosis or f"IPOPT status {sol.status}"
        raise GroundPlanFailed(f'{scenario.source}: {KEY} = "slew": the ground slew has no solution ({why})')
    return _plan(functions, scenario, sol.t, sol.x, sol.u, "slew")


def read_plan(scenario: Scenario, functions: MpcFunctions, path: str) -> GroundPlan:
    """The plan of the ``vscmg slew --out`` file ``path``, checked against the MPC's problem: every problem
    an InputError naming the scenario, ``mpc.warm_start`` and the file."""
    def bad(problem: str) -> InputError:
        return InputError(scenario.source, KEY, f"{path}: {problem}")

    try:
        nodes = read_nodes(path)
    except ValueError as exc:
        raise bad(str(exc)) from None
    cfg, lay = scenario.mpc, functions.layout
    names = tuple(lay.state_names())
    if nodes.state_names != names or nodes.control_names != tuple(lay.control_names()):
        raise bad(f"its states ({', '.join(nodes.state_names[:4])}, ... {len(nodes.state_names)} in all) are not "
                  f"this spacecraft's ({len(names)}: {lay.n} device(s)): a slew of another spacecraft")
    t0, t1 = float(nodes.t[0]), float(nodes.t[-1])
    if abs(t0) > TIME_RTOL * cfg.end_time or abs(t1 - cfg.end_time) > TIME_RTOL * cfg.end_time:
        raise bad(f"the slew runs from {t0:g} s to {t1:.10g} s; the MPC's ends at intervals * period = "
                  f"{cfg.end_time:.10g} s")
    x0 = model_initial_state(functions.model, functions.spacecraft)
    off = np.abs(nodes.x[0] - x0) > START_TOL * (1 + np.abs(x0))
    if off.any():
        i = int(np.argmax(off))
        raise bad(f"the slew starts at {names[i]} = {nodes.x[0, i]:.10g}, the scenario at {x0[i]:.10g}: a slew "
                  f"from another start")
    miss = np.degrees(attitude_error(nodes.x[-1, lay.sigma_BN], cfg.sigma_RN))
    if miss > TARGET_DEG:
        raise bad(f"the slew ends {miss:.4g} deg from mpc.sigma_RN: a slew to another target")
    _check_bounds(bad, cfg, lay, nodes.x, nodes.u)
    return _plan(functions, scenario, nodes.t, nodes.x, nodes.u, path)


def _check_bounds(bad, cfg, lay, x: np.ndarray, u: np.ndarray) -> None:
    n = lay.n
    over = [("u_g_max", float(np.abs(u[:, :n]).max()), cfg.u_g_max, "its gimbal torques reach"),
            ("u_s_max", float(np.abs(u[:, n:]).max()), cfg.u_s_max, "its wheel torques reach"),
            ("gammaDot_max", float(np.abs(x[:, lay.gammaDot]).max()), cfg.gammaDot_max, "its gimbal rates reach")]
    for key, value, bound, what in over:
        if value > bound * (1 + BOUND_RTOL):
            raise bad(f"{what} {value:.6g}, beyond mpc.{key} = {bound:g}: a slew with other bounds")
    Om = x[:, lay.Omega]
    width = cfg.Omega_max - cfg.Omega_min
    if Om.min() < cfg.Omega_min - BOUND_RTOL * width or Om.max() > cfg.Omega_max + BOUND_RTOL * width:
        raise bad(f"its wheel speeds span [{Om.min():.6g}, {Om.max():.6g}] rad/s, outside the band [mpc.Omega_min, "
                  f"mpc.Omega_max] = [{cfg.Omega_min:g}, {cfg.Omega_max:g}]: a slew with other bounds")


def _plan(functions: MpcFunctions, scenario: Scenario, t, x, u, source: str) -> GroundPlan:
    """The nodes (t, x in the balanced model's layout, u) resampled onto the MPC's grid as the plan."""
    cfg = scenario.mpc
    tau = cfg.period * np.arange(cfg.intervals + 1)
    tau[-1] = cfg.end_time
    xs, us = resample(np.asarray(t, dtype=float) * (cfg.end_time / float(t[-1])), np.asarray(x), np.asarray(u), tau)
    X = np.array([functions.prediction_state(row) for row in xs]).T
    U = us.T
    n = functions.sizes.n
    cost = float(cfg.period * (np.sum(us[:, :n] ** 2) + cfg.wheel_torque_weight * np.sum(us[:, n:] ** 2)))
    Y = np.zeros((functions.sizes.ny, cfg.intervals + 1))
    return GroundPlan(np.ascontiguousarray(X), np.ascontiguousarray(U), Y, source, cost)


def resample(t: np.ndarray, x: np.ndarray, u: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nodes ``x`` (len(t) x nx, at the times ``t``) linearly interpolated at the times ``tau``, and the
    piecewise-constant torques ``u`` (len(t) - 1 x nu, held over [t_k, t_k+1)) averaged over each of
    [tau_j, tau_j+1): (len(tau) x nx, len(tau) - 1 x nu). Exact when ``tau`` is ``t``."""
    xs = np.column_stack([np.interp(tau, t, x[:, i]) for i in range(x.shape[1])])
    F = np.vstack([np.zeros((1, u.shape[1])), np.cumsum(u * np.diff(t)[:, None], axis=0)])  # integral of u to t_k
    Ft = np.column_stack([np.interp(tau, t, F[:, i]) for i in range(u.shape[1])])
    us = np.diff(Ft, axis=0) / np.diff(tau)[:, None]
    same = len(tau) == len(t) and np.allclose(tau, t, rtol=0, atol=TIME_RTOL * float(t[-1]))
    return (x.copy(), u.copy()) if same else (xs, us)


def without_warm_start(cfg):
    """``cfg`` with the warm start at its default: what the MPC's Functions (and the simulator's compiled C
    of them, cached on this) depend on; the first plan is data of a run, given to its first call. (The
    flight C of ``vscmg codegen`` carries a ground plan too, ``vscmg.codegen.mpc.MpcPlan``: that text is
    written anew by every run, never cached, so no key has to hold the plan.)"""
    return replace(cfg, warm_start=WarmStart.WARM_UP, warm_start_file=None)
