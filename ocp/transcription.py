"""Multiple shooting for :class:`~vscmg.ocp.problem.SlewProblem`, solved by IPOPT through casadi.nlpsol.

Decision variables, interval by interval: w = [x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N], the
torques u_k = [u_g, u_s] held over interval k. Constraints: the shooting gaps F(x_k, u_k, h) - x_{k+1}
= 0 (:mod:`vscmg.ocp.interval`) and the problem's node constraints at x_1..x_N. Objective:
h sum_k (|u_g,k|^2 + weight |u_s,k|^2), the integral of the problem's running cost.

Everything a solve may change is data, not structure: the interval length h and the wheel-torque
weight are NLP parameters; the start state, the target, the end conditions, the torque, gimbal-rate
and wheel-speed limits and the node constraints' bounds are variable or constraint bounds. So one
:class:`Transcription` serves every problem of the same shape (spacecraft, intervals, RK4 steps per
interval, node constraints), and :class:`MultipleShooting` keeps one per shape: a second solve with a
new target, new limits or a new duration builds and compiles nothing.

With ``MultipleShooting(param_mode=ParamMode.VECTOR)`` (the shared NLP) the spacecraft's numbers are data
too: the interval Functions are built from the parameter-vector model, the NLP parameter is
[h, weight, p] with ``p = vscmg.model.params.pack(spacecraft)``, and the shape in the sentence above is
the spacecraft's *shape* (device count and modes, gravity), not the spacecraft: one NLP and one
compiled library serve, say, every skew angle of a pyramid. The default (``ParamMode.BAKED``) keeps
the numbers as constants, one NLP per spacecraft.

The NLP's derivatives are handed to IPOPT ready-made (``jac_g`` and ``hess_lag``): the interval
Jacobians and Hessians of all intervals come from one mapped call each of the interval Functions,
compiled C (the ``compiled`` backend) or the CasADi virtual machine (``casadi``), and are placed
block-diagonally. IPOPT options: tolerance 1e-8, exact Hessian, ``bound_relax_factor`` 0 so that every
bound holds exactly at the nodes.

MRPs: the start and the target are put on the MRP sets of the eigen-axis path
(:func:`vscmg.ocp.attitude.eigen_axis_path`), so a target beyond 180 deg is reached by its shadow set,
the short way round, and the MRPs along the slew stay continuous and away from their singularity;
every node's |sigma_i| is also bounded by :data:`SIGMA_BOUND`.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as cs
import numpy as np

from vscmg.codegen import Backend, compile_functions, resolve_backend
from vscmg.model.build import Model, build_model, model_initial_state
from vscmg.model.layout import Layout
from vscmg.model import validate
from vscmg.model.params import ParamMode, n_params, pack

from .attitude import EigenAxisPath, eigen_axis_path, long_way
from .blas import single_threaded_blas
from .guess import ArrayData, StartSpec, Trajectory, eigen_axis_guess, start_specs, steered_guess
from .path import SubstepBounds
from .interval import (IntervalFunctions, NodeFunctions, carried_states, embed, interval_functions, interval_names,
                       is_shared, node_functions, recovery_function)
from .problem import MAX_STARTS, SOLVERS, SlewProblem, gimbal_torque_axes
from .progress import IterationCallback, ProgressLine, StartsLine
from .solution import SlewSolution, StartReport

SIGMA_BOUND = 3.0
"""[-] bound on every MRP component at the nodes: |sigma| = 3 is 4 atan(3) = 287 deg from N, far from
the singularity at 360 deg; a slew on the sets chosen here needs at most 2.414. A start the long way
round gets 1.25 times its path's largest |sigma| instead when that is larger (up to LONG_WAY_SIGMA_MAX)."""
LONG_WAY_SIGMA_MAX = 6.0  # [-] beyond this (a long way round of more than 320 deg from N) no such start
MULTI_START_MAX_ITER = 500  # IPOPT iterations per start of a multi-start (unless ipopt= sets max_iter)
BEST_RTOL = 1e-6  # starts whose objective is within this (relative) of the best one "reached the best"

IPOPT_DEFAULTS = {
    "tol": 1e-8,
    "bound_relax_factor": 0.0,
    "max_iter": 1000,
}
FATROP_DEFAULTS = {"tol": 1e-8, "max_iter": 1000}
WARM_START = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-9,
    "warm_start_bound_frac": 1e-9,
    "warm_start_slack_bound_push": 1e-9,
    "warm_start_slack_bound_frac": 1e-9,
    "warm_start_mult_bound_push": 1e-9,
    "mu_init": 1e-9,
}


def _digest(*parts: str) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode())
    return h.hexdigest()[:12]


