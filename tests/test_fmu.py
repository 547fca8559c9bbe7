"""The FMI 2.0 FMU of `vscmg codegen --fmu`, driven by fmpy (the tool users run): its modelDescription.xml
validates; Co-Simulation and Model Exchange of the seed's four scenarios give Basilisk's final states; a
Co-Simulation step is the simulator's step bit for bit; fmi2Reset, two instances, a non-finite state;
no heap and no writable data in its code (the parameter vector: test_fmu_params.py; the closed loop:
test_fmu_closed_loop.py; bad input: test_fmu_input.py)."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from vscmg.codegen import compiler_available
from vscmg.codegen.build import find_compiler
from vscmg.codegen.fmu import build_fmu, fmi_name
from vscmg.codegen.functions import C_DIR
from vscmg.model.build import build_model
from vscmg.model.layout import STATE_UNITS, Layout
from vscmg.model.params import initial_command
from vscmg.model.scenario import load_scenario
from vscmg.sim import Backend, simulate

from conftest import SEED_SCENARIOS, scenario_path
from fmu_support import GROUPS, ROOT, Instance, basilisk_final, element_names, relative_errors

fmpy = pytest.importorskip("fmpy", reason="fmpy is in the test extra: pip install -e .[test]")
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler")

CS_TOL = 1e-9  # the project's tolerance against Basilisk (the same RK4 step: we agree to ~1e-15)
ME_TOL = 1e-6  # CVode's solution of the ODE at rtol 1e-10 against Basilisk's RK4: the RK4 truncation error
ME_RTOL = 1e-10


@pytest.fixture(scope="module")
def seed_fmus(tmp_path_factory):
    """name -> (scenario, .fmu path, extracted folder) of each seed scenario (baked)."""
    out = {}
    for name in SEED_SCENARIOS:
        sc = load_scenario(scenario_path(name))
        d = tmp_path_factory.mktemp(name)
        fmu = build_fmu(sc, d / f"{name}.fmu", name)
        unzipped = d / "x"
        with zipfile.ZipFile(fmu.path) as z:
            z.extractall(unzipped)
        out[name] = (sc, fmu.path, unzipped)
    return out


def _final(res, lay: Layout) -> dict[str, np.ndarray]:
    return {g: np.array([res[k][-1] for k in element_names(lay, g)]) for g in GROUPS}


# ---- what is in the FMU ------------------------------------------------------------------------------

@pytest.mark.parametrize("name", SEED_SCENARIOS)
def test_fmpy_validates_the_model_description(seed_fmus, name):
    _, path, unzipped = seed_fmus[name]
    assert validate_fmu(str(path)) == []
    from fmpy import read_model_description
    from fmpy.validation import validate_model_description

    md = read_model_description(str(unzipped), validate=False)
    assert validate_model_description(md, validate_variable_names=True, validate_model_structure=True) == []


def test_the_validation_fails_on_a_broken_model_description(seed_fmus, tmp_path):
    """The check above can fail: two variables of the same name, or a derivative of no state."""
    _, path, _ = seed_fmus["balanced_wheels"]
    with zipfile.ZipFile(path) as z:
        xml = z.read("modelDescription.xml").decode()
    for broken in (xml.replace('name="sigma_BN[2]"', 'name="sigma_BN[1]"', 1),
                   re.sub(r'derivative="1"', 'derivative="999"', xml, count=1)):
        bad = tmp_path / "bad.fmu"
        with zipfile.ZipFile(path) as z, zipfile.ZipFile(bad, "w") as w:
            for item in z.infolist():
                w.writestr(item, broken if item.filename == "modelDescription.xml" else z.read(item.filename))
        try:
            problems = validate_fmu(str(bad))
        except Exception as exc:  # fmpy raises on a reference it cannot resolve
            problems = [str(exc)]
        assert problems


def test_the_fmu_holds_the_binary_and_the_sources(seed_fmus):
    """The binary exports the FMI 2.0 functions and nothing else (two FMUs of different models in one
    process cannot take each other's symbols)."""
    _, path, unzipped = seed_fmus["jitter_simple"]
    lib = unzipped / "binaries" / "linux64" / "jitter_simple.so"
    exported = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True,
                              check=True).stdout.split()[2::3]
    header = (C_DIR / "fmi2" / "fmi2Functions.h").read_text()
    standard = set(re.findall(r"#define (fmi2\w+) +fmi2FullName", header))
    assert set(exported) == standard and len(standard) == 44
    names = set(zipfile.ZipFile(path).namelist())
    assert {"modelDescription.xml", "binaries/linux64/jitter_simple.so", "sources/jitter_simple.c",
            "sources/jitter_simple.h", "sources/vscmg_fmi2.c", "sources/vscmg_fmu_model.h",
            "sources/fmi2Functions.h", "sources/fmi2FunctionTypes.h", "sources/fmi2TypesPlatform.h"} <= names


