"""Running one case: the same code on a Dask worker and alone in the caller's process.

A case never builds or compiles its own model. Models are kept per process in a :class:`ModelStore`,
one per model shape: the parameter-vector build (``ParamMode.VECTOR``), compiled once per shape by the
client (:mod:`vscmg.sweep.engine`), whose library files reach each worker once (a worker plugin writes
them into the worker's cache folder) and are loaded there once. Each case then only packs its parameter
vector and integrates.
"""

from __future__ import annotations

import os
import socket
import threading
import time
import traceback
from dataclasses import dataclass, replace
from pathlib import Path

from vscmg.codegen import Backend
from vscmg.model.build import Model, model_initial_state
from vscmg.model.params import Scenario, Shape, initial_command, pack
from vscmg.model.scenario import scenario_from_dict
from vscmg.model.validate import InputError
from vscmg.sim.budget import check_logged
from vscmg.sim.simulator import SimResult, Simulator

from . import figures as fig
from .slew import SlewFailed
from . import modelcache

META_COLUMNS = ("wall_s", "cpu_s", "worker", "slew.solve_s", "slew.construction_s", "slew.compile_s")
"""Columns that say where and how fast a case ran: not part of its result."""


@dataclass(frozen=True)
class Task:
    """Everything a worker needs to run one case (small: tables, not models)."""

    index: int
    case_hash: str
    draw: int | None
    values: dict
    kind: str  # scenario | slew
    data: dict
    reference: dict | None
    collect: dict
    source: str  # names the case in error messages
    backend: Backend = Backend.CASADI  # compiled | casadi: which model the case must run on


class ModelStore:
    """Per-process models, one per (shape, backend); loaded on first use, then reused by every case."""

    def __init__(self, cache_dir: str | os.PathLike | None = None):
        self.cache_dir = cache_dir
        self.specs: dict[str, modelcache.ModelSpec] = {}  # shape key -> what the client built
        self._models: dict[tuple[str, str], Model] = {}  # (shape key, backend) -> model
        self._sims: dict[tuple[str, str, int], tuple[Simulator, threading.Lock]] = {}
        self._slew_methods: dict = {}  # backend -> the process's vscmg.ocp.MultipleShooting
        self._scales: dict[str, object] = {}  # shape key -> its energy_scale_function
        self._lock = threading.Lock()
        self.solve_lock = threading.Lock()
        """One slew solve at a time per store (IPOPT instances are shared per NLP)."""
        self.loads = 0  # models built or loaded in this process (for the benchmark's count)

    def add_specs(self, specs: dict[str, "modelcache.ModelSpec"], cache_dir=None) -> None:
        with self._lock:
            if cache_dir is not None:
                self.cache_dir = cache_dir
            for k, s in specs.items():
                if k not in self.specs or self.specs[k].hash != s.hash:
                    self.specs[k] = s
                    for mk in [mk for mk in self._models if mk[0] == k]:
                        del self._models[mk]
                    for sk in [sk for sk in self._sims if sk[0] == k]:
                        del self._sims[sk]

    def model(self, scenario_sc, backend: Backend = Backend.CASADI) -> Model:
        """The shape's model (parameter vector build), with ``p`` set to this spacecraft's numbers."""
        shape: Shape = scenario_sc.shape
        key = (shape.key, backend)
        with self._lock:
            m = self._models.get(key)
            if m is None:
                spec = self.specs.get(shape.key)
                if spec is not None and spec.backend != backend:
                    spec = None
                if backend is Backend.COMPILED and spec is None:
                    raise RuntimeError(f"no compiled model of shape {shape.key} was shipped to this process")
                m = modelcache.load_model(scenario_sc, spec, self.cache_dir)
                self._models[key] = m
                self.loads += 1
        return replace(m, p=pack(scenario_sc))

    def drift_scales(self, sc, res: SimResult) -> dict[str, float]:
        """The case's drift scales (:func:`vscmg.sim.conserved.drift_scales`), the shape's Function built once."""
        from vscmg.model.build import energy_scale_function
        from vscmg.sim.conserved import drift_scales

        with self._lock:
            f = self._scales.get(sc.shape.key)
            if f is None:
                f = self._scales[sc.shape.key] = energy_scale_function(sc.shape)
        return drift_scales(sc, res, f)

    def simulator(self, model: Model, backend: Backend, log_every: int) -> tuple[Simulator, threading.Lock]:
        """A Simulator per (shape, backend, log_every): its mapaccum blocks are built once and reused."""
        k = (model.shape.key, backend, log_every)
        with self._lock:
            if k not in self._sims:
                self._sims[k] = (Simulator(self._models[k[:2]], log_every=log_every), threading.Lock())
            return self._sims[k]

    def simulate(self, scenario: Scenario, log_every: int, backend: Backend = Backend.CASADI) -> SimResult:
        model = self.model(scenario.spacecraft, backend)
        sim, lock = self.simulator(model, backend, log_every)
        sc = scenario.spacecraft
        x0 = model_initial_state(model, sc)
        u = initial_command(sc)
        with lock:  # the Simulator holds the model whose p it passes: one case at a time
            sim.model = model
            return sim.run(x0, u, scenario.integrator.dt, scenario.integrator.steps)


    def slew_method(self, backend: Backend, make):
        """The store's slew method for ``backend``, made by ``make(backend, cache_dir)`` on first use."""
        with self._lock:
            if backend not in self._slew_methods:
                self._slew_methods[backend] = make(backend, self.cache_dir)
            return self._slew_methods[backend]