@dataclass
class Transcription:
    """The NLP of one problem shape, built once; :meth:`solver` makes IPOPT instances on it."""

    model: Model
    intervals: int
    steps: int
    backend: Backend
    functions: IntervalFunctions
    nodes: NodeFunctions | None
    nlp: dict
    jac_g: cs.Function
    hess_lag: cs.Function
    build_s: float  # seconds spent building the NLP (not compiling)
    compile_s: float  # seconds spent compiling (0 when the libraries came from the cache)
    compiles: int = 0  # libraries compiled now (0 when they came from the cache, or on the VM)
    libraries: tuple = ()  # folders of the compiled libraries in the cache (compiled backend)
    free: bool = False  # free final time: the duration is a last state of every node (time normalised)
    solver_name: str = "ipopt"  # "ipopt" (our derivatives handed over) or "fatrop" (it differentiates F)
    states: tuple = ()  # the model states carried at every node (interval.carried_states); () all of them
    path: SubstepBounds | None = None  # the bounds held inside each interval (ocp/path.py)
    _solvers: dict = field(default_factory=dict)
    _recover: list = field(default_factory=list)

    @property
    def shared(self) -> bool:
        """Whether the spacecraft's numbers are an NLP parameter (one NLP per shape), not constants."""
        return self.functions.shared

    def parameters(self, problem: SlewProblem) -> np.ndarray:
        """The NLP parameter vector of ``problem``: [h, wheel_torque_weight (, the spacecraft's p)]."""
        head = ([1.0 / problem.intervals, problem.wheel_torque_weight, problem.effective_time_weight] if self.free
                else [problem.interval, problem.wheel_torque_weight])
        return np.concatenate([head, pack(problem.spacecraft)]) if self.shared else np.asarray(head, dtype=float)

    @property
    def layout(self) -> Layout:
        return self.model.layout

    @property
    def carried(self) -> tuple[int, ...]:
        """The model states in the NLP's nodes (all of them, or all but the translation when it is a
        cyclic coordinate of the slew: :func:`vscmg.ocp.interval.carried_states`)."""
        return self.states or tuple(range(self.layout.nx))

    @property
    def reduced(self) -> bool:
        """Whether the NLP leaves out some model states (recovered after the solve)."""
        return len(self.carried) < self.layout.nx

    @property
    def nx_node(self) -> int:
        """States per node in the NLP: the carried model states, and the duration when it is free."""
        return len(self.carried) + int(self.free)

    def z_index(self) -> np.ndarray:
        """Where the NLP's entries of one node and its interval, [x, (T), u], sit in the full-layout
        [x (model's), (T), u]."""
        nx = self.layout.nx
        tail = np.arange(nx, nx + int(self.free) + self.layout.nu)
        return np.concatenate([np.asarray(self.carried, dtype=int), tail])

    def w_index(self, node: int, states) -> np.ndarray:
        """Positions in w of the model states ``states`` (a slice or indices of the model's x) at ``node``."""
        idx = np.arange(self.layout.nx)[states]
        pos = {i: j for j, i in enumerate(self.carried)}
        return np.array([node * self.nz + pos[int(i)] for i in np.atleast_1d(idx)], dtype=int)

    @property
    def nz(self) -> int:
        return self.nx_node + self.layout.nu

    @property
    def nw(self) -> int:
        return self.nz * self.intervals + self.nx_node

    @property
    def n_gaps(self) -> int:
        return self.nx_node * self.intervals

    @property
    def n_node(self) -> int:
        """Node constraints (x_1 .. x_N); they follow the gaps in g."""
        return self.nodes.size * self.intervals if self.nodes else 0

    @property
    def n_path(self) -> int:
        """Sub-step bounds (:mod:`vscmg.ocp.path`); they follow the node constraints in g."""
        return self.path.size * self.intervals if self.path else 0

    @property
    def ng(self) -> int:
        return self.n_gaps + self.n_node + self.n_path

    def pack(self, traj: Trajectory, duration: float | None = None) -> np.ndarray:
        x = traj.x[:, list(self.carried)]
        if self.free:
            x = np.hstack([x, np.full((x.shape[0], 1), float(duration))])
        z = np.hstack([x[:-1], traj.u])  # (N, nz)
        return np.concatenate([z.ravel(), x[-1]])

    def unpack(self, w, x0: np.ndarray | None = None, h: float | None = None, p=None) -> Trajectory:
        """The trajectory in the model's full layout from the NLP variables ``w``. When the NLP leaves
        out states (the translation), they are recovered from the start state ``x0`` by flying the full
        model's interval map (the same RK4 steps, interval length ``h`` [s], parameter vector ``p`` on
        the shared NLP) over each interval from the NLP's nodes
        (:func:`vscmg.ocp.interval.recovery_function`)."""
        w = np.asarray(w, dtype=float).ravel()
        nk, N = len(self.carried), self.intervals
        z = w[: self.nz * N].reshape(N, self.nz)
        xr = np.vstack([z[:, :nk], w[self.nz * N:][:nk]])
        u = z[:, self.nx_node:].copy()
        if not self.reduced:
            return Trajectory(xr, u)
        if x0 is None or h is None:
            raise ValueError("the NLP leaves out states: unpack needs the start state x0 and the interval h")
        nx = self.layout.nx
        drop = [i for i in range(nx) if i not in self.carried]
        if not self._recover:
            self._recover.append(recovery_function(self.model, self.steps, self.carried, N))
        x0 = np.asarray(x0, dtype=float).ravel()
        xd = np.array(self._recover[0](x0[drop], xr[:-1].T, u.T, h, *([] if p is None else [p])))
        x = np.empty((N + 1, nx))
        x[:, list(self.carried)] = xr
        x[0, drop] = x0[drop]
        x[1:, drop] = xd.T
        return Trajectory(x, u)

    def duration_of(self, w) -> float | None:
        """The free duration in the NLP variables ``w`` (None for a fixed one)."""
        return float(np.asarray(w, dtype=float).ravel()[-1]) if self.free else None

    def solver(self, verbose: bool, warm: bool, ipopt: dict, slot: int = 0,
               progress: bool = True) -> tuple[cs.Function, IterationCallback | None]:
        """An IPOPT instance on this NLP (cached per set of options and ``slot``, one slot per thread of
        a multi-start: creating one builds nothing, the NLP's Functions are shared). ``progress``:
        with the iteration callback (it feeds the progress line, and stops a multi-start's starts);
        without it IPOPT calls no Python after each iteration."""
        key = (verbose, warm, tuple(sorted(ipopt.items())), slot, progress)
        if key not in self._solvers and self.solver_name == "fatrop":
            opts = {**FATROP_DEFAULTS, **ipopt, "print_level": 10 if verbose else 0}
            s = cs.nlpsol("slew", "fatrop", self.nlp, {
                "structure_detection": "auto", "equality": [True] * self.ng, "expand": False,
                "print_time": verbose, "fatrop": opts, "error_on_fail": False})
            self._solvers[key] = (s, None)
        if key not in self._solvers:
            cb = IterationCallback(f"progress_{len(self._solvers)}", self.nw, self.ng, 2) if progress else None
            opts = {**IPOPT_DEFAULTS, **(WARM_START if warm else {}), **ipopt,
                    "print_level": 5 if verbose else 0}
            if not verbose:
                opts["sb"] = "yes"
            s = cs.nlpsol("slew", "ipopt", self.nlp, {
                "ipopt": opts, "print_time": verbose, "jac_g": self.jac_g, "hess_lag": self.hess_lag,
                "calc_lam_p": False, "no_nlp_grad": True, "error_on_fail": False,
                **({"iteration_callback": cb} if cb is not None else {})})
            self._solvers[key] = (s, cb)
        return self._solvers[key]


THREADS_DEFAULT = 1
"""Threads that evaluate the intervals when ``threads=None``: one. Measured on the reference slew (100
intervals, 2 cores shared with another job), the interval map on 2 threads gave no wall time back
(13.7 ms per Hessian call against 13.2 ms on one) and cost CPU time; a multi-start runs its starts in
parallel threads instead (docs/slew.md). ``threads=k`` still maps the intervals on k threads."""


