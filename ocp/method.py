"""The transcription method for :class:`~vscmg.ocp.problem.SlewProblem`: multiple shooting, IPOPT
(or fatrop) through casadi.nlpsol.

:class:`MultipleShooting` keeps one NLP (:class:`vscmg.ocp.nlp.Transcription`) per problem shape
(:func:`shape_key`): a second solve with a new target, new limits or a new duration builds and compiles
nothing. With ``MultipleShooting(param_mode=ParamMode.VECTOR)`` (the shared NLP) the spacecraft's
numbers are data too, and the shape is the spacecraft's *shape* (device count and modes, gravity), not
the spacecraft: one NLP and one compiled library serve, say, every skew angle of a pyramid. The
default (``ParamMode.BAKED``) keeps the numbers as constants, one NLP per spacecraft. A multi-start
(``starts`` > 1) is :mod:`vscmg.ocp.starts`'.

MRPs: the start and the target are put on the MRP sets of the eigen-axis path
(:func:`vscmg.ocp.attitude.eigen_axis_path`), so a target beyond 180 deg is reached by its shadow set,
the short way round, and the MRPs along the slew stay continuous and away from their singularity;
every node's |sigma_i| is also bounded by :data:`vscmg.ocp.nlp.SIGMA_BOUND`.
"""

from __future__ import annotations

import dataclasses
import sys
import time

import casadi as cs
import numpy as np

from vscmg.codegen import Backend, resolve_backend
from vscmg.model import validate
from vscmg.model.build import Model, build_model, model_initial_state
from vscmg.model.params import ParamMode, pack

from .attitude import EigenAxisPath, eigen_axis_path
from .blas import single_threaded_blas
from .guess import ArrayData, StartSpec, Trajectory, eigen_axis_guess
from .nlp import SIGMA_BOUND, SolveRequest, Transcription, build_transcription, status
from .problem import MAX_STARTS, SOLVERS, SlewProblem, gimbal_torque_axes
from .progress import ProgressLine
from .solution import SlewSolution
from .starts import multi_start, start_guesses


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
    ``threads``: threads evaluating the intervals (default :data:`vscmg.ocp.nlp.THREADS_DEFAULT`, one);
    ``ipopt``: extra IPOPT options; ``notice``: called with a message before a compile starts.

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
        self._node_bounded: MultipleShooting | None = None  # node_bounded(), made on first use
        single_threaded_blas()  # IPOPT's numbers independent of the cores and the environment (ocp/blas.py)

    @property
    def shared(self) -> bool:
        return self.param_mode is ParamMode.VECTOR

    def node_bounded(self) -> MultipleShooting:
        """This method with the path bounds held at the nodes only (``substep_bounds=False``; itself when
        they already are), made once and kept: the same interval library (the bounds inside the intervals
        are glue of the NLP, not of the library), so it compiles nothing of its own. The global search
        screens on it (:mod:`vscmg.ocp.search`)."""
        if not self.substep_bounds:
            return self
        if self._node_bounded is None:
            self._node_bounded = MultipleShooting(self.backend, self.opt, self.cache_dir, self.threads, self.ipopt,
                                                  self.notice, self.param_mode, self.native, self.solver,
                                                  self.reduce, substep_bounds=False)
            self._node_bounded._models = self._models  # one model per spacecraft for both
        return self._node_bounded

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
        """The first ``count`` starts of a multi-start (:func:`vscmg.ocp.starts.start_guesses`)."""
        return start_guesses(self, problem, count)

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
            return multi_start(self, problem, starts, workers, client, progress)
        t0 = time.perf_counter()
        tr, built = self.transcribe(problem)
        x0 = self.start_state(problem)
        path = self.path(problem)
        x0 = x0.copy()
        x0[problem.layout.sigma_BN] = path.sigma_start
        if warm_start is not None:
            if guess is not None:
                raise ValueError("give a guess or a warm start, not both")
            if warm_start.w.size != tr.nw or warm_start.lam_g.size != tr.ng:
                raise ValueError(f"the warm start has {warm_start.w.size} variables and {warm_start.lam_g.size} "
                                 f"constraints; this problem has {tr.nw} and {tr.ng}")
            guess_kind = "warm start"
        else:
            if guess is None:
                guess = eigen_axis_guess(problem.layout, x0, path, problem.intervals, problem.duration)
                guess_kind = "eigen-axis"
            else:
                guess_kind = "given trajectory"
            guess.check(problem.layout, problem.intervals)
        request = SolveRequest(problem, x0, path, guess, guess_kind, SIGMA_BOUND, warm_start, progress=progress,
                               verbose=verbose)
        return self.run_request(tr, request, t0, built)

    def run_request(self, tr: Transcription, request: SolveRequest, t0: float, built: bool = False,
                    stop=None) -> SlewSolution:
        """Solve ``request`` on ``tr`` (``request.problem``'s NLP): ``t0`` when its construction began,
        ``built`` whether ``tr`` was built for it (its compile time is then reported); ``stop`` a
        threading.Event that ends the solve at IPOPT's next iteration."""
        problem, x0, path, guess, sigma_bound = (request.problem, request.x0, request.path, request.guess,
                                                 request.sigma_bound)
        warm, verbose, progress, ipopt = (request.warm_start is not None, request.verbose, request.progress,
                                          request.ipopt)
        args = {}
        if warm:
            ws = request.warm_start
            args.update(x0=ws.w, lam_x0=ws.lam_x, lam_g0=ws.lam_g)
        lbx, ubx, lbg, ubg = self.bounds(tr, problem, x0, path, sigma_bound)
        args = {**args, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg, "p": tr.parameters(problem)}
        if guess is not None:
            args["x0"] = np.clip(tr.pack(guess, problem.duration), lbx, ubx)
        shown = False if verbose else (sys.stderr.isatty() if progress is None else bool(progress))
        solver, cb = tr.solver(verbose, warm, self.ipopt if ipopt is None else ipopt, request.slot,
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
            objective=float(res["f"]), status=status(tr, stats),
            success=bool(stats["success"]), iterations=int(stats["iter_count"]), solve_s=solve_s,
            construction_s=construction_s, compile_s=tr.compile_s if built else 0.0, backend=tr.backend.value,
            guess=request.guess_kind, sigma_final=path.sigma_final, w=w, g=g, lam_x=np.array(res["lam_x"]).ravel(),
            lam_g=np.array(res["lam_g"]).ravel(), gap=float(np.max(np.abs(g[: tr.n_gaps]), initial=0.0)),
            node_constraint_excess=float(np.max(np.maximum(lbg - g, g - ubg)[tr.n_gaps:tr.n_gaps + tr.n_node],
                                                initial=0.0)),
            substep_excess=float(np.max(np.maximum(lbg - g, g - ubg)[tr.n_gaps + tr.n_node:], initial=0.0)),
            sigma_bound=sigma_bound)

    def settings(self) -> dict:
        """What a worker needs to make the same method (:func:`vscmg.ocp.starts.remote_start`)."""
        return {"backend": self.backend.value, "opt": self.opt, "cache_dir": self.cache_dir, "threads": 1,
                "ipopt": self.ipopt, "param_mode": self.param_mode.value, "native": self.native, "solver": self.solver,
                "reduce": self.reduce, "substep_bounds": self.substep_bounds}


def solve_slew(problem: SlewProblem, **kw) -> SlewSolution:
    """One-shot: ``MultipleShooting(**kw).solve(problem)`` (keep a MultipleShooting to reuse the NLP)."""
    return MultipleShooting(**kw).solve(problem)