def test_the_model_sources_are_vscmg_codegens(seed_fmus, tmp_path):
    """sources/NAME.c and NAME.h are, byte for byte, what `vscmg codegen -o DIR --no-jacobians` writes."""
    from vscmg.codegen.generate import generate

    sc, path, _ = seed_fmus["jitter_simple"]
    generate(build_model(sc.spacecraft), tmp_path / "o", "jitter_simple", jacobians=False, scenario=sc)
    with zipfile.ZipFile(path) as z:
        for f in ("jitter_simple.c", "jitter_simple.h"):
            assert z.read(f"sources/{f}") == (tmp_path / "o" / f).read_bytes(), f


def test_the_same_model_gives_the_same_fmu_from_the_cache(seed_fmus, tmp_path):
    """A second FMU of the same scenario and name compiles nothing (the binary from the one cache) and
    is the same file, byte for byte (every zip member dated alike)."""
    sc, path, _ = seed_fmus["balanced_wheels"]
    again = build_fmu(sc, tmp_path / "again.fmu", "balanced_wheels")
    assert again.reused and again.path.read_bytes() == path.read_bytes()


def test_variables_are_the_models_with_units_and_start_values(seed_fmus):
    from fmpy import read_model_description
    from vscmg.model.build import model_initial_state

    sc, _, unzipped = seed_fmus["jitter_fully_coupled_gravity"]
    md = read_model_description(str(unzipped))
    by = {v.name: v for v in md.modelVariables}
    model = build_model(sc.spacecraft)
    lay = model.layout
    x0 = model_initial_state(model, sc.spacecraft)
    for g, unit in STATE_UNITS.items():
        for k, nm in zip(range(getattr(lay, g).start, getattr(lay, g).stop), element_names(lay, g)):
            v = by[nm]
            assert (v.causality, v.variability, v.initial) == ("local", "continuous", "exact")
            assert (v.unit or "-") == unit and float(v.start) == x0[k]
            assert by[f"der({nm})"].derivative is v
    assert [d.variable.name for d in md.derivatives] == [f"der({n})" for n in lay_names(lay)]
    u0 = initial_command(sc.spacecraft)
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    assert [v.name for v in inputs] == [f"u_g[{i + 1}]" for i in range(3)] + [f"u_s[{i + 1}]" for i in range(3)]
    assert [float(v.start) for v in inputs] == u0.tolist() and {v.unit for v in inputs} == {"N m"}
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert {"totOrbEnergy", "totRotEnergy", "totRotAngMomPntC_N[3]", "vscmg[3].frame.ggHat_B[3]",
            "manipulability"} <= outputs
    assert by["dt"].causality == "parameter" and float(by["dt"].start) == sc.integrator.dt


def test_a_mixed_spacecrafts_wheel_angles_name_their_devices():
    """theta holds one entry per jitter-mode device, named by the device: on a spacecraft whose first
    device is balanced there is no theta[1], and theta[2] is device 2's wheel angle."""
    import dataclasses

    from vscmg.codegen.fmu import variable_layout
    from vscmg.model.library import seed_spacecraft
    from vscmg.model.params import Mode

    sc = load_scenario(scenario_path("jitter_simple"))
    mixed = seed_spacecraft((Mode.BALANCED, Mode.JITTER_SIMPLE, Mode.JITTER_FULLY_COUPLED), gravity=False)
    sc = dataclasses.replace(sc, spacecraft=mixed)
    by = {v.name: v for v in variable_layout(build_model(mixed), sc).variables}
    assert "theta[1]" not in by and "der(theta[1])" not in by
    assert "device 2" in by["theta[2]"].description and "device 3" in by["theta[3]"].description
    assert by["theta[2]"].unit == "rad" and "device 1" in by["gamma[1]"].description


