"""The C example and the C API with no Python in the loop: `vscmg codegen` output built with the shipped
Makefile (strict flags, -Werror), run, and compared with the seed's truth values.

Tolerances:
* balanced_wheels final r_BN_N and sigma_BN: 1e-7 relative, the seed's own tolerance (the model meets
  it with ~1e-12 to spare; the C runs the same operations as the symbolic model).
* conservation over the run: 1e-10 relative, the seed's tolerance (Basilisk keeps ~1e-14).
* vector build against baked build: 1e-10 relative; the two fold constants differently, so their
  round-off differs by ~1e-16 per operation, and this 1 s run is well conditioned (docs/verification.md).
* float build against double build, 1000 steps: 1e-5 relative per state group (the issue's bound).
  A float keeps ~6e-8 relative. Plain float addition x + dx would lose up to half a float spacing per
  step (0.25 m at a 7e6 m radius; 9e-6 on r_BN_N and 2.5e-5 on v_BN_N were measured); the API's
  compensated summation keeps that, so what remains is the dynamics evaluated in float (~1e-8 on
  r_BN_N and v_BN_N, ~4e-7 on sigma_BN here).
"""

from __future__ import annotations

import numpy as np
import pytest

from vscmg.cli.main import main
from vscmg.codegen import compiler_available, measure
from vscmg.codegen.build import find_compiler

from codegen_support import EXAMPLE_DIR, ROOT, STRICT, parse_example_output, run_checked
from conftest import SEED_TRUTH, scenario_path

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler")

SEED_TOL = 1e-7
CONSERVATION_TOL = 1e-10
VECTOR_TOL = 1e-10
FLOAT_TOL = 1e-5
GROUPS = ("r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B", "gamma", "gammaDot", "Omega")
VARIANTS = {"double": [], "float": ["--float"], "vector": ["--params", "vector"]}


