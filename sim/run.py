"""Simulate a scenario end to end: build the model, choose the backend, integrate, log."""

from __future__ import annotations

from vscmg.codegen import Backend, compile_model, resolve_backend
from vscmg.model.build import Model, build_model, model_initial_state
from vscmg.model.params import ParamMode, Scenario, initial_command

from .simulator import SimResult, Simulator, progress_bar


def prepare_model(scenario: Scenario, backend: Backend = Backend.AUTO,
                  param_mode: ParamMode = ParamMode.BAKED) -> tuple[Model, Backend]:
    """The scenario's model on the chosen backend (compiled builds are cached)."""
    model = build_model(scenario.spacecraft, param_mode)
    backend = resolve_backend(backend)
    if backend is Backend.COMPILED:
        model = compile_model(model, jacobians=False)  # the simulator never calls the Jacobians
    return model, backend


def simulate(scenario: Scenario, backend: Backend = Backend.AUTO, log_every: int = 1,
             progress: bool | None = None, model: Model | None = None) -> SimResult:
    """Run ``scenario`` with its integrator settings and constant commands."""
    if model is None:
        model, backend = prepare_model(scenario, backend)
    sc = scenario.spacecraft
    x0 = model_initial_state(model, sc)
    u = initial_command(sc)
    steps, dt = scenario.integrator.steps, scenario.integrator.dt
    sim = Simulator(model, log_every=log_every)
    with progress_bar(steps, progress) as bar:
        res = sim.run(x0, u, dt, steps, progress=bar.update)
    res.backend = Backend(backend).value
    res.meta["scenario"] = scenario.source
    return res