def lay_names(lay: Layout) -> list[str]:
    return [re.sub(r"\[(\d+)\]", lambda m: f"[{int(m.group(1)) + 1}]", n) for n in lay.state_names()]


# ---- against Basilisk ----------------------------------------------------------------------------------

@pytest.mark.parametrize("name", SEED_SCENARIOS)
def test_co_simulation_gives_basilisks_final_state(seed_fmus, name):
    sc, path, _ = seed_fmus[name]
    lay = Layout(sc.spacecraft.shape)
    dt, steps = sc.integrator.dt, sc.integrator.steps
    outs = [k for g in GROUPS for k in element_names(lay, g)]
    res = fmpy.simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=steps * dt, output_interval=dt,
                            output=outs)
    assert res["time"][-1] == pytest.approx(steps * dt, rel=1e-12)
    errors = relative_errors(_final(res, lay), basilisk_final(scenario_path(name).with_suffix(".bsk.json")))
    assert max(errors.values()) < CS_TOL, errors


@pytest.mark.parametrize("name", SEED_SCENARIOS)
def test_model_exchange_with_cvode_gives_basilisks_final_state(seed_fmus, name):
    sc, path, _ = seed_fmus[name]
    lay = Layout(sc.spacecraft.shape)
    T = sc.integrator.steps * sc.integrator.dt
    outs = [k for g in GROUPS for k in element_names(lay, g)]
    res = fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=T, relative_tolerance=ME_RTOL,
                            output_interval=T / 200, output=outs)
    errors = relative_errors(_final(res, lay), basilisk_final(scenario_path(name).with_suffix(".bsk.json")))
    assert max(errors.values()) < ME_TOL, errors


# ---- the simulator's step, bit for bit -----------------------------------------------------------------

@pytest.mark.parametrize("name", SEED_SCENARIOS)
def test_a_co_simulation_step_is_the_simulators_step_bit_for_bit(seed_fmus, name):
    sc, _, unzipped = seed_fmus[name]
    dt, steps = sc.integrator.dt, sc.integrator.steps
    ref = simulate(sc, Backend.COMPILED, log_every=1, progress=False)
    a = Instance(unzipped, name="a")
    try:
        a.start()
        assert np.array_equal(a.x(), ref.x[0])
        for k in range(steps):
            a.fmu.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
            if k in (0, steps // 2):
                assert np.array_equal(a.x(), ref.x[k + 1]), k
        assert np.array_equal(a.x(), ref.x[-1])
    finally:
        a.close()
    b = Instance(unzipped, name="b")  # one communication step of the whole run: the same RK4 steps inside
    try:
        b.start()
        b.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=steps * dt)
        assert np.array_equal(b.x(), ref.x[-1])
    finally:
        b.close()


def test_the_outputs_are_the_models_functions(seed_fmus):
    sc, _, unzipped = seed_fmus["jitter_fully_coupled"]
    model = build_model(sc.spacecraft)
    a = Instance(unzipped)
    try:
        a.start()
        a.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=10 * sc.integrator.dt)
        x = a.x()
        e = model.call("energy", x)
        g = model.call("gimbal_frame", x)
        assert a.get(["totRotEnergy"])[0] == pytest.approx(float(e[1]), rel=1e-15)
        assert a.get([f"totRotAngMomPntC_N[{j}]" for j in (1, 2, 3)]) == pytest.approx(np.array(e[3], float).ravel(),
                                                                                       rel=1e-14)
        gt = np.array(g[1])
        assert a.get([f"vscmg[2].frame.gtHat_B[{j}]" for j in (1, 2, 3)]) == pytest.approx(gt[:, 1], abs=1e-15)
        assert a.get(["manipulability"])[0] == pytest.approx(float(g[3]), rel=1e-12, abs=1e-15)
        u = a.get([v.name for v in a.md.modelVariables if v.causality == "input"])
        xdot = np.array(model.call("xdot", x, model.call("condition", x, u)), float).ravel()
        assert a.get([f"der({n})" for n in a.states]) == pytest.approx(xdot, rel=1e-13, abs=1e-300)
    finally:
        a.close()


