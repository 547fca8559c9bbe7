"""`vscmg codegen --target` of an MPC scenario: the MPC's C cross-compiled for the Cortex-M7 (ziglang),
its closed loop run in the emulator (unicorn), each call's instructions, stack, flash and memory
measured and its results compared with CasADi's evaluation of the same Functions (a small MPC:
tests/mpc_codegen_support.py), started by the warm-up or, when the generated C carries a ground plan
(``[mpc] warm_start = "slew"``: the ground plan's scenario of tests/test_mpc_codegen_plan.py), from it.

Tolerance: 1e-12 of the largest entry of the torques and of the plan. The M7's double FPU performs
the same IEEE operations in the same order as CasADi's VM (-std=c99 -ffp-contract=off); only the libm
differs (musl against glibc), by at most an ulp in a sine or cosine.
"""

from __future__ import annotations

import numpy as np
import pytest

from vscmg.codegen import generate
from vscmg.codegen.cli import mpc_code
from vscmg.codegen.target import TARGETS, measure_mpc_target
from vscmg.model.build import build_model
from vscmg.model.scenario import load_scenario

from mpc_codegen_support import plan_scenario_text, small_scenario

TOL = 1e-12


@pytest.fixture(scope="module")
def m7(tmp_path_factory):
    base = tmp_path_factory.mktemp("mpc-m7")
    scn = load_scenario(small_scenario(base))
    model = build_model(scn.spacecraft)
    code = mpc_code(scn, model, "vscmg")
    gen = base / "gen"
    manifest = generate(model, gen, "vscmg", jacobians=False, functions=["rk4_step"], scenario=scn, mpc=code)
    return manifest, measure_mpc_target(gen, "vscmg", TARGETS["cortex-m7"], code.step, code.warm_up, calls=2,
                                        count_each=True)


@pytest.fixture(scope="module")
def m7_ground(tmp_path_factory):
    """(the MPC's code, its measurement) of the Gauss-Newton MPC whose warm_start is the ground slew,
    one call."""
    base = tmp_path_factory.mktemp("mpc-m7-ground")
    (base / "s.toml").write_text(plan_scenario_text(base, "gauss-newton", '"slew"'))
    scn = load_scenario(base / "s.toml")
    model = build_model(scn.spacecraft)
    code = mpc_code(scn, model, "vscmg")
    gen = base / "gen"
    generate(model, gen, "vscmg", jacobians=False, functions=["rk4_step"], scenario=scn, mpc=code)
    return code, measure_mpc_target(gen, "vscmg", TARGETS["cortex-m7"], code.step, code.warm_up, calls=1,
                                    plan=code.plan)


def test_m7_calls_equal_casadi(m7):
    _, t = m7
    assert t["precision"] == "double" and t["target"] == "cortex-m7"
    d = t["rel_diff_vs_casadi"]
    assert t["first_plan"] == "warm-up"
    assert d["first_plan"] <= TOL and d["u"] <= TOL and d["plan"] <= TOL, d
    assert all(c["status"] == c["status_casadi"] for c in t["calls"])


def test_m7_figures_are_measured(m7):
    """Each call runs millions of instructions (four QP iterations of a 5-interval horizon of 18 states:
    the dense 18 x 18 Riccati factorisations alone are 10^5 floating-point operations each), a few
    percent apart at most (fixed iterations; libm's argument reduction and the branches of the
    step-length rule differ); the memory is what the header's sizes take."""
    manifest, t = m7
    calls = [c["instructions"] for c in t["calls"]]
    assert min(calls) > 1e6 and max(calls) < 1.05 * min(calls)
    assert t["instructions_first_call"] == calls[0] and t["instructions_per_call"] == calls[1]
    # counted per translated block (the Thumb-2 lengths of its halfwords): within 0.2 % of the count per
    # instruction, a little above it (measured: 0.1 %; the block count also takes instructions the
    # per-instruction hook is not called for, presumably those an IT block skips)
    for c in t["calls"]:
        assert c["instructions_each"] <= c["instructions"] <= 1.002 * c["instructions_each"]
    assert t["ms_per_call_at_clock"] == pytest.approx(calls[1] / t["clock_mhz"] / 1e3)
    assert 0 < t["stack_call_bytes"] < 64 * 1024
    w, mem = manifest["mpc"]["work"], manifest["mpc"]["mem"]
    assert t["ram_bytes"]["total"] == (mem + w["sz_w"]) * 8 + w["sz_iw"] * 8 + (w["sz_arg"] + w["sz_res"]) * 4
    fb = t["flash_bytes"]
    assert fb["image"] > fb["mpc"] > fb["api"] > 0


def test_m7_starts_from_the_ground_plan_the_c_carries(m7_ground):
    """With a ground plan in the generated C the harness starts from it, as the example does: the memory
    holds the plan vscmg codegen was given, to the bit (its doubles written with 17 digits), which is
    not the warm-up's plan from the same state (the warm-up's 3 SQP iterations end near, not at, the
    slew's optimum: asked, beyond 1e-5 of the largest entry; had the harness run the warm-up, the first
    comparison would fail), and its call from there is CasADi's (1e-12)."""
    code, t = m7_ground
    d = t["rel_diff_vs_casadi"]
    assert t["first_plan"] == "ground" and d["first_plan"] == 0.0, d
    assert d["u"] <= TOL and d["plan"] <= TOL and t["calls"][0]["status"] == t["calls"][0]["status_casadi"], d
    p = code.plan
    x0 = p.X[:, 0]  # the plan starts at the scenario's state (the slew's initial node)
    ground = np.concatenate([np.ravel(a, order="F") for a in (p.X, p.U, p.Y)])
    warm = np.concatenate([np.array(v).ravel(order="F") for v in code.warm_up(x0)])
    assert np.abs(warm - ground).max() > 1e-5 * np.abs(ground).max()


def test_the_summary_says_which_start(m7, m7_ground):
    from vscmg.codegen.cli import mpc_target_summary

    assert "first plan: the warm-up;" in mpc_target_summary(m7[1])
    assert "first plan: the ground plan the generated C carries" in mpc_target_summary(m7_ground[1])