def build_transcription(model: Model, problem: SlewProblem, backend: Backend, opt: str = "-O2",
                        cache_dir=None, threads: int | None = None, notice=None,
                        native: bool = True, solver: str = "ipopt", reduce: bool = True,
                        substep_bounds: bool = True) -> Transcription:
    """The NLP of ``problem``'s shape on ``model`` (compiling, or finding in the cache, what it runs).

    ``solver = "fatrop"``: the gaps are written x_{k+1} - F(x_k, u_k) (fatrop's structure detection
    wants them so) and F's derivatives are compiled under the names casadi.external looks up (fatrop
    differentiates the NLP itself); no node constraints, fixed duration, baked model.

    ``reduce``: leave out of the NLP the model states nothing else depends on (the translation
    without gravity, :func:`vscmg.ocp.interval.carried_states`); False carries every state.

    ``substep_bounds``: hold the gimbal-rate bound, the wheel-speed band and the node constraints inside
    each interval too, at the RK4 step ends and on each step's Hermite interpolant (:mod:`vscmg.ocp.path`;
    IPOPT only: fatrop gets the bounds at the nodes)."""
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}: one of {', '.join(SOLVERS)}")
    use_fatrop = solver == "fatrop"
    if use_fatrop and (problem.constraints or problem.free_duration or model.param_mode is ParamMode.VECTOR):
        raise ValueError("fatrop is offered for fixed-duration slews without node constraints on the baked "
                         "model; use solver = \"ipopt\"")
    t0 = time.perf_counter()
    free = problem.free_duration
    M = problem.steps_per_interval
    states = _carried(model, problem) if reduce else tuple(range(model.layout.nx))
    reduced = len(states) < model.layout.nx
    name = (f"slew_{_digest(model.hash, str(M), repr(states) if reduced else '')}" + ("t" if free else "")
            + ("x" if use_fatrop else ""))
    carried = states if reduced else None

    def symbolic() -> IntervalFunctions:
        return interval_functions(model, M, name, free, external=use_fatrop, states=carried)

    nodes = _node_functions(problem, model.layout.nx, states)  # a node constraint sees the model's states
    compiled = _Compiled()
    if backend is Backend.COMPILED:
        # keyed on what the interval Functions are made from (the model's hash, the steps, the states,
        # the code that builds them), so a cache hit builds none of them: no SX derivatives, no C
        record = {"model": model.hash, "steps": M, "free": free, "external": use_fatrop, "states": list(states),
                  "interval_code": _interval_code_digest()}
        t_build = time.perf_counter() - t0
        fns, nodes = compiled.load(name, symbolic, record, is_shared(model), nodes, cache_dir, opt, native, notice)
    else:
        fns = symbolic()
        t_build = time.perf_counter() - t0
    t1 = time.perf_counter()
    nlp = _NLP(model, problem.intervals, fns, nodes, free, threads or THREADS_DEFAULT, states,
               substep_bounds and not use_fatrop)
    if use_fatrop:  # fatrop differentiates this NLP itself, through F's compiled derivatives
        problem_nlp, jac_g, hess_lag = nlp.fatrop_nlp(), None, None
    else:
        problem_nlp, jac_g, hess_lag = nlp.functions()
    t2 = time.perf_counter()
    return Transcription(model, problem.intervals, M, backend, fns, nodes, problem_nlp, jac_g, hess_lag,
                         t_build + (t2 - t1), compiled.seconds, compiled.compiles, tuple(compiled.libraries), free,
                         solver, states if reduced else (), nlp.path)


def _carried(model: Model, problem: SlewProblem) -> tuple[int, ...]:
    """The model states the NLP carries: without the translation when neither the model's xdot of
    the other states nor a node constraint depends on it (:func:`vscmg.ocp.interval.carried_states`)."""
    xs = cs.SX.sym("x", model.layout.nx)
    exprs = tuple(c.expression(xs, problem.spacecraft) for c in problem.constraints)
    return carried_states(model, exprs, xs)


@functools.lru_cache(maxsize=None)
def _interval_code_digest() -> str:
    """Digest of the module that builds the interval Functions (part of their library's cache key)."""
    from . import interval

    return hashlib.sha256(Path(interval.__file__).read_bytes()).hexdigest()[:16]


def _node_functions(problem: SlewProblem, nx: int, states: tuple[int, ...]) -> NodeFunctions | None:
    """The problem's node constraints as Functions of a node's carried states (None without
    constraints): each constraint is written on the model's full x, the states not carried (which
    it does not depend on, :func:`_carried`) set to 0."""
    xs = cs.SX.sym("x", nx)
    exprs = [c.expression(xs, problem.spacecraft) for c in problem.constraints]
    if not exprs:
        return None
    if len(states) < nx:
        xr = cs.SX.sym("x", len(states))
        full = embed(xr, states, nx)
        exprs = [cs.substitute(e, xs, full) for e in exprs]
        xs = xr
    cname = f"slewc_{_digest(*(cs.Function('c', [xs], [e]).serialize() for e in exprs))}"
    return node_functions(exprs, xs, cname)


@dataclass
class _Compiled:
    """The interval (and node) Functions compiled through :func:`vscmg.codegen.compile_functions`."""

    seconds: float = 0.0
    compiles: int = 0
    libraries: list = field(default_factory=list)

    def _compile(self, functions: list, name: str, cache_dir, opt, native, notice) -> dict[str, cs.Function]:
        lib = compile_functions(functions, name, cache_dir, opt, native, notice=notice)
        self.seconds += lib.seconds
        self.compiles += int(not lib.reused)
        self.libraries.append(lib.directory)
        return lib.functions

    def load(self, name: str, symbolic, record: dict, shared: bool, nodes: NodeFunctions | None, cache_dir, opt,
             native, notice):
        """The interval Functions ``symbolic()`` would build, compiled (built and compiled only when the
        cache lacks the library keyed on ``record``), and the node constraints'."""
        names = interval_names(name, record["external"])
        lib = compile_functions(lambda: symbolic().all(), name, cache_dir, opt, native, notice=notice,
                                depends_on=record, names=names)
        self.seconds += lib.seconds
        self.compiles += int(not lib.reused)
        self.libraries.append(lib.directory)
        f = lib.functions
        ext = tuple(f[n] for n in names[3:6]) if record["external"] else ()
        fns = IntervalFunctions(f[names[0]], f[names[1]], f[names[2]], None, shared, ext, f[names[-1]])
        if nodes is not None:
            f = self._compile(nodes.all(), nodes.C.name(), cache_dir, opt, native, notice)
            nodes = NodeFunctions(f[nodes.C.name()], f[nodes.JC.name()], f[nodes.HC.name()], nodes.size)
        return fns, nodes