# ---- instances, reset, faults --------------------------------------------------------------------------

def test_reset_returns_to_the_start_values(seed_fmus):
    sc, _, unzipped = seed_fmus["jitter_simple"]
    dt = sc.integrator.dt
    a = Instance(unzipped)
    try:
        a.start()
        x0, u0 = a.x(), a.get(["u_g[1]"])[0]
        a.set({"u_g[1]": 0.05})
        for k in range(20):
            a.fmu.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
        after = a.x()
        assert not np.array_equal(after, x0)
        a.fmu.reset()
        a.start()
        assert np.array_equal(a.x(), x0) and a.get(["u_g[1]"])[0] == u0 != 0.05
        a.set({"u_g[1]": 0.05})
        for k in range(20):
            a.fmu.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
        assert np.array_equal(a.x(), after)
    finally:
        a.close()


def test_two_instances_in_one_process_are_independent(seed_fmus):
    sc, _, unzipped = seed_fmus["jitter_fully_coupled"]
    dt = sc.integrator.dt

    def alone(u):
        c = Instance(unzipped, name="alone")
        try:
            c.start()
            c.set({"u_s[2]": u})
            for k in range(30):
                c.fmu.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
            return c.x()
        finally:
            c.close()

    a, b = Instance(unzipped, name="a"), Instance(unzipped, name="b")
    try:
        a.start()
        b.start()
        a.set({"u_s[2]": 0.02})
        b.set({"u_s[2]": -0.03})
        for k in range(30):
            a.fmu.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
            b.fmu.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
        xa, xb = a.x(), b.x()
    finally:
        a.close()
        b.close()
    assert np.array_equal(xa, alone(0.02)) and np.array_equal(xb, alone(-0.03))
    assert not np.array_equal(xa, xb)


def test_instances_of_two_models_and_both_interfaces_in_one_process_are_independent(seed_fmus):
    """Another model's FMU and a Model Exchange instance interleaved with a Co-Simulation one: each gives
    what it gives alone (the simulator's states; the model's xdot)."""
    sc1, _, unz1 = seed_fmus["jitter_fully_coupled"]
    sc2, _, unz2 = seed_fmus["balanced_wheels"]
    ref1 = simulate(sc1, Backend.COMPILED, log_every=1, progress=False)
    ref2 = simulate(sc2, Backend.COMPILED, log_every=1, progress=False)
    m2 = build_model(sc2.spacecraft)
    a, b, m = Instance(unz1, name="a"), Instance(unz2, name="b"), Instance(unz2, kind="me", name="m")
    try:
        for inst in (a, b, m):
            inst.start()
        m.fmu.enterContinuousTimeMode()
        dx = (fmpy.fmi2.fmi2Real * len(m.states))()
        for k in range(20):
            a.fmu.doStep(currentCommunicationPoint=k * sc1.integrator.dt, communicationStepSize=sc1.integrator.dt)
            x = ref2.x[k]
            m.fmu.setContinuousStates((fmpy.fmi2.fmi2Real * len(x))(*x), len(x))
            m.fmu.getDerivatives(dx, len(m.states))
            u = initial_command(sc2.spacecraft)
            want = np.array(m2.call("xdot", x, m2.call("condition", x, u)), float).ravel()
            assert np.array(dx) == pytest.approx(want, rel=1e-13, abs=1e-300), k
            b.fmu.doStep(currentCommunicationPoint=k * sc2.integrator.dt, communicationStepSize=sc2.integrator.dt)
        assert np.array_equal(a.x(), ref1.x[20]) and np.array_equal(b.x(), ref2.x[20])
    finally:
        for inst in (a, b, m):
            inst.close()