def _rel(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """variant -> generated folder, each with the example built by the shipped Makefile and run."""
    out = {}
    for variant, flags in VARIANTS.items():
        gen = tmp_path_factory.mktemp(f"example-{variant}")
        assert main(["codegen", str(scenario_path("balanced_wheels")), "-o", str(gen), "--no-jacobians",
                     *flags]) == 0
        run_checked(["make", "-s", "-j2", "-C", str(EXAMPLE_DIR), f"GEN={gen}", f"BUILD={gen / 'build'}",
                     "OPT=-O1", f"CC={find_compiler()}"])
        out[variant] = gen
    return out


@pytest.fixture(scope="module")
def outputs(built):
    return {v: parse_example_output(run_checked([str(gen / "build" / "example")]).stdout)
            for v, gen in built.items()}


@pytest.mark.parametrize("variant", ["double", "vector"])
@pytest.mark.parametrize("key, truth_index", [("r_BN_N", 0), ("sigma_BN", 1)])
def test_example_prints_the_seed_truth(outputs, variant, key, truth_index):
    out = outputs[variant]
    assert out["steps"][0] == 1000
    assert _rel(out[key], SEED_TRUTH["balanced_wheels"][truth_index]) < SEED_TOL


@pytest.mark.parametrize("key", ["totOrbEnergy", "totRotEnergy", "totOrbAngMomPntN_N", "totRotAngMomPntC_N"])
def test_example_conserves_energy_and_momentum(outputs, key):
    first, last = outputs["double"][f"{key}.initial"], outputs["double"][f"{key}.final"]
    assert len(first) == len(last) == (1 if "Energy" in key else 3)
    assert _rel(last, first) < CONSERVATION_TOL


def test_example_labels_every_line(outputs):
    out = outputs["double"]
    assert out["theta"] == "none (no device in a jitter mode)"  # balanced_wheels has no wheel angle
    assert all(isinstance(v, str) or len(v) > 0 for v in out.values())  # no empty "key =" line


@pytest.mark.parametrize("group", GROUPS)
def test_vector_build_agrees_with_baked(outputs, group):
    assert _rel(outputs["vector"][group], outputs["double"][group]) < VECTOR_TOL


@pytest.mark.parametrize("group", GROUPS)
def test_float_build_agrees_with_double_over_1000_steps(outputs, group):
    assert outputs["float"]["precision"] == "float"
    assert _rel(outputs["float"][group], outputs["double"][group]) < FLOAT_TOL


def test_api_errors_and_reentrancy(built):
    """tests/c/api_harness.c against the double build: error codes, unchanged state on a failed step,
    two interleaved simulations equal to one run alone, one API step equal to the generated rk4_step."""
    gen = built["double"]
    exe = gen / "build" / "api_harness"
    run_checked([find_compiler(), *STRICT, "-O1", f"-I{gen}", str(ROOT / "tests" / "c" / "api_harness.c"),
                 str(gen / "build" / "vscmg.o"), str(gen / "build" / "vscmg_api.o"), "-o", str(exe), "-lm"])
    lines = run_checked([str(exe)]).stdout.splitlines()
    assert lines and all(ln.endswith(": ok") for ln in lines), lines
    assert {"short work", "precision", "nonfinite step", "state unchanged", "reentrant", "equals rk4_step"} <= \
        {ln.split(":")[0] for ln in lines}


def test_stack_of_one_step_is_static_and_measured(built):
    m = measure(built["double"], "vscmg", "-O1")
    stack = m["stack_step_via_api"]
    assert stack["bounded"] and stack["path"][:2] == ["vscmg_api_step", "vscmg_rk4_increment"]
    assert 0 < stack["bytes"] < 64 * 1024
    assert m["text_bytes"]["vscmg"] > m["text_bytes"]["vscmg_api"] > 0


def test_cmake_builds_a_named_model_read_from_its_manifest(tmp_path):
    """CMakeLists.txt beside the Makefile: a model generated with --name, the name read from the
    manifest (no NAME given), built with the same strict flags, prints the seed's truth."""
    gen = tmp_path / "gen"
    assert main(["codegen", str(scenario_path("balanced_wheels")), "-o", str(gen), "--no-jacobians",
                 "--name", "mysc"]) == 0
    build = tmp_path / "cbuild"
    run_checked(["cmake", "-S", str(EXAMPLE_DIR), "-B", str(build), f"-DGEN={gen}", "-DCMAKE_BUILD_TYPE=Release",
                 f"-DCMAKE_C_COMPILER={find_compiler()}"])
    run_checked(["cmake", "--build", str(build), "-j2"])
    out = parse_example_output(run_checked([str(build / "example")]).stdout)
    assert out["model"] == "mysc"
    assert _rel(out["r_BN_N"], SEED_TRUTH["balanced_wheels"][0]) < SEED_TOL
    assert _rel(out["sigma_BN"], SEED_TRUTH["balanced_wheels"][1]) < SEED_TOL


def test_makefile_reads_the_name_from_the_manifest(tmp_path):
    """The README's make line, without NAME=, for a model generated with --name."""
    gen = tmp_path / "gen"
    assert main(["codegen", str(scenario_path("balanced_wheels")), "-o", str(gen), "--no-jacobians",
                 "--name", "sc2"]) == 0
    run_checked(["make", "-s", "-C", str(EXAMPLE_DIR), f"GEN={gen}", f"BUILD={gen / 'build'}", "OPT=-O1",
                 f"CC={find_compiler()}"])
    out = parse_example_output(run_checked([str(gen / "build" / "example")]).stdout)
    assert out["model"] == "sc2"
    assert _rel(out["r_BN_N"], SEED_TRUTH["balanced_wheels"][0]) < SEED_TOL


@pytest.mark.parametrize("name", ["main", "a__b", "x_", "_Bool", "jac", "int"])
def test_names_the_build_or_casadi_cannot_take_are_refused(tmp_path, capsys, name):
    """`main` collides with the example's main.c/main.o; CasADi rejects a__b, x_ (x__rk4_step), _Bool
    and jac; int is a C keyword. Exit 2, one line naming --name, nothing written."""
    out = tmp_path / "out"
    assert main(["codegen", str(scenario_path("balanced_wheels")), "-o", str(out), "--name", name]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--name" in err and repr(name) in err
    assert not out.exists()


def test_cmake_builds_the_closed_loop_example_as_make_does(tmp_path):
    """A closed-loop scenario's output: CMake's control_example prints what the Makefile's does (the
    closed loop's physics against Basilisk is tested with the Makefile build)."""
    gen = tmp_path / "gen"
    assert main(["codegen", str(ROOT / "examples" / "control" / "seed3_slew30.toml"), "-o", str(gen),
                 "--no-jacobians", "--name", "ctl"]) == 0
    run_checked(["cmake", "-S", str(EXAMPLE_DIR), "-B", str(tmp_path / "cb"), f"-DGEN={gen}",
                 f"-DCMAKE_C_COMPILER={find_compiler()}"])
    run_checked(["cmake", "--build", str(tmp_path / "cb"), "-j2"])
    run_checked(["make", "-s", "-C", str(EXAMPLE_DIR), f"GEN={gen}", f"BUILD={gen / 'build'}", "OPT=-O2",
                 f"CC={find_compiler()}", "control"])
    import json

    a = json.loads(run_checked([str(tmp_path / "cb" / "control_example")]).stdout)
    b = json.loads(run_checked([str(gen / "build" / "control_example")]).stdout)
    a.pop("wall_s"), b.pop("wall_s")
    assert a == b
