"""Running a sweep on dask.distributed: one task per case, results journalled as they arrive.

* Cluster: a :class:`distributed.LocalCluster` sized to the machine (one single-threaded worker process
  per core) unless a running scheduler's address is given, or a :class:`distributed.Client` is passed.
* Models: one per shape, built and compiled once here (:mod:`.modelcache`), shipped to every worker
  (present and future) by a worker plugin; a worker loads each shape's model once.
* Faults: a case that raises is a row with ``status = "error"`` and its error (it is not retried: the
  same inputs fail the same way). A worker that dies (killed, out of memory) has its tasks rescheduled
  by the scheduler onto the others; a case that kills ``distributed.scheduler.allowed-failures`` + 1
  workers in a row comes back as a ``KilledWorker`` error row. Every case is one task keyed on its
  hash, and a finished case is recorded once, by hash: nothing is lost or counted twice.
* Resume: rows already in ``--out`` (or in its journal, after a run that was stopped) whose hash matches
  a case of the sweep are kept and the case is not run again (errors are rerun with
  ``retry_failed``).
"""

from __future__ import annotations

import logging
import os
import shutil
import signal
import sys
import tempfile
import time
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from vscmg.codegen import Backend, resolve_backend
from vscmg.codegen.cache import install
from vscmg.model.scenario import scenario_from_dict
from vscmg.model.validate import InputError

from . import modelcache
from .cases import META_COLUMNS, ModelStore, Task, run_task
from .results import Journal, check_results_path, journal_path, read_journal, read_results, write_results
from .spec import Case, Sweep, shape_of

PLUGIN_NAME = "vscmg-sweep-models"
TASKS_PER_WORKER = 64
"""Cases in flight per worker (the submission window): enough that no worker waits for the client to
submit its next case, few enough that the scheduler holds a bounded number of tasks whatever N is."""
WINDOW_MIN = 256  # in flight at the least, for a cluster of few workers


def make_task(sweep: Sweep, case: Case, backend: Backend | str = Backend.AUTO) -> Task:
    data, ref = sweep.case_tables(case.values)
    return Task(index=case.index, case_hash=case.hash, draw=case.draw, values=dict(case.values), kind=sweep.kind,
                data=data, reference=ref, collect=sweep.collect_spec(), source=f"{sweep.source} case {case.index}",
                backend=resolve_backend(backend, who=None))


def run_alone(sweep, case, backend: Backend | str = Backend.AUTO, store: ModelStore | None = None) -> dict:
    """Run one case of ``sweep`` in this process, without Dask (what a sweep's row must equal)."""
    if store is None:
        store = ModelStore()
        specs, st = prepare_models(sweep, [case], backend)
        store.add_specs(specs)
        backend = st["backend"]
    task = make_task(sweep, case, resolve_backend(backend, who=None))
    return run_task(task, store)


def _representatives(sweep: Sweep, cases: list[Case]) -> dict[str, object]:
    """A valid spacecraft of every shape that the cases (and their references) need."""
    reps: dict[str, object] = {}
    for c in cases:
        data, ref = sweep.case_tables(c.values)
        for tables in (data, ref):
            if tables is None:
                continue
            shape = shape_of(tables)
            if shape is None or shape.key in reps:
                continue
            try:
                sc = _spacecraft_of(sweep, tables)
            except InputError:  # this case fails on its worker, with this message; another may do
                continue
            reps[shape.key] = sc
    return reps


def _prepare_slews(sweep: Sweep, cases: list[Case], backend: Backend, cache_dir) -> tuple[dict, dict]:
    """Compile the shared slew libraries once per problem shape of ``cases`` (bad cases are skipped:
    they fail on their worker, with their message)."""
    from vscmg.ocp import problem_from_dict

    from . import slew

    problems = []
    for c in cases:
        data, _ = sweep.case_tables(c.values)
        try:
            problems.append(problem_from_dict(data, f"{sweep.source} case {c.index}"))
        except InputError:
            continue
    return slew.prepare(problems, backend, cache_dir)


def _spacecraft_of(sweep: Sweep, tables: dict):
    if sweep.kind == "scenario":
        return scenario_from_dict(tables, f"{sweep.source} (model build)").spacecraft
    from . import slew

    return slew.spacecraft_of(tables, f"{sweep.source} (model build)")


