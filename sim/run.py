"""Simulate a scenario end to end: build the model, choose the backend, integrate, log."""

from __future__ import annotations

import enum
import sys

from vscmg.model.build import Model, build_model, model_initial_state
from vscmg.model.params import ParamMode, Scenario, initial_command

from .simulator import SimResult, Simulator, progress_bar


class Backend(enum.Enum):
    """Where the model's Functions run."""

    AUTO = "auto"  # compiled C when a C compiler is found, the CasADi VM otherwise
    COMPILED = "compiled"  # generated C, compiled and loaded with casadi.external
    CASADI = "casadi"  # the CasADi virtual machine on the symbolic Functions


def resolve_backend(backend: Backend, notice=sys.stderr) -> Backend:
    if backend is not Backend.AUTO:
        return backend
    from vscmg.codegen import compiler_available

    if compiler_available():
        return Backend.COMPILED
    if notice is not None:
        print("vscmg: no C compiler found; running the model in the CasADi virtual machine", file=notice)
    return Backend.CASADI


def prepare_model(scenario: Scenario, backend: Backend = Backend.AUTO,
                  param_mode: ParamMode = ParamMode.BAKED) -> tuple[Model, Backend]:
    """The scenario's model on the chosen backend (compiled builds are cached)."""
    model = build_model(scenario.spacecraft, param_mode)
    backend = resolve_backend(backend)
    if backend is Backend.COMPILED:
        from vscmg.codegen import compile_model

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
    res.backend = backend.value
    res.meta["scenario"] = scenario.source
    return res
