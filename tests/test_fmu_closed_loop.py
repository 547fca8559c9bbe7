"""The closed-loop FMU of a [control] scenario: Co-Simulation only, the FSW chain flown inside at its
period, the target attitude sigma_RN as input, the chain's commands and what it computed as outputs. Its
final state is Basilisk's (to the project's 1e-9) and `vscmg simulate`'s bit for bit; so is the state at
every FSW period, with the chain's commands, whatever the communication step (a whole number of RK4
steps), in each schedule and sampling; a changed target flies the scenario with that target, bit for
bit."""

from __future__ import annotations

import dataclasses
import zipfile

import numpy as np
import pytest

from vscmg.codegen import compiler_available
from vscmg.codegen.fmu import build_fmu
from vscmg.model.control_table import Sampling, Schedule
from vscmg.model.layout import Layout
from vscmg.model.scenario import load_scenario
from vscmg.sim import Backend, simulate

from fmu_support import GROUPS, ROOT, Instance, basilisk_final, element_names, relative_errors

fmpy = pytest.importorskip("fmpy", reason="fmpy is in the test extra: pip install -e .[test]")
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler")

CONTROL = ROOT / "examples" / "control"
BASILISK_TOL = 1e-9  # the project's tolerance against Basilisk (the same chain and RK4: ~1e-12 measured)


def _short(sc, duration: float = 2.0, **control):
    sc = dataclasses.replace(sc, integrator=dataclasses.replace(sc.integrator, duration=duration))
    return dataclasses.replace(sc, control=dataclasses.replace(sc.control, **control)) if control else sc


def _extract(fmu, folder):
    zipfile.ZipFile(fmu.path).extractall(folder)
    return folder


def _command_names(n: int) -> list[str]:
    return [f"u_g[{i + 1}]" for i in range(n)] + [f"u_s[{i + 1}]" for i in range(n)]


@pytest.mark.parametrize("case", ["pyramid_slew60", "seed3_slew30"])
def test_the_closed_loop_fmu_is_basilisk_and_vscmg_simulate(tmp_path, case):
    """fmpy flies the whole scenario at the FSW period: Basilisk's final state to 1e-9, `vscmg simulate`'s
    bit for bit (the same generated chain and RK4 loop, called in the same order)."""
    sc = load_scenario(CONTROL / f"{case}.toml")
    fmu = build_fmu(sc, tmp_path / f"{case}.fmu", case)
    assert validate_fmu(str(fmu.path)) == []
    md = fmpy.read_model_description(str(fmu.path))
    assert md.modelExchange is None and md.coSimulation is not None
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    assert inputs == {"sigma_RN[1]", "sigma_RN[2]", "sigma_RN[3]"}
    lay = Layout(sc.spacecraft.shape)
    dt, steps = sc.integrator.dt, sc.integrator.steps
    outs = [k for g in GROUPS for k in element_names(lay, g)]
    res = fmpy.simulate_fmu(str(fmu.path), stop_time=steps * dt, output_interval=sc.control.fsw_dt, output=outs)
    final = {g: np.array([res[k][-1] for k in element_names(lay, g)]) for g in GROUPS}
    errors = relative_errors(final, basilisk_final(CONTROL / f"{case}.bsk.json"))
    assert max(errors.values()) < BASILISK_TOL, errors
    ref = simulate(sc, Backend.COMPILED, progress=False)
    for g in GROUPS:
        assert np.array_equal(final[g], ref.state(g)), g


@pytest.mark.parametrize("schedule,sampling", [(Schedule.DYN_FIRST, Sampling.BASILISK),
                                               (Schedule.FSW_FIRST, Sampling.SYNCHRONOUS)])