def prepare_models(sweep: Sweep, cases: list[Case], backend: Backend | str = Backend.AUTO,
                   cache_dir=None) -> tuple[dict[str, modelcache.ModelSpec], dict]:
    """Build (and compile) one model per shape that ``cases`` need. Returns the specs and counts."""
    backend = resolve_backend(backend, who=None)
    t0 = time.perf_counter()
    specs = {}
    if sweep.kind == "slew":  # one shared NLP (and library) per problem shape: see .slew
        specs, st = _prepare_slews(sweep, cases, backend, cache_dir)
        return specs, {"backend": backend, **st, "prepare_s": time.perf_counter() - t0}
    made = {key: modelcache.prepare(sc, backend, cache_dir) for key, sc in _representatives(sweep, cases).items()}
    specs = {key: m.spec for key, m in made.items()}
    stats = {"backend": backend, "shapes": len(specs), "compile_calls": sum(m.compile_call for m in made.values()),
             "compiles": sum(m.compiled for m in made.values()), "prepare_s": time.perf_counter() - t0}
    return specs, stats


try:
    from distributed.diagnostics.plugin import WorkerPlugin as _WorkerPlugin
except ImportError:  # without distributed, sweeps still run alone (run_alone) but not on a cluster
    _WorkerPlugin = object


class SweepModels(_WorkerPlugin):
    """Worker plugin: hands every worker (also those that join or restart later) the sweep's models."""

    name = PLUGIN_NAME

    def __init__(self, specs: dict):
        self.specs = specs
        self.store: ModelStore | None = None  # the worker's, made in setup

    def setup(self, worker):
        cache = Path(worker.local_directory) / "vscmg-models"
        cache.mkdir(parents=True, exist_ok=True)
        for spec in self.specs.values():
            if spec.files:
                install(spec.files, cache)
        self.store = ModelStore(cache)
        self.store.add_specs(self.specs)


def worker_store() -> ModelStore:
    """The store of the Dask worker this runs on: its :class:`SweepModels` plugin's."""
    from distributed import get_worker

    return get_worker().plugins[PLUGIN_NAME].store


def run_on_worker(task: Task) -> dict:
    """:func:`run_task` on a Dask worker, with the worker's store."""
    return run_task(task, worker_store())


def worker_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


WORKER_MALLOC_ENV = {"MALLOC_MMAP_THRESHOLD_": "33554432", "MALLOC_TRIM_THRESHOLD_": "33554432"}
"""glibc malloc settings for worker processes. Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536, which
also freezes the mmap threshold at 128 KiB: every logged trajectory block (a few hundred KiB) is then
mmapped and unmapped on each call, and a case costs about 30 % more CPU, all of it in the kernel.
32 MiB for both keeps those blocks on the heap (measured: 0.092 -> 0.069 s per jitter case)."""


WORKER_BLOCKED_SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM})
"""Signals the worker processes of a LocalCluster never act on. Ctrl-C at a terminal signals the whole
foreground process group, workers included; each would print a traceback of its KeyboardInterrupt
(and a nanny restart the worker) while this process is already closing the cluster. The workers are
this process's to stop: it closes the cluster whatever stops it."""


@contextmanager
def local_cluster(workers: int | None = None, dashboard: bool = False):
    """A LocalCluster of ``workers`` single-threaded worker processes (default: one per core), closed
    when the ``with`` block ends. The workers' folders are in a temporary folder removed with it.

    Its event loop runs in a thread started with :data:`WORKER_BLOCKED_SIGNALS` blocked, so that every
    worker process it spawns (at start, or after a worker died) inherits them blocked; this process's
    main thread keeps them and turns them into KeyboardInterrupt or SIGTERM's exception as usual.
    """
    import warnings

    import dask
    from distributed import LocalCluster
    from distributed.utils import LoopRunner

    n = workers or worker_count()
    # the workers' folders (and dask's lock files) in a folder of this cluster, removed with it
    scratch = tempfile.mkdtemp(prefix="vscmg-sweep-")
    env = {f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in WORKER_MALLOC_ENV.items()}
    env["temporary-directory"] = scratch
    # multiprocessing's resource tracker, started on first use by whichever thread needs it, unblocks
    # SIGINT and SIGTERM in that thread after spawning itself: start it here, so that it is not the
    # loop's thread that starts it
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, WORKER_BLOCKED_SIGNALS)
    try:
        runner = LoopRunner()
        runner.start()  # the loop's thread inherits this thread's mask now
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
    try:
        with warnings.catch_warnings(), dask.config.set(env):  # nannies read it once, restarts included
            # without a dashboard the scheduler's HTTP endpoint moves off a busy port 8787: nothing to say
            warnings.filterwarnings("ignore", message="Port 8787 is already in use")
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, loop=runner.loop,
                                   dashboard_address=":0" if dashboard else None, silence_logs=logging.ERROR)
        with cluster:
            try:
                yield cluster
            except BaseException as exc:
                if not isinstance(exc, Exception):  # Ctrl-C, SIGTERM: stop now, not in a second or two
                    _kill_workers(cluster)
                raise
    finally:
        runner.stop()
        shutil.rmtree(scratch, ignore_errors=True)