def test_a_non_finite_state_is_an_error_never_nan(seed_fmus):
    sc, _, unzipped = seed_fmus["balanced_wheels"]
    dt = sc.integrator.dt
    a = Instance(unzipped)
    try:  # a body rate whose square overflows: the first RK4 step is not finite
        a.start(values={"omega_BN_B[1]": 1e200})
        x_before = a.x()
        with pytest.raises(FMICallException) as err:
            a.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=dt)
        assert err.value.status == 3  # fmi2Error
        assert np.array_equal(a.x(), x_before) and np.isfinite(a.x()).all()
        with pytest.raises(FMICallException):  # the instance is in its error state until reset
            a.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=dt)
        a.fmu.reset()
        a.start()
        a.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=dt)
        assert np.isfinite(a.x()).all()
    finally:
        a.close()
    m = Instance(unzipped, kind="me")
    try:  # Model Exchange: the derivative of such a state is refused
        m.start(values={"omega_BN_B[1]": 1e200})
        dx = (fmpy.fmi2.fmi2Real * len(m.states))()
        with pytest.raises(FMICallException) as err:
            m.fmu.getDerivatives(dx, len(m.states))
        assert err.value.status == 3
    finally:
        m.close()
    c = Instance(unzipped)
    try:  # NaN is refused as a value
        with pytest.raises(FMICallException):
            c.set({"u_s[1]": float("nan")})
    finally:
        c.close()


def test_misuse_is_refused(seed_fmus):
    sc, _, unzipped = seed_fmus["balanced_wheels"]
    a = Instance(unzipped)
    try:
        with pytest.raises(FMICallException):  # stepping before initialisation
            a.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=sc.integrator.dt)
        a.fmu.reset()
        a.start()
        with pytest.raises(FMICallException):  # a state of a Co-Simulation instance after initialisation
            a.set({"sigma_BN[1]": 0.1})
        a.fmu.reset()
        a.start()
        with pytest.raises(FMICallException):  # a fixed parameter after initialisation
            a.set({"dt": 0.002})
        a.fmu.reset()
        a.start()
        with pytest.raises(FMICallException):  # an output
            a.set({"manipulability": 1.0})
        a.fmu.reset()
        a.start()
        with pytest.raises(FMICallException):  # the communication point is not the FMU's time
            a.fmu.doStep(currentCommunicationPoint=5.0, communicationStepSize=sc.integrator.dt)
    finally:
        a.close()
    from fmpy.fmi2 import FMU2Slave

    wrong = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=str(unzipped),
                      modelIdentifier="balanced_wheels", instanceName="wrong")
    with pytest.raises(Exception, match="instantiate"):
        wrong.instantiate()
    wrong.freeLibrary()


# ---- the C: heap, writable data, builds from its sources ----------------------------------------------

ALLOCATION = {"malloc", "calloc", "realloc", "free", "aligned_alloc", "posix_memalign", "alloca"}
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2", "-fPIC"]


@pytest.mark.parametrize("case", ["jitter_fully_coupled_gravity", "pyramid_slew60"])
def test_the_sources_build_strictly_with_no_heap_and_no_writable_data(seed_fmus, tmp_path, case):
    """The FMU's sources/ alone build a working library (as another platform would); the wrapper and the
    model allocate nothing and hold no writable data (instances are independent); the closed loop's
    wrapper (the FSW chain inside) too."""
    if case in seed_fmus:
        _, path, _ = seed_fmus[case]
    else:
        path = build_fmu(load_scenario(ROOT / "examples" / "control" / f"{case}.toml"), tmp_path / "cl.fmu", case).path
    src = tmp_path / "src"
    with zipfile.ZipFile(path) as z:
        for n in z.namelist():
            if n.startswith("sources/"):
                (src / Path(n).name).parent.mkdir(parents=True, exist_ok=True)
                (src / Path(n).name).write_bytes(z.read(n))
    cc = find_compiler()
    name = case
    subprocess.run([cc, *STRICT, "-Wno-unused-parameter", "-c", f"{name}.c", "-o", "model.o"], cwd=src, check=True)
    subprocess.run([cc, *STRICT, "-Wconversion", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes", "-I.",
                    "-c", "vscmg_fmi2.c", "-o", "wrapper.o"], cwd=src, check=True)
    for obj in ("model.o", "wrapper.o"):
        syms = subprocess.run(["nm", "-P", str(src / obj)], capture_output=True, text=True, check=True).stdout
        kinds = [(ln.split()[0], ln.split()[1]) for ln in syms.splitlines() if ln.strip()]
        assert not {n for n, k in kinds if k == "U"} & ALLOCATION, obj
        assert [(n, k) for n, k in kinds if k in "DdBbCGgSsVv"] == [], obj
    subprocess.run([cc, "-shared", "-o", f"{name}.so", "model.o", "wrapper.o", "-lm"], cwd=src, check=True)
    exported = subprocess.run(["nm", "-D", "--defined-only", str(src / f"{name}.so")], capture_output=True,
                              text=True, check=True).stdout
    assert "fmi2DoStep" in exported and "fmi2GetDerivatives" in exported