class _NLP:
    """The NLP {x, p, f, g} over w = [x_0, u_0, ..., x_N] and its ready-made derivatives: the Jacobian
    of the gaps and node constraints (jac_g) and the Lagrangian's Hessian (hess_lag), block-diagonal
    from one mapped call of each interval Function. With a free duration each node's x carries the
    duration T after the model's states."""

    def __init__(self, model: Model, N: int, fns: IntervalFunctions, nodes: NodeFunctions | None, free: bool,
                 threads: int, carried: tuple[int, ...], substep_bounds: bool = True):
        lay = model.layout
        self.fns, self.nodes, self.free, self.threads, self.N, self.n = fns, nodes, free, threads, N, lay.n
        self.n_model_states = len(carried)  # the model states carried
        # nx: per node in the NLP (the carried model states, and the duration when free)
        self.nx, self.nu = self.n_model_states + int(free), lay.nu
        self.nz = nz = self.nx + self.nu
        pos = {i: j for j, i in enumerate(carried)}
        self.path = (SubstepBounds(fns, nodes, self.nx, self.nu, self.n_model_states,
                                   [pos[i] for i in range(lay.nx)[lay.gammaDot]],
                                   [pos[i] for i in range(lay.nx)[lay.Omega]])
                     if substep_bounds else None)
        self.w = w = cs.MX.sym("w", nz * N + self.nx)
        np_sc = n_params(model.shape) if fns.shared else 0
        # [h, wheel_torque_weight (, time_weight when free) (, the spacecraft's parameter vector)]; free: h = 1/N
        self.p = p = cs.MX.sym("p", 2 + int(free) + np_sc)
        self.h, self.weight = p[0], p[1]
        self.shared_p = [p[2 + int(free):]] if fns.shared else []
        self.Z = cs.reshape(w[: nz * N], nz, N)
        self.Xk, self.Uk = self.Z[:self.nx, :], self.Z[self.nx:, :]
        self.XN = w[nz * N:]
        self.lam_f = cs.MX.sym("lam_f")
        self.n_node = nodes.size * N if nodes else 0
        self.lam_g = cs.MX.sym("lam_g", self.nx * N + self.n_node + (self.path.size * N if self.path else 0))

    def mapped(self, fn: cs.Function, count: int) -> cs.Function:
        return fn.map(count, "thread", self.threads) if self.threads > 1 else fn.map(count)

    def objective(self) -> cs.MX:
        n, h, weight, Uk = self.n, self.h, self.weight, self.Uk
        if self.free:  # sum_k (T_k h) q(u_k) + time_weight T, T_k the duration at node k (all equal at the optimum)
            q = cs.sum1(Uk[:n, :] ** 2) + weight * cs.sum1(Uk[n:, :] ** 2)
            return h * cs.dot(self.Xk[self.n_model_states, :], q) + self.p[2] * self.Xk[self.n_model_states, 0]
        return h * (cs.sumsqr(Uk[:n, :]) + weight * cs.sumsqr(Uk[n:, :]))

    def fatrop_nlp(self) -> dict:
        """The NLP with the gaps as x_{k+1} - F(x_k, u_k), for fatrop (which differentiates it itself)."""
        Xnext = cs.horzcat(self.Xk[:, 1:], self.XN)
        g = cs.vec(Xnext - self.mapped(self.fns.F, self.N)(self.Xk, self.Uk, self.h, *self.shared_p))
        return {"x": self.w, "p": self.p, "f": self.objective(), "g": g}

    def gaps(self) -> tuple[cs.MX, cs.MX]:
        """The shooting gaps F(x_k, u_k) - x_{k+1} and their Jacobian."""
        nx, nz, N, fns = self.nx, self.nz, self.N, self.fns
        Xnext = cs.horzcat(self.Xk[:, 1:], self.XN)
        jac = self._jf()[1]
        g = cs.vec(self.mapped(fns.F, N)(self.Xk, self.Uk, self.h, *self.shared_p) - Xnext)
        J = cs.horzcat(cs.diagcat(*cs.horzsplit(jac, nz)), cs.MX(nx * N, nx))
        rows = [k * nx + i for k in range(N) for i in range(nx)]
        cols = [(k + 1) * nz + i for k in range(N) for i in range(nx)]
        return g, J + cs.DM(cs.Sparsity.triplet(nx * N, nz * N + nx, rows, cols), -1.0)

    def _jf(self) -> list:
        """The one mapped call of JF (its outputs shared by the gaps' and the path bounds' Jacobians)."""
        if not hasattr(self, "_jf_out"):
            self._jf_out = self.mapped(self.fns.JF, self.N)(self.Xk, self.Uk, self.h, *self.shared_p)
        return self._jf_out

    def _sub(self, jac: bool) -> list:
        """The states and slopes along every interval: [x_next, y_sub, slopes (, jac, jac_sub,
        jac_slopes)], from F and SF (values), or from JF (with their sensitivities), mapped."""
        if jac:
            xn, J, ys, Ys, fs, Fs = self._jf()
            return [xn, ys, fs, J, Ys, Fs]
        ys, fs = self.mapped(self.fns.SF, self.N)(self.Xk, self.Uk, self.h, *self.shared_p)
        xn = self.mapped(self.fns.F, self.N)(self.Xk, self.Uk, self.h, *self.shared_p)
        return [xn, ys, fs]

    def path_parts(self, jac: bool = True) -> tuple[cs.MX, cs.MX | None]:
        """The path bounds' values (and Jacobian rows) of every interval (:mod:`vscmg.ocp.path`)."""
        pb, N, nz = self.path, self.N, self.nz
        if not jac:
            return cs.vec(pb.value_function().map(N)(self.Xk, *self._sub(False), self.h)), None
        g, Jb = pb.jacobian_function().map(N)(self.Xk, *self._sub(True), self.h)
        J = cs.horzcat(cs.diagcat(*cs.horzsplit(Jb, nz)), cs.MX(pb.size * N, self.nx))
        return cs.vec(g), J

    def hessian_blocks(self) -> list[cs.MX]:
        """Per interval, the Lagrangian's Hessian block of the gaps, the path bounds and the objective."""
        nx, nz, n_model_states, n, N = self.nx, self.nz, self.n_model_states, self.n, self.N
        L_gap = cs.reshape(self.lam_g[: nx * N], nx, N)
        S = self.fns.substeps
        seeds_sub, seeds_slope, H_path = cs.MX(nx, S * N), cs.MX(nx, (S + 2) * N), None
        if self.path is not None:
            mu = cs.reshape(self.lam_g[nx * N + self.n_node:], self.path.size, N)
            if self.nodes is None:  # linear in the states and slopes: seeds from mu and h alone
                s_end, seeds_sub, seeds_slope = self.path.linear_seeds_function().map(N)(mu, self.h)
            else:
                s_end, seeds_sub, seeds_slope, H_path = self.path.seeds_function().map(N)(
                    self.Xk, *self._sub(True), self.h, mu)
                H_path = cs.horzsplit(H_path, nz)
            L_gap = L_gap + s_end
        H_blocks = cs.horzsplit(self.mapped(self.fns.HF, N)(self.Xk, self.Uk, self.h, L_gap, seeds_sub, seeds_slope,
                                                            *self.shared_p), nz)
        if H_path is not None:
            H_blocks = [a + b for a, b in zip(H_blocks, H_path)]
        if self.free:  # d2/du2 = T h 2 D, d2/dT du = h 2 D u: one small SX Function, mapped
            zs, hs, ws, ls = cs.SX.sym("z", nz), cs.SX.sym("h"), cs.SX.sym("w"), cs.SX.sym("lam_f")
            qs = cs.sumsqr(zs[nx:nx + n]) + ws * cs.sumsqr(zs[nx + n:])
            duration = zs[n_model_states]  # the node's T follows its model states
            cost_hess = cs.Function("cost_hess", [zs, hs, ws, ls], [cs.triu(cs.hessian(ls * hs * duration * qs, zs)[0])])
            CH = cs.horzsplit(cost_hess.map(N)(self.Z, self.h, self.weight, self.lam_f), nz)
            return [b + c for b, c in zip(H_blocks, CH)]
        D = np.zeros(nz)
        D[nx:nx + n] = 2.0
        Dw = np.zeros(nz)
        Dw[nx + n:] = 2.0
        obj_hess = cs.diag(cs.DM(D)) + self.weight * cs.diag(cs.DM(Dw))
        return [b + self.lam_f * self.h * obj_hess for b in H_blocks]

    def node_parts(self, H_blocks: list) -> tuple[cs.MX, cs.MX, list, cs.MX]:
        """The node constraints at x_1..x_N: their values, Jacobian rows, the Hessian blocks with their
        share added, and the last node's block."""
        nodes, nx, n_model_states, nz, N = self.nodes, self.nx, self.n_model_states, self.nz, self.N
        nc = nodes.size
        Xnodes = cs.horzcat(self.Xk[:, 1:], self.XN)[:n_model_states, :]  # x_1 .. x_N (the carried model states)
        c_val, c_jac = self.mapped(nodes.JC, N)(Xnodes)
        g = cs.vec(self.mapped(nodes.C, N)(Xnodes))
        jb = cs.horzsplit(c_jac, n_model_states)
        J = cs.diagcat(cs.MX(0, nz), *[cs.horzcat(b, cs.MX(nc, nz - n_model_states)) for b in jb[:-1]],
                       cs.horzcat(jb[-1], cs.MX(nc, nx - n_model_states)))
        L_c = cs.reshape(self.lam_g[nx * N:nx * N + self.n_node], nc, N)
        hb = cs.horzsplit(self.mapped(nodes.HC, N)(Xnodes, L_c), n_model_states)
        rest = nz - n_model_states  # the node's other entries (duration, torques)
        H_blocks = [H_blocks[0]] + [H_blocks[k] + cs.diagcat(hb[k - 1], cs.MX(rest, rest)) for k in range(1, N)]
        return g, J, H_blocks, cs.diagcat(hb[-1], cs.MX(nx - n_model_states, nx - n_model_states))

    def functions(self) -> tuple[dict, cs.Function, cs.Function]:
        """(the nlp dict, jac_g, hess_lag)."""
        w, p = self.w, self.p
        f = self.objective()
        g_gap, J_gap = self.gaps()  # constraints: gaps, then the node constraints at x_1..x_N
        g_parts, J_parts = [g_gap], [J_gap]
        H_blocks = self.hessian_blocks()
        H_final = cs.MX(self.nx, self.nx)
        if self.nodes is not None:
            g_c, J_c, H_blocks, H_final = self.node_parts(H_blocks)
            g_parts.append(g_c)
            J_parts.append(J_c)
        g_eval = list(g_parts)
        if self.path is not None:
            g_p, J_p = self.path_parts(True)
            g_parts.append(g_p)
            J_parts.append(J_p)
            g_eval.append(self.path_parts(False)[0])
        g = cs.vertcat(*g_parts)
        J = cs.vertcat(*J_parts)
        H = cs.diagcat(*H_blocks, H_final)
        jac_g = cs.Function("jac_g", [w, p], [g, J], ["x", "p"], ["g", "jac_g_x"])
        hess_lag = cs.Function("hess_lag", [w, p, self.lam_f, self.lam_g], [H], ["x", "p", "lam_f", "lam_g"],
                               ["triu_hess_gamma_x_x"])
        return {"x": w, "p": p, "f": f, "g": cs.vertcat(*g_eval)}, jac_g, hess_lag