def _scenario(data: dict, source: str) -> Scenario:
    return scenario_from_dict(data, source)


def scenario_figures(task: Task, store: ModelStore) -> dict:
    collect = task.collect
    log_every = collect["log_every"]
    scn = _scenario(task.data, task.source)
    check_logged(scn, log_every, copies=2 if task.reference is not None else 1)  # before the run, not OOM
    res = store.simulate(scn, log_every, task.backend)
    out: dict = {}
    if "final_state" in collect["figures"]:
        out.update(fig.final_state(res))
    if "drift" in collect["figures"]:
        out.update(fig.drift(res, store.drift_scales(scn.spacecraft, res)))
    if task.reference is not None:
        ref_scn = _scenario(task.reference, f"{task.source} (reference)")
        ref = store.simulate(ref_scn, log_every, task.backend)
        if "jitter" in collect["figures"]:
            out.update(fig.jitter(res, ref, collect["spectrum_bins"], collect["spectrum_max_hz"]))
    return out


def slew_figures(task: Task, store: ModelStore) -> dict:
    from . import slew

    return slew.slew_figures(task, store)


def run_task(task: Task, store: ModelStore) -> dict:
    """One case's row, its models from ``store``. Never raises: a failing case comes back with
    ``status = "error"`` and its error."""
    t0, c0 = time.perf_counter(), time.process_time()
    row = {"case": task.index, "case_hash": task.case_hash, "draw": task.draw, "status": "ok", "error": ""}
    row.update(task.values)
    try:
        figs = scenario_figures(task, store) if task.kind == "scenario" else slew_figures(task, store)
        row.update(figs)
    except InputError as exc:
        row["status"], row["error"] = "error", f"InputError: {exc}"
    except SlewFailed as exc:  # IPOPT did not solve it: the last iterate's figures, and why
        row.update(exc.figures)
        row["status"], row["error"] = "error", str(exc)
    except Exception as exc:  # noqa: BLE001 - a case's failure is data, not a crash of the sweep
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
        row["status"], row["error"] = "error", f"{type(exc).__name__}: {exc}{where}"
    row["wall_s"] = time.perf_counter() - t0
    row["cpu_s"] = time.process_time() - c0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row

