"""`vscmg codegen --target`: the generated C and the C API cross-compiled for Cortex-M cores (ziglang)
and run in an emulator (unicorn), against the host build of the same code.

Tolerances:
* Cortex-M7, double (FPv5-D16): 1e-12 relative per state group against the host's double build after
  the scenario's 1000 steps (the issue's bound). Both perform the same IEEE double operations in the
  same order (-std=c99 -ffp-contract=off on both sides); only the libm differs (musl against glibc),
  by at most an ulp in a sine or cosine.
* Cortex-M4F, float (FPv4-SP-D16): 1e-5 relative per state group against the host's double build,
  the float build's documented bound (docs/embedding.md; the same as the host float build's test).
"""

from __future__ import annotations

import numpy as np
import pytest

from vscmg.cli.main import main
from vscmg.codegen import generate
from vscmg.codegen.functions import state_groups
from vscmg.codegen.target import TARGETS, measure_target, read_elf
from vscmg.model.build import build_model
from vscmg.model.scenario import load_scenario

from conftest import scenario_path

M7_TOL = 1e-12
FLOAT_TOL = 1e-5
SCENARIO = "balanced_wheels"


def _codegen_target(tmp_path_factory, target: str) -> dict:
    import json

    out = tmp_path_factory.mktemp(f"target-{target}")
    assert main(["codegen", str(scenario_path(SCENARIO)), "-o", str(out), "--no-jacobians", "--target", target]) == 0
    return json.loads((out / "vscmg_manifest.json").read_text())


@pytest.fixture(scope="module")
def m7(tmp_path_factory):
    return _codegen_target(tmp_path_factory, "cortex-m7")


@pytest.fixture(scope="module")
def m4f(tmp_path_factory):
    return _codegen_target(tmp_path_factory, "cortex-m4f")


@pytest.fixture(scope="module")
def m4f_double(tmp_path_factory):
    """A double build on the M4F (no double FPU): what the soft-float check must catch."""
    scn = load_scenario(scenario_path(SCENARIO))
    model = build_model(scn.spacecraft)
    gen = tmp_path_factory.mktemp("m4f-double")
    generate(model, gen, "vscmg", False, jacobians=False, scenario=scn)
    return measure_target(gen, "vscmg", TARGETS["cortex-m4f"], dict(state_groups(model.layout)), 1)


def test_m7_double_build_equals_the_host(m7):
    t = m7["target"]
    assert t["target"] == "cortex-m7" and t["precision"] == "double" and t["steps"] == 1000
    worst = max(t["rel_diff_vs_host"].values())
    assert worst <= M7_TOL, t["rel_diff_vs_host"]
    assert np.all(np.isfinite(t["final_state"]))


def test_m4f_float_build_within_the_float_tolerance(m4f):
    t = m4f["target"]
    assert t["precision"] == "float" and m4f["options"]["precision"] == "float"  # --target cortex-m4f implies it
    for group, rel in t["rel_diff_vs_host_double"].items():
        assert rel < FLOAT_TOL, (group, rel)


def test_float_build_does_no_double_arithmetic(m4f):
    """Compiled with -Wdouble-promotion -Werror for the M4F, its objects refer to no soft-float double
    helper, and over the whole run no helper is entered from the generated code or the API (libm's
    float sine and cosine may use double kernels: they are reported, not ours)."""
    t = m4f["target"]
    assert "-Wdouble-promotion" in t["flags"] and "-Werror" in t["flags"]
    assert t["soft_double_symbols_in_objects"] == []
    assert t["soft_double_calls_per_step_from_own_code"] == 0
    assert t["soft_double_calls_per_step"] >= 0 and isinstance(t["soft_double_callers"], dict)


def test_soft_float_check_catches_a_double_build(m4f_double):
    """The same checks on a double build for the M4F: its objects call the helpers, every step enters
    them thousands of times from the generated code (about one per double operation), and costs tens
    of times the float build's instructions."""
    t = m4f_double
    assert {"__aeabi_dadd", "__aeabi_dmul"} <= set(t["soft_double_symbols_in_objects"])
    assert t["soft_double_calls_per_step_from_own_code"] > 1000
    assert "vscmg_api_step" in t["soft_double_callers"]  # the compensated sum, in double
    assert t["instructions_per_step"] > 100000


@pytest.mark.parametrize("which", ["m7", "m4f"])
def test_target_figures_are_measured(request, which):
    t = request.getfixturevalue(which)["target"]
    rk4 = next(f["instructions"] for f in request.getfixturevalue(which)["functions"] if f["quantity"] == "rk4_increment")
    # each SX operation is at least one instruction; with a hardware FPU for the precision (the M7's
    # double) a handful at most. (The M4F's float sines and cosines use libm's double kernels in software.)
    assert rk4 < t["instructions_per_step"] <= t["instructions_per_step_max"]
    if which == "m7":
        assert t["instructions_per_step_max"] < 10 * rk4
    assert t["us_per_step_at_clock"] == pytest.approx(t["instructions_per_step"] / t["clock_mhz"])
    assert 0 < t["stack_step_bytes"] < 16 * 1024
    fb = t["flash_bytes"]
    assert fb["image"] > fb["model"] > fb["api"] > 0


def test_elf_reader_names_sections_and_symbols(m7, tmp_path):
    """The ELF32 reader on a tiny object built for the M7: its function and its .text size."""
    import subprocess
    import sys

    src = tmp_path / "f.c"
    src.write_text("double twice(double x) { return 2.0 * x; }\n")
    obj = tmp_path / "f.o"
    subprocess.run([sys.executable, "-m", "ziglang", "cc", "-target", "thumb-linux-musleabihf",
                    "-mcpu=cortex_m7+fp_armv8d16", "-O2", "-c", str(src), "-o", str(obj)], check=True)
    elf = read_elf(obj)
    assert "twice" in elf.symbols and elf.symbols["twice"][2] == 2  # STT_FUNC
    assert 0 < elf.sections[".text"][2] < 64
