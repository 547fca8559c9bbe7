"""`vscmg codegen` of a closed-loop scenario: the FSW chain and one FSW period in the generated unit, the
C API's vscmg_api_control_step, and the example program that flies the scenario with no Python.

Tolerances:
* compiled <name>_fsw_chain and <name>_control_period against their symbolic Functions: 1e-13
  relative to each output's norm (the issue's bound); they do the same IEEE operations (the period's
  RK4 steps are the generated x + increment, within an ulp of the symbolic step's sigma_BN).
* the example's final states against Basilisk's (*.bsk.json): 1e-9 relative (1e-12 absolute below a
  norm of 1e-3), as the oracle tests; the C API adds each increment with compensated summation, which
  moves the result by ~1e-11 relative from the plain sum's, far inside that.
* the example's closed-loop figures against the same run's `vscmg simulate --json`: 1e-9 relative.
"""

from __future__ import annotations

import json
import subprocess

import casadi as cs
import numpy as np
import pytest

from vscmg.cli.main import main
from vscmg.codegen import compiler_available
from vscmg.codegen.build import find_compiler
from vscmg.model.build import build_model

from codegen_support import EXAMPLE_DIR, STRICT, STRICT_GENERATED, run_checked
from control_cases import SPECS, STATE_KEYS, STATE_TOL, case_path, random_case, state_error

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler")

REL_TOL = 1e-13


def _relative(a, b) -> float:
    a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


@pytest.fixture(scope="module")
def jitter_case(tmp_path_factory):
    """A random closed loop with fully coupled devices, gravity and fsw_first (one period: 1 step) and a
    mixed one (3 steps per period, a known torque for mrpFeedback): each generated, compiled strictly and
    loaded."""
    out = {}
    for spec in (SPECS[7], SPECS[9]):
        scn = random_case(spec)
        model = build_model(scn.spacecraft)
        folder = tmp_path_factory.mktemp("cl")
        from vscmg.codegen.generate import generate

        manifest = generate(model, folder, "clx", jacobians=False, scenario=scn)
        run_checked([find_compiler(), *STRICT_GENERATED, "-O1", "-fPIC", "-shared", "-o", "libclx.so", "clx.c", "-lm"],
                    folder)
        refs = {f["quantity"]: f for f in manifest["functions"]}
        gen = {g: cs.external(f"clx_{g}", str(folder / "libclx.so")) for g in ("fsw_chain", "control_period")}
        out[spec] = (scn, model, gen, refs, folder)
    return out


def _reference(model, scn, quantity):
    from vscmg.codegen.control import control_generated
    from vscmg.codegen.functions import generated_functions

    gen = generated_functions(model, "clx", jacobians=False)
    return {g.quantity: g.reference for g in control_generated(model, scn, "clx", gen)}[quantity]


@pytest.mark.parametrize("quantity", ["fsw_chain", "control_period"])
def test_compiled_closed_loop_equals_symbolic(jitter_case, quantity):
    rng = np.random.default_rng(5)
    for scn, model, gen, refs, _ in jitter_case.values():
        ref = _reference(model, scn, quantity)
        comp = gen[quantity]
        assert comp.name_out() == [a["name"] for a in refs[quantity]["outputs"]]
        from vscmg.model.build import model_initial_state

        x0 = model_initial_state(model, scn.spacecraft)
        lay = model.layout
        for _ in range(20):
            x = x0.copy()
            x[lay.sigma_BN] += rng.uniform(-0.2, 0.2, 3)
            x[lay.omega_BN_B] = rng.uniform(-0.05, 0.05, 3)
            x[lay.gamma] = rng.uniform(-np.pi, np.pi, lay.n)
            x[lay.gammaDot] = rng.uniform(-0.3, 0.3, lay.n)
            dev = np.concatenate([x[lay.gamma] + rng.uniform(-1e-3, 1e-3, lay.n), x[lay.gammaDot], x[lay.Omega]])
            z = rng.uniform(-1e-3, 1e-3, 3)
            dt_fb = float(rng.choice([0.0, scn.control.fsw_dt]))
            if quantity == "fsw_chain":
                args = [x[lay.sigma_BN], x[lay.omega_BN_B], dev[:lay.n], dev[lay.n:2 * lay.n], dev[2 * lay.n:], z, dt_fb]
                want = dict(zip(ref.name_out(), ref(*args)))
                got = dict(zip(comp.name_out(), comp(*args)))
            else:
                want = dict(zip(ref.name_out(), ref(x, dev, z, dt_fb)))
                got = dict(zip(comp.name_out(), comp(x, dev, z, dt_fb)))
            for k, v in got.items():
                assert _relative(v, want[k]) <= REL_TOL or np.linalg.norm(np.asarray(want[k])) == 0 == \
                    np.linalg.norm(np.asarray(v)), (quantity, k)