@dataclass
class SweepOutcome:
    rows: list[dict]  # one per case of the sweep, in case order (cases not reached are missing)
    n_cases: int
    ran: int  # cases run now
    skipped: int  # cases found done in the results file or its journal
    failed: int  # rows with status "error" (all rows, not only those run now)
    wall_s: float  # seconds from first submission to last result
    stats: dict = field(default_factory=dict)
    dropped: int = 0  # rows of the old results file that are no case of this sweep

    @property
    def cases_per_s(self) -> float:
        return self.ran / self.wall_s if self.wall_s > 0 else float("nan")


def _error_row(task: Task, exc: BaseException) -> dict:
    row = {"case": task.index, "case_hash": task.case_hash, "draw": task.draw, "status": "error",
           "error": f"{type(exc).__name__}: {exc}"}
    row.update(task.values)
    return row


def _normalise(row: dict) -> dict:
    row = dict(row)
    row.setdefault("error", "")
    return row


def run_sweep(sweep: Sweep, out: str | os.PathLike | None = None, *, client=None, scheduler: str | None = None,
              workers: int | None = None, backend: Backend | str = Backend.AUTO, progress: bool | None = None,
              retry_failed: bool = False, on_row: Callable[[dict], None] | None = None,
              cache_dir=None, window: int | None = None) -> SweepOutcome:
    """Run every case of ``sweep`` not already in ``out``; write ``out`` (Parquet or CSV) at the end.

    ``client``: a distributed Client to use as is; else ``scheduler`` (an address) is connected to; else
    a LocalCluster of ``workers`` processes is started for this sweep and closed after it.
    ``on_row(row)`` is called in this process for each case as it completes.
    """
    out_path = check_results_path(str(out)) if out is not None else None
    plan = _Plan.of(sweep, out_path, retry_failed)
    results: dict[str, dict] = dict(plan.done)
    stats: dict = {"backend": resolve_backend(backend, who=None), "shapes": 0, "compile_calls": 0,
                   "compiles": 0, "workers": 0}
    t_start = time.perf_counter()
    wall = 0.0
    journal = Journal(journal_path(out_path)) if out_path is not None else None
    try:
        if plan.todo:
            specs, st = prepare_models(sweep, plan.todo, backend, cache_dir)
            stats.update(st)
            with ExitStack() as stack:
                client = _connect(stack, client, scheduler, workers)
                client.register_plugin(SweepModels(specs), name=PLUGIN_NAME)
                stats["workers"] = len(client.nthreads())
                t_run = time.perf_counter()
                submission = _Submission(sweep, plan, stats["backend"], progress, on_row,
                                         window or max(WINDOW_MIN, TASKS_PER_WORKER * max(stats["workers"], 1)))
                try:
                    _run_on(client, submission, results, journal)
                except BaseException as exc:
                    if not isinstance(exc, Exception):  # Ctrl-C, SIGTERM: closing with cases in flight
                        _quiet_shutdown()
                    raise
                wall = time.perf_counter() - t_run
    finally:
        rows = plan.rows(results)
        if out_path is not None:
            if rows or out_path.exists():
                write_results(rows, out_path, [k.text for k in sweep.keys], META_COLUMNS)
            journal.close(remove=True)
    failed = sum(1 for r in rows if r.get("status") != "ok")
    stats["total_s"] = time.perf_counter() - t_start
    return SweepOutcome(rows=rows, n_cases=len(plan.cases), ran=len(plan.todo), skipped=plan.skipped, failed=failed,
                        wall_s=wall, stats=stats, dropped=plan.dropped)


