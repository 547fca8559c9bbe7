"""Simulate a scenario end to end: build the model, choose the backend, integrate, log."""

from __future__ import annotations

import contextlib
import time
from typing import Callable

import numpy as np

from vscmg.codegen import Backend, compile_model, resolve_backend
from vscmg.model.build import Model, build_model, model_initial_state
from vscmg.model.params import ParamMode, Scenario, initial_command

from .simulator import Block, SimResult, Simulator, check_figures, energy_dict, progress_bar
from .stream import TrajectoryFile


def prepare_model(scenario: Scenario, backend: Backend = Backend.AUTO,
                  param_mode: ParamMode = ParamMode.BAKED,
                  notice: Callable[[str], None] | None = None) -> tuple[Model, Backend]:
    """The scenario's model on the chosen backend (compiled builds are cached; ``notice(message)`` is
    called before a compile, never on a cache hit)."""
    model = build_model(scenario.spacecraft, param_mode)
    backend = resolve_backend(backend)
    if backend is Backend.COMPILED:
        model = compile_model(model, jacobians=False, notice=notice)  # the simulator never calls the Jacobians
    return model, backend


def simulate(scenario: Scenario, backend: Backend = Backend.AUTO, log_every: int = 1,
             progress: bool | None = None, model: Model | None = None, out: str | None = None,
             keep: int | None = None, notice: Callable[[str], None] | None = None) -> SimResult:
    """Run ``scenario`` with its integrator settings and constant commands.

    ``out``: stream the logged trajectory to this .csv or .npz file block by block (moved into place
    only when the run completes). ``keep``: hold at most about this many evenly spaced samples in the
    result (the first and the last always; None: every sample), so that memory stays bounded by one
    block plus ``keep`` samples whatever the duration; the energy figures are then evaluated at the kept
    samples only, after the run (inside ``wall_s``), unless ``out`` needs them at every sample. Raises
    :class:`NonFiniteState` at a step whose state is not finite (``out`` is then not written). A scenario with a ``[control]`` table is flown
    closed loop (:mod:`vscmg.sim.closed_loop`; ``keep`` does not apply: it logs once per FSW period).
    ``notice(message)`` is called before C is compiled (never when the cache has it). ``model`` given:
    it is used as it is (its backend is the one it runs on); else the one decision of the backend is
    made here (:func:`prepare_model`).
    """
    backend = check_simulate_args(scenario, backend, log_every, model, out, keep)
    if scenario.control is not None:
        from .closed_loop import simulate_closed_loop

        return simulate_closed_loop(scenario, backend, log_every, progress, model, out=out, notice=notice)
    if model is None:
        model, backend = prepare_model(scenario, backend, notice=notice)
    else:
        backend = Backend.COMPILED if model.runner is not None else Backend.CASADI
    sc = scenario.spacecraft
    x0 = model_initial_state(model, sc)
    u = initial_command(sc)
    n_steps, dt = scenario.integrator.steps, scenario.integrator.dt
    sim = Simulator(model, log_every=log_every)
    n_logged = 1 + n_steps // log_every + (1 if n_steps % log_every else 0)
    stride = 1 if keep is None else max(1, -(-n_logged // max(keep, 2)))
    kept: list[Block] = []
    seen = 0
    # the energy figures only where something keeps them: at every sample for a trajectory file, else
    # at the kept samples, evaluated once at the end (2 of 100001 for the command line's summary)
    every_sample = out is not None or stride == 1
    with contextlib.ExitStack() as stack:
        bar = stack.enter_context(progress_bar(n_steps, progress))
        sink = stack.enter_context(TrajectoryFile(out, model.layout, n_logged)) if out is not None else None
        last = None
        for blk in sim.blocks(x0, u, dt, n_steps, progress=bar.update, energy=every_sample):
            if sink is not None:
                sink.write(blk)
            idx = np.arange(seen, seen + len(blk.t))
            pick = idx % stride == 0
            if pick.any():
                kept.append(_pick(blk, pick))
            last = _pick(blk, slice(-1, None)) if len(blk.t) else last
            seen += len(blk.t)
        if last is not None and (seen - 1) % stride != 0:
            kept.append(last)
        if sink is not None:
            sink.commit()
    X = np.vstack([b.x for b in kept])
    wall_s = sim.wall_s
    if every_sample:
        E = np.vstack([b.E for b in kept])
    else:
        t0 = time.perf_counter()
        E = sim.energy(X)
        wall_s += time.perf_counter() - t0
        check_figures(E, np.concatenate([b.t for b in kept]), dt)
    res = SimResult(model.layout, np.concatenate([b.t for b in kept]), X, energy_dict(E), n_steps, dt, wall_s)
    res.backend = backend
    res.meta["scenario"] = scenario.source
    res.meta["samples_logged"] = seen
    return res


def check_simulate_args(scenario, backend, log_every, model, out, keep) -> Backend:
    """simulate's arguments checked before any work: a TypeError naming a wrong kind, an InputError a
    bad value. Returns the backend as a Backend."""
    import os

    from vscmg.model.validate import integer, member, wrong_type

    from vscmg.model.params import Spacecraft

    if not isinstance(scenario, Scenario):
        hint = ("give the Scenario it belongs to (load_scenario(path))" if isinstance(scenario, Spacecraft)
                else None)
        raise wrong_type("simulate", "scenario", "a Scenario", scenario, loader="load_scenario(path)", hint=hint)
    if scenario.mpc is not None:
        raise ValueError(f"simulate: {scenario.source} is flown by its [mpc] table: use vscmg.mpc.simulate_mpc "
                         "(or vscmg simulate on the command line)")
    backend = member("simulate", "backend", Backend, backend)
    integer("simulate", "log_every", log_every, 1)
    if keep is not None:
        integer("simulate", "keep", keep, 1)
    if model is not None and not isinstance(model, Model):
        raise wrong_type("simulate", "model", "a Model (vscmg.model.build.build_model) or None", model)
    if out is not None and not isinstance(out, (str, os.PathLike)):
        raise wrong_type("simulate", "out", "a file name (str or os.PathLike) or None", out)
    return backend


def _pick(blk: Block, which) -> Block:
    """The samples ``which`` (a mask or a slice) of a block, energy figures included when it has them."""
    return Block(blk.t[which], blk.x[which], None if blk.E is None else blk.E[which])