def _status(tr: Transcription, stats: dict) -> str:
    """IPOPT's return status, or fatrop's unified one prefixed by its name (e.g. "fatrop SOLVER_RET_SUCCESS")."""
    if tr.solver_name == "fatrop":
        return f"fatrop {stats.get('unified_return_status', stats.get('return_status'))}"
    return str(stats["return_status"])


def shape_key(problem: SlewProblem, backend: Backend, param_mode: ParamMode = ParamMode.BAKED,
               solver: str = "ipopt", reduce: bool = True, substep_bounds: bool = True) -> tuple:
    """What the NLP depends on: the spacecraft itself (baked), or only its shape (shared), with the
    intervals, the RK4 steps, the node constraints' expressions and the backend."""
    xs = cs.SX.sym("x", problem.layout.nx)
    cons = tuple((c.name, cs.Function("c", [xs], [c.expression(xs, problem.spacecraft)]).serialize())
                 for c in problem.constraints)
    sc = problem.spacecraft.shape if param_mode is ParamMode.VECTOR else problem.spacecraft
    return (param_mode, sc, problem.intervals, problem.steps_per_interval, cons, backend, problem.free_duration, solver,
            reduce, substep_bounds)


class MultipleShooting:
    """The transcription method (problem-independent, rockit style): multiple shooting, IPOPT.

    ``backend``: where the interval Functions run (compiled C, or the CasADi VM); ``opt``: the C
    optimisation level; ``cache_dir``: the build cache (default $VSCMG_CACHE_DIR or ~/.cache/vscmg);
    ``threads``: threads evaluating the intervals (default :data:`THREADS_DEFAULT`, one); ``ipopt``: extra IPOPT options; ``notice``: called
    with a message before a compile starts.

    ``param_mode``: how the spacecraft's numbers enter the NLP. ``ParamMode.BAKED`` (default): as constants
    of the interval Functions, the fastest code, one NLP (and library) per spacecraft.
    ``ParamMode.VECTOR`` (shared): the interval Functions are built from the parameter-vector model
    and the numbers (``vscmg.model.params.pack``) are part of the NLP parameter, so one NLP and one
    compiled library serve every spacecraft of the same shape (intervals, RK4 steps, node constraints):
    a new spacecraft of that shape changes only the parameter value (for trades and sweeps).
    ``native``: compile for this machine's CPU (``-march=native``; False for libraries shipped to
    other machines).

    ``reduce`` (default True): the NLP carries only the states the slew needs. Without gravity the
    translation (r_BN_N, v_BN_N) is a cyclic coordinate (no other state's rate depends on it, and no
    bound, cost or end condition names it), so the NLP's nodes hold the others (18 of 24 for four
    balanced devices) and r_BN_N, v_BN_N of the solution are recovered after the solve by flying the full model's RK4 over
    each interval from the nodes (the same discretisation: the full trajectory's shooting gaps are the
    NLP's). Decided on the model's own xdot (``casadi.depends_on``): with gravity, or a node
    constraint on r or v, every state is carried. Trajectories in and out (guesses, solutions, warm
    starts' trajectories) are always in the model's full layout.

    ``substep_bounds`` (default True): the gimbal-rate bound, the wheel-speed band and the node
    constraints are held inside every interval too, at the RK4 step ends and on each step's Hermite
    interpolant (:mod:`vscmg.ocp.path`), so that they hold in flight; False holds them at the nodes
    only (the peers' formulation; flown, the reference optimum then passes its gimbal-rate bound by 4 %).
    """

    def __init__(self, backend: Backend = Backend.AUTO, opt: str = "-O2", cache_dir=None,
                 threads: int | None = None, ipopt: dict | None = None, notice=None,
                 param_mode: ParamMode | str = ParamMode.BAKED, native: bool = True, solver: str | None = None,
                 reduce: bool = True, substep_bounds: bool = True):
        if solver is not None and solver not in SOLVERS:
            raise ValueError(f"unknown solver {solver!r}: one of {', '.join(SOLVERS)}")
        self.solver = solver
        self.reduce = bool(reduce)
        self.substep_bounds = bool(substep_bounds)
        self.param_mode = ParamMode(param_mode)
        self.native = native
        self.backend = resolve_backend(backend, who="vscmg slew")
        self.opt = opt
        self.cache_dir = cache_dir
        self.threads = threads
        self.ipopt = dict(ipopt or {})
        self.notice = notice
        self._transcriptions: dict[tuple, Transcription] = {}
        self._models: dict = {}
        self.compiles = 0  # libraries compiled by this method's builds (cache hits not counted)
        single_threaded_blas()  # IPOPT's numbers independent of the cores and the environment (ocp/blas.py)

    @property
    def shared(self) -> bool:
        return self.param_mode is ParamMode.VECTOR

    def model_of(self, problem: SlewProblem) -> Model:
        """The model the NLP is built on: the spacecraft's baked model, or its shape's parameter-vector
        model (whose ``p`` is the first spacecraft's; the NLP takes each problem's own)."""
        sc = problem.spacecraft
        key = sc.shape if self.shared else sc
        if key not in self._models:
            self._models[key] = build_model(sc, self.param_mode)
        return self._models[key]

    def transcribe(self, problem: SlewProblem) -> tuple[Transcription, bool]:
        """The problem's NLP and whether it was built now (False: reused)."""
        solver = self.solver_for(problem)
        key = shape_key(problem, self.backend, self.param_mode, solver, self.reduce, self.substep_bounds)
        if key in self._transcriptions:
            return self._transcriptions[key], False
        tr = build_transcription(self.model_of(problem), problem, self.backend, self.opt, self.cache_dir,
                                 self.threads, self.notice, self.native, solver, self.reduce, self.substep_bounds)
        self._transcriptions[key] = tr
        self.compiles += tr.compiles
        return tr, True

    def solver_for(self, problem: SlewProblem) -> str:
        """The NLP solver of ``problem``: this method's ``solver``, else the problem's (default "ipopt")."""
        return self.solver or problem.solver

    @property
    def transcriptions(self) -> int:
        """How many NLPs have been built."""
        return len(self._transcriptions)

    def start_state(self, problem: SlewProblem) -> np.ndarray:
        model = self.model_of(problem)
        if self.shared:  # the shape's model, with this spacecraft's numbers
            model = dataclasses.replace(model, p=pack(problem.spacecraft))
        return model_initial_state(model, problem.spacecraft)

    def path(self, problem: SlewProblem) -> EigenAxisPath:
        return eigen_axis_path(problem.spacecraft.hub.sigma_BNInit, problem.sigma_BN_final)

    def initial_guess(self, problem: SlewProblem) -> Trajectory:
        """The documented initial guess (:func:`vscmg.ocp.guess.eigen_axis_guess`)."""
        return eigen_axis_guess(problem.layout, self.start_state(problem), self.path(problem), problem.intervals,
                                problem.duration)

    def bounds(self, tr: Transcription, problem: SlewProblem, x0: np.ndarray, path: EigenAxisPath,
               sigma_bound: float = SIGMA_BOUND):
        lay = tr.layout
        nx, n, N = lay.nx + int(tr.free), lay.n, tr.intervals  # the full layout [x, (T), u], then tr's part
        lbz = np.full(nx + lay.nu, -np.inf)
        ubz = np.full(nx + lay.nu, np.inf)
        lbz[lay.sigma_BN], ubz[lay.sigma_BN] = -sigma_bound, sigma_bound
        lbz[lay.gammaDot], ubz[lay.gammaDot] = -problem.gammaDot_max, problem.gammaDot_max
        lbz[lay.Omega], ubz[lay.Omega] = problem.Omega_min, problem.Omega_max
        if tr.free:
            lbz[lay.nx], ubz[lay.nx] = problem.duration_min, problem.duration_max
        lbz[nx:nx + n], ubz[nx:nx + n] = -problem.u_g_max, problem.u_g_max
        lbz[nx + n:], ubz[nx + n:] = -problem.u_s_max, problem.u_s_max
        lbN, ubN = lbz[:nx].copy(), ubz[:nx].copy()
        for sl, val in ((lay.sigma_BN, path.sigma_final), (lay.omega_BN_B, 0.0), (lay.gammaDot, 0.0)):
            lbN[sl] = ubN[sl] = val
        lb0, ub0 = lbz.copy(), ubz.copy()
        lb0[:lay.nx] = ub0[:lay.nx] = x0
        zi = tr.z_index()
        xi = zi[:tr.nx_node]
        lbx = np.concatenate([lb0[zi], np.tile(lbz[zi], N - 1), lbN[xi]])
        ubx = np.concatenate([ub0[zi], np.tile(ubz[zi], N - 1), ubN[xi]])
        lbg, ubg = np.zeros(tr.ng), np.zeros(tr.ng)
        lo = hi = np.zeros(0)
        if tr.nodes is not None:
            xs = cs.SX.sym("x", lay.nx)
            lo = np.concatenate([c.bounds(int(c.expression(xs, problem.spacecraft).numel()))[0]
                                 for c in problem.constraints])
            hi = np.concatenate([c.bounds(int(c.expression(xs, problem.spacecraft).numel()))[1]
                                 for c in problem.constraints])
            lbg[tr.n_gaps:tr.n_gaps + tr.n_node] = np.tile(lo, N)
            ubg[tr.n_gaps:tr.n_gaps + tr.n_node] = np.tile(hi, N)
        if tr.path is not None:
            a, b = tr.path.bounds(problem.gammaDot_max, problem.Omega_min, problem.Omega_max, lo, hi, N)
            lbg[tr.n_gaps + tr.n_node:], ubg[tr.n_gaps + tr.n_node:] = a, b
        return lbx, ubx, lbg, ubg

    def array_data(self, problem: SlewProblem) -> ArrayData:
        """The spacecraft's numbers a steered guess needs (:class:`vscmg.ocp.guess.ArrayData`)."""
        lay, sc = problem.layout, problem.spacecraft
        x0 = self.start_state(problem)
        xs = cs.SX.sym("x", lay.nx)
        g = cs.SX.sym("gamma", lay.n)
        A = cs.substitute(gimbal_torque_axes(xs, sc), xs[lay.gamma], g)
        A = cs.Function("axes", [g], [cs.substitute(A, xs, cs.DM(x0))])
        model = build_model(sc, ParamMode.BAKED) if self.shared else self.model_of(problem)
        inertia = np.array(model["mass_properties"](x0)[3], dtype=float)
        H_N = np.array(model["energy"](x0)[3], dtype=float).ravel()
        h = np.array([v.IW1 * v.Omega for v in sc.vscmgs], dtype=float)
        return ArrayData(A, h, inertia, H_N)

    def start_guesses(self, problem: SlewProblem, count: int) -> list[tuple[StartSpec, Trajectory, EigenAxisPath, float]]:
        """The first ``count`` starts of :func:`vscmg.ocp.guess.start_specs`: (spec, guess, path the
        slew runs on, MRP bound), the same every call."""
        x0 = self.start_state(problem)
        short = self.path(problem)
        x0[problem.layout.sigma_BN] = short.sigma_start
        other = long_way(short)
        peak = float(np.abs(other.sigma(np.linspace(0.0, 1.0, 181))).max())
        possible = peak * 1.25 <= LONG_WAY_SIGMA_MAX
        arr = None
        out = []
        for spec in start_specs(count, possible):
            path = other if spec.long_way else short
            bound = max(SIGMA_BOUND, 1.25 * peak) if spec.long_way else SIGMA_BOUND
            if spec.kind == "steered":
                arr = arr or self.array_data(problem)
                guess = steered_guess(problem.layout, x0, path, problem.intervals, problem.duration, arr,
                                      spec.shape, spec.null_gain, problem.gammaDot_max)
            else:
                guess = eigen_axis_guess(problem.layout, x0, path, problem.intervals, problem.duration, spec.shape)
            out.append((spec, guess, path, bound))
        return out

    def solve(self, problem: SlewProblem, guess: Trajectory | None = None, *,
              warm_start: SlewSolution | None = None, starts: int | None = None, workers: int | None = None,
              client=None, progress: bool | None = None, verbose: bool = False) -> SlewSolution:
        """Solve ``problem``; ``guess`` a trajectory to start from (e.g. ``earlier.trajectory`` for a new
        target), or ``warm_start`` an earlier solution of the same shape, primal and dual, with IPOPT's
        warm-start options (for re-solving the same or a barely changed problem: the barrier starts
        at 1e-9, so a new target is better started from ``guess``).

        ``starts`` (None: the problem's ``starts``, else 1) > 1: a multi-start from the first ``starts`` guesses of
        :func:`vscmg.ocp.guess.start_specs` (different in kind: attitude profiles, steered gimbals,
        null motions, the long way round), on the one NLP, in parallel on ``workers`` threads (default:
        one per core, at most ``starts``) or as tasks of a ``distributed.Client`` given as ``client``.
        The best solution (lowest objective of those solved) is returned, with every start's outcome
        in ``solution.starts`` and how many reached the best in ``solution.reached_best``.

        ``progress``: the one-line progress on stderr (None: on a terminal only); ``verbose``: IPOPT's
        own log on stdout instead. A solve that does not converge returns a solution with
        ``success`` False and IPOPT's status; it does not raise.
        """
        if not isinstance(problem, SlewProblem):
            raise validate.wrong_type("MultipleShooting.solve", "problem", "a SlewProblem", problem, loader="load_problem(path)")
        if starts is None:
            starts = 1 if guess is not None or warm_start is not None else (problem.starts or 1)
        starts = validate.integer("MultipleShooting.solve", "starts", starts, 1, MAX_STARTS)
        if starts > 1:
            if guess is not None or warm_start is not None:
                raise ValueError("a multi-start makes its own guesses: give starts=1 with a guess or a warm start")
            return self._multi_start(problem, int(starts), workers, client, progress)
        t0 = time.perf_counter()
        tr, built = self.transcribe(problem)
        x0 = self.start_state(problem)
        path = self.path(problem)
        x0 = x0.copy()
        x0[problem.layout.sigma_BN] = path.sigma_start
        args = {}
        if warm_start is not None:
            if guess is not None:
                raise ValueError("give a guess or a warm start, not both")
            if warm_start.w.size != tr.nw or warm_start.lam_g.size != tr.ng:
                raise ValueError(f"the warm start has {warm_start.w.size} variables and {warm_start.lam_g.size} "
                                 f"constraints; this problem has {tr.nw} and {tr.ng}")
            args.update(x0=warm_start.w, lam_x0=warm_start.lam_x, lam_g0=warm_start.lam_g)
            guess_kind = "warm start"
        else:
            if guess is None:
                guess = eigen_axis_guess(problem.layout, x0, path, problem.intervals, problem.duration)
                guess_kind = "eigen-axis"
            else:
                guess_kind = "given trajectory"
            guess.check(problem.layout, problem.intervals)
        sol = self._run(tr, problem, x0, path, SIGMA_BOUND, guess, args, guess_kind, t0, built,
                        warm_start is not None, progress, verbose)
        return sol

    def _run(self, tr: Transcription, problem: SlewProblem, x0, path, sigma_bound, guess, args, guess_kind,
             t0, built, warm, progress, verbose, slot: int = 0, ipopt: dict | None = None,
             stop=None) -> SlewSolution:
        lbx, ubx, lbg, ubg = self.bounds(tr, problem, x0, path, sigma_bound)
        args = {**args, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg, "p": tr.parameters(problem)}
        if guess is not None:
            args["x0"] = np.clip(tr.pack(guess, problem.duration), lbx, ubx)
        shown = False if verbose else (sys.stderr.isatty() if progress is None else bool(progress))
        solver, cb = tr.solver(verbose, warm, self.ipopt if ipopt is None else ipopt, slot,
                               shown or stop is not None)
        construction_s = time.perf_counter() - t0
        line = ProgressLine(shown and cb is not None)
        if cb is not None:
            cb.lbg, cb.ubg, cb.iterations = lbg, ubg, 0
            cb.report = line if shown else None
            cb.stop = stop
        t1 = time.perf_counter()
        try:
            res = solver(**args)
        finally:
            if cb is not None:
                cb.report = cb.stop = None
            line.close()
        solve_s = time.perf_counter() - t1
        stats = solver.stats()
        w = np.array(res["x"], dtype=float).ravel()
        g = np.array(res["g"], dtype=float).ravel()
        requested = problem
        if tr.free:  # the solution flies the fixed-time problem at the duration found
            problem = problem.fixed(min(max(tr.duration_of(w), problem.duration_min), problem.duration_max))
        return SlewSolution(
            requested=requested,
            problem=problem, layout=problem.layout, t=np.linspace(0.0, problem.duration, problem.intervals + 1),
            trajectory=tr.unpack(w, x0, problem.interval, pack(problem.spacecraft) if tr.shared else None),
            objective=float(res["f"]), status=_status(tr, stats),
            success=bool(stats["success"]), iterations=int(stats["iter_count"]), solve_s=solve_s,
            construction_s=construction_s, compile_s=tr.compile_s if built else 0.0, backend=tr.backend.value,
            guess=guess_kind, sigma_final=path.sigma_final, w=w, g=g, lam_x=np.array(res["lam_x"]).ravel(),
            lam_g=np.array(res["lam_g"]).ravel(), gap=float(np.max(np.abs(g[: tr.n_gaps]), initial=0.0)),
            node_constraint_excess=float(np.max(np.maximum(lbg - g, g - ubg)[tr.n_gaps:tr.n_gaps + tr.n_node],
                                                initial=0.0)),
            substep_excess=float(np.max(np.maximum(lbg - g, g - ubg)[tr.n_gaps + tr.n_node:], initial=0.0)),
            sigma_bound=sigma_bound)

    def _multi_start(self, problem: SlewProblem, count: int, workers: int | None, client,
                     progress: bool | None) -> SlewSolution:
        t0 = time.perf_counter()
        tr, built = self.transcribe(problem)
        x0 = self.start_state(problem)
        x0[problem.layout.sigma_BN] = self.path(problem).sigma_start
        plan = self.start_guesses(problem, count)
        t_guess = time.perf_counter()
        ipopt = {"max_iter": MULTI_START_MAX_ITER, **self.ipopt}
        line = StartsLine(count, progress)
        results: list[SlewSolution | None] = [None] * count
        import threading

        stop = threading.Event()  # set on any exception here (SIGINT, SIGTERM): the running starts stop
        try:
            if client is not None:
                client.register_plugin(StartMethods())  # idempotent: a worker keeps its methods
                futures = [client.submit(_remote_start, self.settings(), problem, x0, path, bound, guess,
                                         spec.name, pure=False) for spec, guess, path, bound in plan]
                try:
                    for k, fut in enumerate(futures):
                        results[k] = fut.result()
                        line.done(results[k])
                except BaseException:
                    client.cancel(futures)
                    raise
            else:
                from concurrent.futures import ThreadPoolExecutor, as_completed

                n_workers = max(1, min(count, workers or (os.cpu_count() or 1)))
                slots = list(range(n_workers))
                lock = threading.Lock()

                def one(k):
                    with lock:
                        slot = slots.pop()
                    try:
                        spec, guess, path, bound = plan[k]
                        return k, self._run(tr, problem, x0, path, bound, guess, {}, spec.name,
                                            time.perf_counter(), False, False, False, False, slot, ipopt,
                                            stop)
                    finally:
                        with lock:
                            slots.append(slot)

                ex = ThreadPoolExecutor(n_workers)
                try:
                    for fut in as_completed([ex.submit(one, k) for k in range(count)]):
                        k, sol = fut.result()
                        results[k] = sol
                        line.done(sol)
                except BaseException:  # the queued starts are dropped, the running ones stop at their next iteration
                    stop.set()
                    ex.shutdown(wait=True, cancel_futures=True)
                    raise
                ex.shutdown(wait=True)
        finally:
            line.close()
        wall = time.perf_counter() - t_guess
        solved = [k for k, r in enumerate(results) if r.success]
        pool = solved or list(range(count))
        best_k = min(pool, key=lambda k: (results[k].objective if solved else results[k].max_violation()[1], k))
        best = results[best_k]
        f_best = best.objective
        reports = tuple(StartReport(name=plan[k][0].name, status=r.status, success=r.success, objective=r.objective,
                                    iterations=r.iterations, solve_s=r.solve_s,
                                    reached_best=bool(r.success and best.success and
                                                      abs(r.objective - f_best) <= BEST_RTOL * max(1.0, abs(f_best))),
                                    best=k == best_k)
                        for k, r in enumerate(results))
        return dataclasses.replace(best, starts=reports, solve_s=wall, construction_s=t_guess - t0,
                                   compile_s=tr.compile_s if built else 0.0)

    def settings(self) -> dict:
        """What a worker needs to make the same method (for :func:`_remote_start`)."""
        return {"backend": self.backend.value, "opt": self.opt, "cache_dir": self.cache_dir, "threads": 1,
                "ipopt": self.ipopt, "param_mode": self.param_mode.value, "native": self.native, "solver": self.solver,
                "reduce": self.reduce, "substep_bounds": self.substep_bounds}