@dataclass(frozen=True)
class _Plan:
    """A sweep's cases against what its results file (and journal) already hold."""

    cases: list[Case]
    by_hash: dict[str, list[Case]]  # the cases of each hash (equal cases run once)
    done: dict[str, dict]  # hash -> the row found, for the cases not run again
    todo: list[Case]  # one case per hash still to run, in case order
    skipped: int  # cases found done
    dropped: int  # rows found that are no case of this sweep

    @classmethod
    def of(cls, sweep: Sweep, out_path: Path | None, retry_failed: bool) -> "_Plan":
        cases = sweep.cases()
        by_hash: dict[str, list[Case]] = {}
        for c in cases:
            by_hash.setdefault(c.hash, []).append(c)
        old: dict[str, dict] = {}
        if out_path is not None:
            if out_path.exists():
                for r in read_results(out_path):
                    if "case_hash" in r:
                        old[r["case_hash"]] = _normalise(r)
            for r in read_journal(journal_path(out_path)):
                old[r["case_hash"]] = _normalise(r)
        done = {h: r for h, r in old.items() if h in by_hash and (r.get("status") == "ok" or not retry_failed)}
        todo = sorted((cs[0] for h, cs in by_hash.items() if h not in done), key=lambda c: c.index)
        return cls(cases, by_hash, done, todo, sum(len(by_hash[h]) for h in done),
                   sum(1 for h in old if h not in by_hash))

    def rows(self, results: dict[str, dict]) -> list[dict]:
        """One row per case that has a result, in case order, with its own index and draw."""
        rows = []
        for c in self.cases:
            r = results.get(c.hash)
            if r is not None:
                rows.append({**r, "case": c.index, "draw": c.draw})
        return rows


@dataclass(frozen=True)
class _Submission:
    """What the submission loop needs: the cases to run and how to report them."""

    sweep: Sweep
    plan: _Plan
    backend: Backend
    progress: bool | None
    on_row: Callable[[dict], None] | None
    window: int  # cases in flight at the most


def _connect(stack: ExitStack, client, scheduler: str | None, workers: int | None):
    """``client`` as it is; else a Client of ``scheduler``, or of a LocalCluster of ``workers`` started
    for this sweep (both closed with ``stack``)."""
    if client is not None:
        return client
    from distributed import Client

    if scheduler:
        return stack.enter_context(Client(scheduler))
    return stack.enter_context(Client(stack.enter_context(local_cluster(workers))))


def _kill_workers(cluster) -> None:
    """SIGKILL a LocalCluster's worker processes (closing it then takes 0.05 s instead of 1.2-2.2 s of
    asking each worker to finish and close). Nothing is lost: every finished case is in this process
    (and its journal), and a case in flight is run again on resume."""
    _quiet_shutdown()
    for nanny in list(getattr(cluster, "workers", {}).values()):
        pid = getattr(getattr(nanny, "process", None), "pid", None)
        if pid:
            try:
                os.kill(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass


def _quiet_shutdown() -> None:
    """Silence distributed's loggers: a sweep stopped with cases in flight closes its client and then
    its cluster, whose scheduler logs (as CRITICAL, with a traceback) every message it can no longer
    send to the client that went away. The command line has said why it stops, in one line."""
    logging.getLogger("distributed").setLevel(logging.CRITICAL + 1)


def _progress_bar(total: int, initial: int, enabled: bool | None):
    from tqdm import tqdm

    if enabled is None:
        enabled = sys.stderr.isatty()
    return tqdm(total=total, initial=initial, unit="case", disable=not enabled, file=sys.stderr, leave=True,
                dynamic_ncols=True)


def _run_on(client, sub: _Submission, results: dict, journal: Journal | None) -> None:
    """Submit ``sub``'s cases, at most ``sub.window`` in flight, recording each result as it comes."""
    from distributed import as_completed

    tasks = iter(sub.plan.todo)
    pending: dict = {}  # future -> task
    ac = as_completed()

    def submit_next() -> bool:
        c = next(tasks, None)
        if c is None:
            return False
        task = make_task(sub.sweep, c, sub.backend)
        fut = client.submit(run_on_worker, task, key=f"vscmg-case-{c.hash}", pure=False, retries=0)
        pending[fut] = task
        ac.add(fut)
        return True

    for _ in range(sub.window):
        if not submit_next():
            break
    errors = sum(1 for r in results.values() if r.get("status") != "ok")
    with _progress_bar(len(sub.plan.cases), sub.plan.skipped, sub.progress) as bar:
        for fut in ac:
            task = pending.pop(fut)
            if fut.status == "cancelled":
                raise RuntimeError(f"case {task.index}: its task was cancelled (the scheduler went away?)")
            # A finished case's result can be lost before it is read (its worker killed while holding
            # it): the future is then pending again and the scheduler recomputes it. result() waits for
            # that; only a task that itself failed (KilledWorker: it killed too many workers) raises.
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 - the scheduler's verdict on the task, recorded
                row = _error_row(task, exc)
            fut.release()
            if task.case_hash not in results or results[task.case_hash].get("status") != "ok":
                results[task.case_hash] = row
                if journal is not None:
                    journal.append(row)
            if row.get("status") != "ok":
                errors += 1
            bar.update(len(sub.plan.by_hash[task.case_hash]))
            if errors:
                bar.set_postfix(errors=errors, refresh=False)
            if sub.on_row is not None:
                sub.on_row(row)
            submit_next()
