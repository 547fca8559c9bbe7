"""The spacecraft's parameters of a `--params vector` FMU are variables, settable before initialisation
only: changing one (the hub's inertia, a wheel's inertia, the hub's mass) gives what the simulator gives
for the spacecraft with that parameter, bit for bit in Co-Simulation and to the solver's tolerance in
Model Exchange (a mass from the same start state: it moves the centre of mass the file places); a baked
FMU has none. The vector FMU meets Basilisk at 1e-9, and a hub inertia wrong by 1e-6 misses it."""

from __future__ import annotations

import dataclasses
import zipfile

import numpy as np
import pytest

from vscmg.codegen import compile_model, compiler_available
from vscmg.codegen.fmu import build_fmu, fmi_name
from vscmg.model.build import build_model
from vscmg.model.layout import Layout
from vscmg.model.params import ParamMode, initial_command, pack, param_names
from vscmg.model.scenario import load_scenario
from vscmg.sim import simulate
from vscmg.sim.simulator import Simulator

from conftest import scenario_path
from fmu_support import GROUPS, Instance, element_names, relative_errors

fmpy = pytest.importorskip("fmpy", reason="fmpy is in the test extra: pip install -e .[test]")
from fmpy.fmi1 import FMICallException  # noqa: E402

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler")

ME_RTOL = 1e-10
ME_TOL = 1e-6  # CVode at rtol 1e-10 against the simulator's RK4 of dt: the RK4 truncation error (test_fmu.py)
CS_TOL = 1e-9  # test_fmu.py's tolerance of Co-Simulation against Basilisk


def _hub(sc, **kw):
    return dataclasses.replace(sc, spacecraft=dataclasses.replace(sc.spacecraft,
                                                                  hub=dataclasses.replace(sc.spacecraft.hub, **kw)))


def _device(sc, i, **kw):
    devs = list(sc.spacecraft.vscmgs)
    devs[i] = dataclasses.replace(devs[i], **kw)
    return dataclasses.replace(sc, spacecraft=dataclasses.replace(sc.spacecraft, vscmgs=tuple(devs)))


def _changes(sc):
    """name -> (the changed scenario, the FMU's parameter values that make it)."""
    hub = sc.spacecraft.hub
    I = np.array(hub.IHubPntBc_B) + np.diag([40.0, -30.0, 25.0])
    IW1 = sc.spacecraft.vscmgs[1].IW1 * 1.3
    return {
        "hub.mHub": (_hub(sc, mHub=hub.mHub * 0.8), {"hub.mHub": hub.mHub * 0.8}),
        "hub.IHubPntBc_B": (_hub(sc, IHubPntBc_B=tuple(map(tuple, I))),
                            {f"hub.IHubPntBc_B[{k}]": I.ravel()[k - 1] for k in (1, 5, 9)}),
        "vscmg[2].IW1": (_device(sc, 1, IW1=IW1), {"vscmg[2].IW1": IW1}),
    }


@pytest.fixture(scope="module")
def vector_fmu(tmp_path_factory):
    sc = load_scenario(scenario_path("jitter_simple"))
    d = tmp_path_factory.mktemp("vector")
    fmu = build_fmu(sc, d / "vec.fmu", "vec", ParamMode.VECTOR)
    zipfile.ZipFile(fmu.path).extractall(d / "x")
    sim_model = compile_model(build_model(sc.spacecraft, ParamMode.VECTOR))
    return sc, fmu, d / "x", sim_model


def _simulated(sim_model, scenario):
    """The simulator's run of ``scenario`` on the compiled vector model with that spacecraft's p."""
    return simulate(scenario, model=dataclasses.replace(sim_model, p=pack(scenario.spacecraft)), progress=False)


def test_the_parameters_are_the_spacecrafts_named_and_with_their_values(vector_fmu):
    sc, fmu, unzipped, _ = vector_fmu
    md = fmpy.read_model_description(str(unzipped))
    params = [v for v in md.modelVariables if v.causality == "parameter" and v.name != "dt"]
    assert [v.name for v in params] == [fmi_name(n) for n in param_names(sc.spacecraft.shape)]
    assert [float(v.start) for v in params] == pack(sc.spacecraft).tolist()
    assert {v.variability for v in params} == {"fixed"}
    by = {v.name: v for v in params}
    assert by["hub.mHub"].unit == "kg" and by["vscmg[2].IW1"].unit == "kg m^2"


def _fmu_final(unzipped, sc, values):
    a = Instance(unzipped)
    try:
        a.start(values=values)
        a.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=sc.integrator.steps * sc.integrator.dt)
        return a.x()
    finally:
        a.close()


@pytest.mark.parametrize("which", ["hub.IHubPntBc_B", "vscmg[2].IW1"])
def test_a_changed_parameter_is_the_simulator_of_that_spacecraft_bit_for_bit(vector_fmu, which):
    sc, _, unzipped, sim_model = vector_fmu
    changed, values = _changes(sc)[which]
    ref, base = _simulated(sim_model, changed), _simulated(sim_model, sc)
    assert not np.array_equal(ref.x[-1], base.x[-1])  # the parameter matters to this scenario
    assert np.array_equal(ref.x[0], base.x[0])  # (and leaves the centre of mass, hence x0, where it was)
    assert np.array_equal(_fmu_final(unzipped, sc, values), ref.x[-1])