def test_every_fsw_period_is_the_simulators_with_its_commands(tmp_path, schedule, sampling):
    """Stepping from one of the simulator's logged samples to the next (every FSW period; with
    schedule = "fsw_first" the samples are one RK4 step before each call, as the FSW sees them): after
    each step the state is the simulator's and the outputs are the commands of the chain's last call, bit
    for bit; by 7 RK4 steps (not a divisor of the period's 10), the same at every 70."""
    sc = _short(load_scenario(CONTROL / "pyramid_slew60.toml"), schedule=schedule, sampling=sampling)
    ref = simulate(sc, Backend.COMPILED, progress=False)
    fmu = build_fmu(sc, tmp_path / "cl.fmu", "cl")
    unzipped = _extract(fmu, tmp_path / "cl")
    dt = sc.integrator.dt
    m = sc.control.steps_per_fsw
    step_of = np.rint(ref.t / dt).astype(int)  # the RK4 step of each logged sample
    assert np.allclose(step_of * dt, ref.t, rtol=1e-12, atol=1e-15)
    names = _command_names(sc.spacecraft.n)
    a = Instance(unzipped)
    try:
        a.start()
        assert np.array_equal(a.x(), ref.x[0]) and np.array_equal(a.get(names), ref.fsw["u"][0])
        for k in range(len(ref.t) - 1):
            a.fmu.doStep(currentCommunicationPoint=step_of[k] * dt,
                         communicationStepSize=(step_of[k + 1] - step_of[k]) * dt)
            assert np.array_equal(a.x(), ref.x[k + 1]), k
            if k + 1 < len(ref.fsw["u"]):
                assert np.array_equal(a.get(names), ref.fsw["u"][k + 1]), k
                assert np.array_equal(a.get(["delta"]), np.ravel(ref.fsw["delta"][k + 1])), k
    finally:
        a.close()
    assert m == 10  # (7 RK4 steps do not divide the period)
    o = int(step_of[1] % m)  # the samples' offset in the period: 0, or m - 1 with fsw_first
    b = Instance(unzipped)
    try:
        b.start()
        if o:
            b.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=o * dt)
        checked = 0
        for k in range((sc.integrator.steps - o) // 70):
            for j in range(10):
                b.fmu.doStep(currentCommunicationPoint=(o + 70 * k + 7 * j) * dt, communicationStepSize=7 * dt)
            row = int(np.searchsorted(step_of, o + 70 * (k + 1)))
            assert step_of[row] == o + 70 * (k + 1)
            assert np.array_equal(b.x(), ref.x[row]), k
            checked += 1
        assert checked >= 28
    finally:
        b.close()


def test_the_target_attitude_is_an_input(tmp_path):
    """Setting sigma_RN on the FMU flies the scenario whose [control] table has that target (`vscmg
    simulate`, itself held to Basilisk's), bit for bit; the step must be a whole number of RK4 steps;
    after fmi2Reset it flies the file's target again."""
    sc = _short(load_scenario(CONTROL / "pyramid_slew60.toml"))  # (the FMU of the test above: built once)
    target = (0.1, -0.05, 0.02)
    ref = simulate(_short(sc, sigma_RN=target), Backend.COMPILED, progress=False)
    base = simulate(sc, Backend.COMPILED, progress=False)
    fmu = build_fmu(sc, tmp_path / "cl.fmu", "cl")
    unzipped = _extract(fmu, tmp_path / "cl")
    lay = Layout(sc.spacecraft.shape)
    a = Instance(unzipped)
    try:
        a.start(values={f"sigma_RN[{j + 1}]": target[j] for j in range(3)})
        a.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=sc.integrator.steps * sc.integrator.dt)
        got = {g: a.group(lay, g) for g in GROUPS}
        with pytest.raises(FMICallException):
            a.fmu.doStep(currentCommunicationPoint=2.0, communicationStepSize=0.5 * sc.integrator.dt)
        a.fmu.reset()  # back to the start values: the file's target, a zero integral, the first call again
        a.start()
        a.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=sc.integrator.steps * sc.integrator.dt)
        again = {g: a.group(lay, g) for g in GROUPS}
    finally:
        a.close()
    for g in GROUPS:
        assert np.array_equal(again[g], base.state(g)), g
    for g in GROUPS:  # the same generated chain: the target is an input here, a constant there
        assert np.array_equal(got[g], ref.state(g)), g
    assert max(relative_errors({g: base.state(g) for g in GROUPS}, {g: ref.state(g) for g in GROUPS}).values()) > 1e-3


def test_the_commands_are_known_in_initialisation_mode(tmp_path):
    """Between fmi2EnterInitializationMode and fmi2ExitInitializationMode the outputs are the chain's
    first call on the state and target set so far (a master reads them before the first step): the
    simulator's first call, for the scenario's target and for another one set in that mode."""
    sc = _short(load_scenario(CONTROL / "pyramid_slew60.toml"))
    target = (-0.2, 0.1, 0.3)
    refs = [simulate(s, Backend.COMPILED, progress=False) for s in (sc, _short(sc, sigma_RN=target))]
    fmu = build_fmu(sc, tmp_path / "cl.fmu", "cl")
    a = Instance(_extract(fmu, tmp_path / "cl"))
    names = _command_names(sc.spacecraft.n) + ["delta", "sigma_BR[1]", "sigma_BR[2]", "sigma_BR[3]"]

    def first(ref):
        return np.concatenate([ref.fsw["u"][0], np.ravel(ref.fsw["delta"][0]), ref.fsw["sigma_BR"][0]])
    try:
        a.fmu.setupExperiment(startTime=0.0)
        a.fmu.enterInitializationMode()
        assert np.array_equal(a.get(names), first(refs[0]))
        a.set({f"sigma_RN[{j + 1}]": target[j] for j in range(3)})
        assert np.array_equal(a.get(names), first(refs[1]))
        a.fmu.exitInitializationMode()
        assert np.array_equal(a.get(names), first(refs[1]))
    finally:
        a.close()