def test_compiled_chain_carries_the_known_torque(jitter_case):
    """The mixed case's known torque L is in the generated chain: its request is the same chain's
    without L (built symbolically with L = 0) minus L, to round-off of the request (1e-13 of its norm)."""
    import dataclasses

    from vscmg.codegen.control import chain_for_c

    scn, model, gen, _, _ = jitter_case[SPECS[9]]
    known = np.array(scn.control.knownTorquePntB_B)
    assert np.all(known != 0)
    without = dataclasses.replace(scn, control=dataclasses.replace(scn.control, knownTorquePntB_B=(0.0, 0.0, 0.0)))
    _, chain0 = chain_for_c(model, without, "clx")
    lay = model.layout
    from vscmg.model.build import model_initial_state

    x = model_initial_state(model, scn.spacecraft)
    args = [x[lay.sigma_BN], x[lay.omega_BN_B], x[lay.gamma], x[lay.gammaDot], x[lay.Omega], np.zeros(3), 0.0]
    got = np.array(dict(zip(gen["fsw_chain"].name_out(), gen["fsw_chain"](*args)))["torqueRequestBody"]).ravel()
    want0 = np.array(dict(zip(chain0.name_out(), chain0(*args)))["torqueRequestBody"]).ravel()
    assert np.abs(got - want0 + known).max() <= 1e-13 * np.linalg.norm(got)
    assert np.abs(known).min() > 1e3 * 1e-13 * np.linalg.norm(got)  # (so that a chain without L fails)


def test_header_binds_the_control_api(jitter_case):
    scn, _, _, _, folder = next(iter(jitter_case.values()))
    h = (folder / "clx.h").read_text()
    assert "#define CLX_CONTROL {" in h and f"#define CLX_CONTROL_STEPS_PER_FSW {scn.control.steps_per_fsw}" in h
    assert "CLX_CONTROL_FSW_FIRST 1" in h
    assert (folder / "vscmg_api_control.c").is_file() and (folder / "vscmg_api_control.h").is_file()
    manifest = json.loads((folder / "clx_manifest.json").read_text())
    assert manifest["control"]["schedule"] == "fsw_first"
    assert manifest["control"]["knownTorquePntB_B"] == list(scn.control.knownTorquePntB_B)


def test_control_api_compiles_strictly_and_holds_no_data(jitter_case, tmp_path):
    _, _, _, _, folder = next(iter(jitter_case.values()))
    run_checked([find_compiler(), *STRICT, "-Wconversion", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes",
                 "-O1", "-c", "vscmg_api_control.c", "-o", str(tmp_path / "c.o")], folder)
    syms = subprocess.run(["nm", "-P", str(tmp_path / "c.o")], capture_output=True, text=True, check=True).stdout
    kinds = {ln.split()[0]: ln.split()[1] for ln in syms.splitlines() if ln.strip()}
    assert not {"malloc", "calloc", "realloc", "free"} & {k for k, v in kinds.items() if v == "U"}
    assert [k for k, v in kinds.items() if v in "DdBbCGgSsVv"] == []


def test_vector_build_of_a_closed_loop_is_refused(tmp_path, capsys):
    status = main(["codegen", str(case_path("seed3_slew30")), "-o", str(tmp_path / "o"), "--params", "vector"])
    assert status == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--params" in err[0] and "baked" in err[0]


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    gen = tmp_path_factory.mktemp("control-example")
    f = str(case_path("seed3_slew30"))
    assert main(["codegen", f, "-o", str(gen), "--no-jacobians", "--name", "seed3"]) == 0
    run_checked(["make", "-s", "-j2", "-C", str(EXAMPLE_DIR), "control", f"GEN={gen}", f"BUILD={gen / 'build'}",
                 "NAME=seed3", "OPT=-O2", f"CC={find_compiler()}"])
    return json.loads(run_checked([str(gen / "build" / "control_example")]).stdout)


def test_example_flies_the_scenario_as_basilisk(example):
    ref = json.loads(case_path("seed3_slew30").with_suffix(".bsk.json").read_text())
    for k in STATE_KEYS:
        assert state_error(example[k], ref[k]) < STATE_TOL, k
    assert example["steps"] == ref["steps"] and example["fsw_steps"] == ref["closed_loop"]["fsw_steps"]
    assert example["peak_gimbal_torque"] == pytest.approx(ref["closed_loop"]["peak_gimbal_torque"], rel=1e-9)


def test_example_prints_what_simulate_json_prints(example, capsys):
    assert main(["simulate", str(case_path("seed3_slew30")), "--json", "--backend", "casadi", "--no-progress"]) == 0
    ours = json.loads(capsys.readouterr().out)
    assert set(example) == set(ours) - {"conserved"}  # (which figures a run conserves is the CLI's reading)
    for k in ("sigma_BR",):
        assert state_error(example[k], ours[k]) < STATE_TOL
    for k in ("peak_gimbal_torque", "peak_wheel_torque", "peak_gammaDot"):
        assert example[k] == pytest.approx(ours[k], rel=1e-9), k
    for k in ("final", "peak"):
        assert example["attitude_error_deg"][k] == pytest.approx(ours["attitude_error_deg"][k], rel=1e-9)
    for k in ("totRotEnergy", "totOrbEnergy"):
        assert example[k]["initial"] == pytest.approx(ours[k]["initial"], rel=1e-12, abs=1e-12)