def test_a_long_communication_step_runs_in_chunks_as_one(seed_fmus, tmp_path):
    """The wrapper runs the model's loop in chunks of at most FMU_RUN_CHUNK steps (its counter is a
    long, 32 bits on some platforms). Built from its sources with chunks of 7, one communication step of
    1000 RK4 steps is still the simulator's bit for bit."""
    import shutil

    sc, _, unzipped = seed_fmus["balanced_wheels"]
    folder = tmp_path / "chunked"
    shutil.copytree(unzipped, folder)
    src, lib = folder / "sources", folder / "binaries" / "linux64" / "balanced_wheels.so"
    cc = find_compiler()
    flags = ["-std=c99", "-O2", "-fPIC", "-I.", "-DFMU_RUN_CHUNK=7L"]
    subprocess.run([cc, *flags, "-c", "balanced_wheels.c", "vscmg_fmi2.c"], cwd=src, check=True)
    subprocess.run([cc, "-shared", "-o", str(lib), "balanced_wheels.o", "vscmg_fmi2.o", "-lm"], cwd=src, check=True)
    ref = simulate(sc, Backend.COMPILED, progress=False)
    a = Instance(folder)
    try:
        a.start()
        a.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=sc.integrator.steps * sc.integrator.dt)
        assert np.array_equal(a.x(), ref.x[-1])
    finally:
        a.close()


def test_the_mrp_switch_is_an_event_in_model_exchange_and_a_step_in_co_simulation(seed_fmus):
    """Started near |sigma_BN| = 1 and turning outward, the attitude switches to the shadow set: in
    Model Exchange as a state event (the indicator 1 - |sigma_BN|^2, located by fmpy's CVode), in
    Co-Simulation inside the RK4 step. Both end where the simulator does (bit for bit in Co-Simulation,
    to the solver's tolerance in Model Exchange), and no reported sigma_BN is beyond the switch."""
    from vscmg.model.build import model_initial_state

    sc, path, _ = seed_fmus["balanced_wheels"]
    hub = dataclasses.replace(sc.spacecraft.hub, sigma_BNInit=(0.57, 0.57, 0.57), omega_BN_BInit=(0.3, 0.3, 0.3))
    turned = dataclasses.replace(sc, spacecraft=dataclasses.replace(sc.spacecraft, hub=hub),
                                 integrator=dataclasses.replace(sc.integrator, duration=0.5))
    ref = simulate(turned, Backend.COMPILED, log_every=1, progress=False)
    sig = ref.x[:, Layout(turned.spacecraft.shape).sigma_BN]
    assert np.linalg.norm(sig, axis=1).max() <= 1
    assert (np.sum(sig[1:] * sig[:-1], axis=1) < 0).sum() == 1  # the simulator switches once (sigma turns over)
    model = build_model(turned.spacecraft)
    lay = model.layout
    x0 = model_initial_state(model, turned.spacecraft)
    start = {fmi_name(n): float(v) for n, v in zip(lay.state_names(), x0)}
    outs = [f"sigma_BN[{j}]" for j in (1, 2, 3)] + [k for g in GROUPS for k in element_names(lay, g)]
    T, dt = turned.integrator.steps * turned.integrator.dt, turned.integrator.dt
    for kind, kw, tol in (("CoSimulation", {"output_interval": dt}, 0.0),
                          ("ModelExchange", {"relative_tolerance": ME_RTOL, "output_interval": T / 100}, ME_TOL)):
        res = fmpy.simulate_fmu(str(path), fmi_type=kind, stop_time=T, start_values=start, output=outs, **kw)
        sig = np.stack([res[f"sigma_BN[{j}]"] for j in (1, 2, 3)], axis=1)
        # (to the wrapper's switching tolerance: 1e-8 of |sigma|^2, where the solver's root finding stops)
        assert np.linalg.norm(sig, axis=1).max() <= 1 + 1e-8, kind
        errors = relative_errors(_final(res, lay), {g: ref.state(g) for g in GROUPS})
        assert max(errors.values()) <= tol, (kind, errors)

