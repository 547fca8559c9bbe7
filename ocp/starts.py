"""The starts of a slew: the guesses of a multi-start, the multi-start on threads or on Dask.

A multi-start (:meth:`vscmg.ocp.method.MultipleShooting.solve` with ``starts`` > 1) solves the one
NLP from the first ``starts`` guesses of :func:`vscmg.ocp.guess.start_specs` (attitude profiles,
steered gimbals, null motions, the long way round), in parallel threads (one IPOPT instance per
thread) or as tasks of a ``distributed.Client``, whose workers keep their methods in the
:class:`StartMethods` plugin; the best solution is returned with every start's outcome.
"""

from __future__ import annotations

import dataclasses
import os
import time

import numpy as np

from vscmg.codegen import Backend

from .attitude import EigenAxisPath, long_way
from .guess import StartSpec, Trajectory, eigen_axis_guess, start_specs, steered_guess
from .nlp import SIGMA_BOUND, SolveRequest
from .problem import SlewProblem
from .progress import StartsLine
from .solution import SlewSolution, StartReport

LONG_WAY_SIGMA_MAX = 6.0  # [-] beyond this (a long way round of more than 320 deg from N) no such start
MULTI_START_MAX_ITER = 500  # IPOPT iterations per start of a multi-start (unless ipopt= sets max_iter)
BEST_RTOL = 1e-6  # starts whose objective is within this (relative) of the best one "reached the best"


def start_guesses(method, problem: SlewProblem,
                  count: int) -> list[tuple[StartSpec, Trajectory, EigenAxisPath, float]]:
    """The first ``count`` starts of :func:`vscmg.ocp.guess.start_specs` on ``method`` (a
    :class:`~vscmg.ocp.method.MultipleShooting`): (spec, guess, path the slew runs on, MRP bound), the
    same every call."""
    x0 = method.start_state(problem)
    short = method.path(problem)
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
            arr = arr or method.array_data(problem)
            guess = steered_guess(problem.layout, x0, path, problem.intervals, problem.duration, arr,
                                  spec.shape, spec.null_gain, problem.gammaDot_max)
        else:
            guess = eigen_axis_guess(problem.layout, x0, path, problem.intervals, problem.duration, spec.shape)
        out.append((spec, guess, path, bound))
    return out


def multi_start(method, problem: SlewProblem, count: int, workers: int | None, client,
                progress: bool | None) -> SlewSolution:
    """The best of ``count`` starts of ``problem`` on ``method`` (a
    :class:`~vscmg.ocp.method.MultipleShooting`): its ``solve`` with ``starts`` > 1."""
    t0 = time.perf_counter()
    tr, built = method.transcribe(problem)
    x0 = method.start_state(problem)
    x0[problem.layout.sigma_BN] = method.path(problem).sigma_start
    plan = method.start_guesses(problem, count)
    t_guess = time.perf_counter()
    ipopt = {"max_iter": MULTI_START_MAX_ITER, **method.ipopt}
    line = StartsLine(count, progress)
    results: list[SlewSolution | None] = [None] * count
    import threading

    stop = threading.Event()  # set on any exception here (SIGINT, SIGTERM): the running starts stop
    try:
        if client is not None:
            client.register_plugin(StartMethods())  # idempotent: a worker keeps its methods
            futures = [client.submit(remote_start, type(method), method.settings(),
                                     SolveRequest(problem, x0, path, guess, spec.name, bound, ipopt=ipopt),
                                     pure=False) for spec, guess, path, bound in plan]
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
                    request = SolveRequest(problem, x0, path, guess, spec.name, bound, ipopt=ipopt, slot=slot)
                    return k, method.run_request(tr, request, time.perf_counter(), stop=stop)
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


try:
    from distributed.diagnostics.plugin import WorkerPlugin as _WorkerPlugin
except ImportError:  # without distributed a multi-start runs on threads (a client needs distributed)
    _WorkerPlugin = object


class StartMethods(_WorkerPlugin):
    """Worker plugin: the methods of the multi-starts a Dask worker runs, one per settings
    (:meth:`vscmg.ocp.method.MultipleShooting.settings`), so that a worker builds each NLP once.
    Registered by every multi-start on a client; ``idempotent``: a second registration keeps the
    worker's methods."""

    name = "vscmg-ocp-start-methods"
    idempotent = True

    def __init__(self):
        self.methods: dict = {}

    def method(self, kind, settings: dict):
        """This worker's method of class ``kind`` made with ``settings`` (made on first use)."""
        key = repr((kind.__qualname__, sorted(settings.items())))
        if key not in self.methods:
            s = dict(settings)
            self.methods[key] = kind(Backend(s.pop("backend")), **s)
        return self.methods[key]


def remote_start(kind, settings: dict, request: SolveRequest) -> SlewSolution:
    """One start on a Dask worker, on its :class:`StartMethods` plugin's method (class ``kind``, made
    with ``settings``)."""
    from distributed import get_worker

    method = get_worker().plugins[StartMethods.name].method(kind, settings)
    t0 = time.perf_counter()
    tr, built = method.transcribe(request.problem)
    return method.run_request(tr, request, t0, built)