def test_a_changed_mass_keeps_the_fmus_start_state_unless_it_is_set(vector_fmu):
    """A mass moves the centre of mass C, from which a scenario file places the hub point B (r_BN_N =
    r_CN_NInit - [NB] c_B, docs/scenarios.md): the simulator of the changed file starts B elsewhere. The
    FMU's states are B's, with the file's x0 as start values: a changed mass alone flies the changed
    spacecraft from that x0 (the simulator from the same x0, bit for bit); with r_BN_N and v_BN_N set
    to the changed file's x0 it is the simulator of the changed file, bit for bit."""
    sc, _, unzipped, sim_model = vector_fmu
    changed, values = _changes(sc)["hub.mHub"]
    lay = Layout(sc.spacecraft.shape)
    m = dataclasses.replace(sim_model, p=pack(changed.spacecraft))
    ref = _simulated(sim_model, changed)
    x0_file = ref.x[0]
    x0_fmu = _simulated(sim_model, sc).x[0]
    assert not np.array_equal(x0_file[lay.r_BN_N], x0_fmu[lay.r_BN_N])
    same_start = Simulator(m, log_every=sc.integrator.steps).run(x0_fmu, initial_command(sc.spacecraft),
                                                                sc.integrator.dt, sc.integrator.steps)
    assert np.array_equal(_fmu_final(unzipped, sc, values), same_start.x[-1])
    names = {fmi_name(n): k for k, n in enumerate(lay.state_names())}
    moved = {n: x0_file[k] for n, k in names.items() if n.startswith(("r_BN_N", "v_BN_N"))}
    assert np.array_equal(_fmu_final(unzipped, sc, {**values, **moved}), ref.x[-1])


def test_model_exchange_with_a_changed_parameter_is_the_simulator_to_the_solvers_tolerance(vector_fmu):
    sc, fmu, _, sim_model = vector_fmu
    changed, values = _changes(sc)["vscmg[2].IW1"]
    ref, base = _simulated(sim_model, changed), _simulated(sim_model, sc)
    lay = Layout(sc.spacecraft.shape)
    T = sc.integrator.steps * sc.integrator.dt
    outs = [k for g in GROUPS for k in element_names(lay, g)]
    res = fmpy.simulate_fmu(str(fmu.path), fmi_type="ModelExchange", stop_time=T, relative_tolerance=ME_RTOL,
                            output_interval=T / 200, output=outs, start_values=values)
    got = {g: np.array([res[k][-1] for k in element_names(lay, g)]) for g in GROUPS}
    errors = relative_errors(got, {g: ref.state(g) for g in GROUPS})
    assert max(errors.values()) < ME_TOL, errors
    moved = relative_errors({g: base.state(g) for g in GROUPS}, {g: ref.state(g) for g in GROUPS})
    assert max(moved.values()) > 100 * ME_TOL  # the change is far larger than the tolerance


def test_parameters_cannot_change_after_initialisation(vector_fmu):
    sc, _, unzipped, _ = vector_fmu
    a = Instance(unzipped)
    try:
        a.start()
        with pytest.raises(FMICallException):
            a.set({"hub.mHub": 700.0})
    finally:
        a.close()
    b = Instance(unzipped)
    try:  # a non-finite parameter is refused when it is set
        with pytest.raises(FMICallException):
            b.set({"vscmg[1].massW": float("inf")})
    finally:
        b.close()


def test_a_baked_fmu_has_no_parameters_but_its_step(tmp_path):
    sc = load_scenario(scenario_path("jitter_simple"))
    fmu = build_fmu(sc, tmp_path / "baked.fmu", "baked")
    md = fmpy.read_model_description(str(fmu.path))
    assert [v.name for v in md.modelVariables if v.causality == "parameter"] == ["dt"]


def test_the_comparison_with_basilisk_fails_on_a_slightly_wrong_spacecraft(vector_fmu):
    """test_fmu.py holds Co-Simulation to Basilisk at 1e-9: a hub inertia wrong by 1e-6 of itself misses
    it, so that check can fail."""
    from fmu_support import basilisk_final

    sc, _, unzipped, _ = vector_fmu
    I = np.array(sc.spacecraft.hub.IHubPntBc_B)
    lay = Layout(sc.spacecraft.shape)
    want = basilisk_final(scenario_path("jitter_simple").with_suffix(".bsk.json"))
    for scale, fails in ((1.0, False), (1 + 1e-6, True)):
        x = _fmu_final(unzipped, sc, {f"hub.IHubPntBc_B[{k}]": I.ravel()[k - 1] * scale for k in (1, 5, 9)})
        errors = relative_errors({g: x[getattr(lay, g)] for g in GROUPS}, want)
        assert (max(errors.values()) > CS_TOL) is fails, (scale, errors)