try:
    from distributed.diagnostics.plugin import WorkerPlugin as _WorkerPlugin
except ImportError:  # without distributed a multi-start runs on threads (a client needs distributed)
    _WorkerPlugin = object


class StartMethods(_WorkerPlugin):
    """Worker plugin: the methods of the multi-starts a Dask worker runs, one per settings
    (:meth:`MultipleShooting.settings`), so that a worker builds each NLP once. Registered by every
    multi-start on a client; ``idempotent``: a second registration keeps the worker's methods."""

    name = "vscmg-ocp-start-methods"
    idempotent = True

    def __init__(self):
        self.methods: dict[str, MultipleShooting] = {}

    def method(self, settings: dict) -> MultipleShooting:
        key = repr(sorted(settings.items()))
        if key not in self.methods:
            s = dict(settings)
            self.methods[key] = MultipleShooting(Backend(s.pop("backend")), **s)
        return self.methods[key]


def _remote_start(settings: dict, problem: SlewProblem, x0, path, bound, guess, name) -> SlewSolution:
    """One start on a Dask worker, on its :class:`StartMethods` plugin's method for ``settings``."""
    from distributed import get_worker

    method = get_worker().plugins[StartMethods.name].method(settings)
    t0 = time.perf_counter()
    tr, built = method.transcribe(problem)
    ipopt = {"max_iter": MULTI_START_MAX_ITER, **method.ipopt}
    return method._run(tr, problem, x0, path, bound, guess, {}, name, t0, built, False, False, False, 0, ipopt)


def solve_slew(problem: SlewProblem, **kw) -> SlewSolution:
    """One-shot: ``MultipleShooting(**kw).solve(problem)`` (keep a MultipleShooting to reuse the NLP)."""
    return MultipleShooting(**kw).solve(problem)
