"""The multiple-shooting NLP of a :class:`~vscmg.ocp.problem.SlewProblem`'s shape, and its derivatives.

Decision variables, interval by interval: w = [x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N], the
torques u_k = [u_g, u_s] held over interval k. Constraints: the shooting gaps F(x_k, u_k, h) - x_{k+1}
= 0 (:mod:`vscmg.ocp.interval`) and the problem's node constraints at x_1..x_N. Objective:
h sum_k (|u_g,k|^2 + weight |u_s,k|^2), the integral of the problem's running cost.

Everything a solve may change is data, not structure: the interval length h and the wheel-torque
weight are NLP parameters; the start state, the target, the end conditions, the torque, gimbal-rate
and wheel-speed limits and the node constraints' bounds are variable or constraint bounds. So one
:class:`Transcription` serves every problem of the same shape (spacecraft, intervals, RK4 steps per
interval, node constraints); :class:`vscmg.ocp.method.MultipleShooting` keeps one per shape.

On the shared NLP (``param_mode=ParamMode.VECTOR``) the spacecraft's numbers are data too: the
interval Functions are built from the parameter-vector model and the NLP parameter is [h, weight, p]
with ``p = vscmg.model.params.pack(spacecraft)``.

The NLP's derivatives are handed to IPOPT ready-made (``jac_g`` and ``hess_lag``): the interval
Jacobians and Hessians of all intervals come from one mapped call each of the interval Functions,
compiled C (the ``compiled`` backend) or the CasADi virtual machine (``casadi``), and are placed
block-diagonally. IPOPT options: tolerance 1e-8, exact Hessian, ``bound_relax_factor`` 0 so that every
bound holds exactly at the nodes. A :class:`SolveRequest` is one solve of it: the start state, the
path, the guess, the MRP bound and how IPOPT runs.
"""

from __future__ import annotations

import functools
import hashlib
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as cs
import numpy as np

from vscmg.codegen import Backend, compile_functions
from vscmg.model.build import Model
from vscmg.model.layout import Layout
from vscmg.model.params import ParamMode, n_params, pack

from .attitude import EigenAxisPath
from .guess import Trajectory
from .path import SubstepBounds
from .interval import (IntervalFunctions, NodeFunctions, carried_states, embed, interval_functions, interval_names,
                       is_shared, node_functions, recovery_function)
from .problem import SOLVERS, SlewProblem
from .progress import IterationCallback
from .solution import SlewSolution

SIGMA_BOUND = 3.0
"""[-] bound on every MRP component at the nodes: |sigma| = 3 is 4 atan(3) = 287 deg from N, far from
the singularity at 360 deg; a slew on the sets chosen here needs at most 2.414. A start the long way
round gets 1.25 times its path's largest |sigma| instead when that is larger (up to
:data:`vscmg.ocp.starts.LONG_WAY_SIGMA_MAX`)."""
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
    steps_per_interval: int  # RK4 steps inside each interval (the problem's steps_per_interval)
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
            self._recover.append(recovery_function(self.model, self.steps_per_interval, self.carried, N))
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
    steps_per_interval = problem.steps_per_interval
    states = _carried(model, problem) if reduce else tuple(range(model.layout.nx))
    reduced = len(states) < model.layout.nx
    name = (f"slew_{_digest(model.hash, str(steps_per_interval), repr(states) if reduced else '')}"
            + ("t" if free else "") + ("x" if use_fatrop else ""))
    carried = states if reduced else None

    def symbolic() -> IntervalFunctions:
        return interval_functions(model, steps_per_interval, name, free, external=use_fatrop, states=carried)

    nodes = _node_functions(problem, model.layout.nx, states)  # a node constraint sees the model's states
    compiled = _Compiled()
    if backend is Backend.COMPILED:
        # keyed on what the interval Functions are made from (the model's hash, the steps, the states,
        # the code that builds them), so a cache hit builds none of them: no SX derivatives, no C
        record = {"model": model.hash, "steps": steps_per_interval, "free": free, "external": use_fatrop,
                  "states": list(states), "interval_code": _interval_code_digest()}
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
    return Transcription(model, problem.intervals, steps_per_interval, backend, fns, nodes, problem_nlp, jac_g,
                         hess_lag, t_build + (t2 - t1), compiled.seconds, compiled.compiles,
                         tuple(compiled.libraries), free, solver, states if reduced else (), nlp.path)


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


def status(tr: Transcription, stats: dict) -> str:
    """IPOPT's return status, or fatrop's unified one prefixed by its name (e.g. "fatrop SOLVER_RET_SUCCESS")."""
    if tr.solver_name == "fatrop":
        return f"fatrop {stats.get('unified_return_status', stats.get('return_status'))}"
    return str(stats["return_status"])


@dataclass(frozen=True, eq=False)
class SolveRequest:
    """One solve of a problem's NLP (:meth:`vscmg.ocp.method.MultipleShooting.run_request`): where it
    starts and how IPOPT runs."""

    problem: SlewProblem
    x0: np.ndarray  # the start state, sigma_BN on the path's MRP set
    path: EigenAxisPath  # the eigen-axis path the slew runs on (its sets give the start and the target)
    guess: Trajectory | None  # the initial trajectory (None with a warm start)
    guess_kind: str  # what the solution reports as its guess
    sigma_bound: float = SIGMA_BOUND  # bound on every MRP component at the nodes
    warm_start: SlewSolution | None = None  # an earlier solution, primal and dual, with IPOPT's warm start
    ipopt: dict | None = None  # IPOPT options (None: the method's)
    progress: bool | None = False  # the one-line progress (None: on a terminal only)
    verbose: bool = False  # IPOPT's own log on stdout
    slot: int = 0  # which IPOPT instance (one per thread of a multi-start)
