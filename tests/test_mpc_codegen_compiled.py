"""The onboard MPC's generated C, compiled: it equals CasADi's evaluation of the same Functions call for
call through the C API, the API refuses bad calls and keeps no hidden state, its objects allocate
nothing and hold no writable data, and the example flies the closed loop.

One build (``make mpc`` of the example at -O1, a small MPC: tests/mpc_codegen_support.py) serves every
test; the harness tests/c/mpc_harness.c links its objects.

Tolerance of the C against CasADi's virtual machine: 1e-12 of the largest entry of each output. Both
perform the same IEEE double operations in the same order (-std=c99: no fused multiply-adds; the same
glibc libm); the bound leaves room for nothing but the last bits.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from vscmg.codegen.build import find_compiler
from vscmg.model.scenario import load_scenario

from codegen_support import EXAMPLE_DIR, STRICT, run_checked
from mpc_codegen_support import assert_clean_object, assert_close, build_mpc_c, parse_harness, small_scenario

TOL = 1e-12
CALLS = 4


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """(scenario path, generated folder, its manifest, the example's output, the harness's output)."""
    base = tmp_path_factory.mktemp("mpc-c")
    scn = small_scenario(base, duration=2.0)
    gen, harness = build_mpc_c(scn, base, CALLS)
    example = json.loads(run_checked([str(gen / "build" / "mpc_example")]).stdout)
    manifest = json.loads((gen / "vscmg_manifest.json").read_text())
    return scn, gen, manifest, example, harness


def _parse(text: str) -> dict[str, np.ndarray]:
    return parse_harness(text)


def _close(got, want, what):
    assert_close(got, want, what, TOL)


@pytest.fixture(scope="module")
def functions(built):
    from vscmg.codegen.cli import mpc_code
    from vscmg.model.build import build_model

    scn = load_scenario(built[0])
    return mpc_code(scn, build_model(scn.spacecraft), "vscmg")


def test_the_api_checks_its_calls(built):
    text = built[4]
    for check in ("step before init", "short work", "short plan", "null", "non-finite x0", "non-finite x",
                  "plan unchanged", "interleaved"):
        assert f"{check}: ok" in text, text


def test_compiled_calls_equal_casadi_call_for_call(built, functions):
    """The warm-up, then CALLS calls of the closed loop (the generated model as the plant between them),
    each redone in CasADi's VM from the state the C sampled and the plan CasADi carried: torques, plan,
    status and the QP's numbers."""
    got = _parse(built[4])
    code = functions
    nX, nXU = code.nx * (code.N + 1), code.nx * (code.N + 1) + code.nu * code.N
    x0 = got["x 0"]
    X, U, Y = (np.array(v) for v in code.warm_up(x0))
    _close(got["plan0"][:nX], X, "warm-up X")
    _close(got["plan0"][nX:nXU], U, "warm-up U")
    assert got["plan0"][nXU:].size == Y.size
    statuses = []
    for k in range(CALLS):
        out = [np.array(v) for v in code.step(got[f"x {k}"], X, U, float(k), Y)]
        u, X, U, status, mu, infeasibility, cost = out[:7]
        Y = out[10]
        _close(got[f"u {k}"], u, f"call {k}: u")
        _close(got[f"plan {k}"][:nX], X, f"call {k}: X_next")
        _close(got[f"plan {k}"][nX:nXU], U, f"call {k}: U_next")
        if Y.size:
            _close(got[f"plan {k}"][nXU:], Y, f"call {k}: Y_next")
        info = got[f"info {k}"]
        assert info[0] == status.item() and info[4] == k + 1
        _close(info[1:4], [mu.item(), infeasibility.item(), cost.item()], f"call {k}: mu, infeasibility, cost")
        statuses.append(int(info[0]))
    assert statuses and all(s in (0, 1) for s in statuses)  # no fallback on the reference start


def test_compiled_calls_from_a_given_plan_equal_casadi(built, functions, tmp_path):
    """vscmg_api_mpc_init_plan: started from a plan (here the warm-up's states with half its torques,
    a plan no warm-up gives), CALLS calls of the closed loop equal CasADi's step from the same plan call
    for call; a plan with a NaN or an infinity is refused and leaves the memory as it was (the harness's
    checks). The first torques differ from the warm-up's start by far: the plan is what the calls use."""
    code, got0 = functions, _parse(built[4])
    nX, nXU = code.nx * (code.N + 1), code.nx * (code.N + 1) + code.nu * code.N
    X, U, Y = (np.array(v) for v in code.warm_up(got0["x 0"]))
    U = 0.5 * U
    text = _run_from_plan(built, tmp_path, X, U, Y)
    for check in ("init plan null", "non-finite plan refused", "non-finite plan leaves the plan", "init plan",
                  "closed loop from the plan"):
        assert f"{check}: ok" in text, text
    got = _parse(text)
    for k in range(CALLS):
        out = [np.array(v) for v in code.step(got[f"x {k}"], X, U, float(k), Y)]
        u, X, U, Y = out[0], out[1], out[2], out[10]
        _close(got[f"u {k}"], u, f"call {k}: u")
        _close(got[f"plan {k}"][:nX], X, f"call {k}: X_next")
        _close(got[f"plan {k}"][nX:nXU], U, f"call {k}: U_next")
        if Y.size:
            _close(got[f"plan {k}"][nXU:], Y, f"call {k}: Y_next")
        assert got[f"info {k}"][0] == out[3].item() and got[f"info {k}"][4] == k + 1
    assert np.abs(got["u 0"] - got0["u 0"]).max() > 1e-3 * np.abs(got0["u 0"]).max()


def _run_from_plan(built, tmp_path, X, U, Y, *extra) -> str:
    """The harness's run from the plan (X, U, Y) written to a file (its 4.), with ``extra`` arguments."""
    plan = tmp_path / "plan.txt"
    numbers = np.concatenate([X.ravel(order="F"), U.ravel(order="F"), Y.ravel(order="F")])
    plan.write_text(" ".join(f"{v:.17g}" for v in numbers) + "\n")
    res = subprocess.run([str(built[0].parent / "mpc_harness"), str(plan), *extra], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    return res.stdout


def test_a_given_plan_without_multipliers_needs_none(built, functions, tmp_path):
    """vscmg_api_mpc_init_plan(mem, X, U, NULL), the header's Y = NULL: with Gauss-Newton (ny = 0) there is
    nothing to give. From the warm-up's states and half its torques with Y NULL, CALLS calls of the
    closed loop equal CasADi's step from the same plan call for call (1e-12), and they are the calls
    from the same plan with its (empty) Y given, bit for bit."""
    code, got0 = functions, _parse(built[4])
    assert code.ny == 0
    nXU = code.nx * (code.N + 1) + code.nu * code.N
    X, U, Y = (np.array(v) for v in code.warm_up(got0["x 0"]))
    U = 0.5 * U
    text = _run_from_plan(built, tmp_path, X, U, Y, "null-y")
    for check in ("init plan null y", "null y gives zero multipliers", "closed loop from the plan"):
        assert f"{check}: ok" in text, text
    got, given = _parse(text), _parse(_run_from_plan(built, tmp_path, X, U, Y))
    for k in range(CALLS):
        out = [np.array(v) for v in code.step(got[f"x {k}"], X, U, float(k), Y)]
        u, X, U, Y = out[0], out[1], out[2], out[10]
        _close(got[f"u {k}"], u, f"call {k}: u")
        _close(got[f"plan {k}"][:nXU], np.concatenate([X.ravel(order="F"), U.ravel(order="F")]), f"call {k}: plan")
        assert np.array_equal(got[f"u {k}"], given[f"u {k}"]) and np.array_equal(got[f"plan {k}"], given[f"plan {k}"])


def test_the_example_flies_the_slew_within_the_bounds(built):
    """The example's closed loop (2 s of the 60 deg slew): every period one call, the torques within
    their bounds, no fallback, the attitude error falling from 60 deg and the spacecraft turning
    about b1 (the slew's axis)."""
    scn = load_scenario(built[0])
    cfg, ex = scn.mpc, built[3]
    steps = scn.integrator.steps
    assert ex["first_plan"] == "warm-up"  # no ground plan in a receding scenario's C
    assert ex["steps"] == steps and ex["mpc_calls"] == -(-steps // cfg.steps_per_period)
    assert ex["fallbacks"] == 0 and ex["converged"] + ex["iteration_cap"] == ex["mpc_calls"]
    assert ex["peak_gimbal_torque"] <= cfg.u_g_max and ex["peak_wheel_torque"] <= cfg.u_s_max
    assert ex["attitude_error_deg"]["peak"] == pytest.approx(60.0, abs=1e-9)
    assert ex["attitude_error_deg"]["final"] < 59.0
    w = np.array(ex["omega_BN_B"])
    assert w[0] > 0 and np.abs(w[1:]).max() < 1e-2 * w[0]
    assert ex["torque_integral"] > 0


def test_the_example_equals_the_python_closed_loop(built, functions):
    """The same closed loop in Python (CasADi's VM: the MPC's Functions and the model's rk4_step):
    the example's final state and torque integral to 1e-9 relative (the plant's compensated sum in C
    against plain addition, over 2000 steps and 8 MPC calls)."""
    from vscmg.model.build import build_model, model_initial_state

    scn = load_scenario(built[0])
    model = build_model(scn.spacecraft)
    lay, code, ex = model.layout, functions, built[3]
    x = model_initial_state(model, scn.spacecraft)
    idx = list(code.state_index)
    X, U, Y = (np.array(v) for v in code.warm_up(x[idx]))
    steps, spp, dt = scn.integrator.steps, code.steps_per_period, scn.integrator.dt
    integral, done, k = 0.0, 0, 0
    rk4 = model["rk4_step"]
    while done < steps:
        out = code.step(x[idx], X, U, float(k), Y)
        u, X, U = (np.array(v) for v in out[:3])
        Y = np.array(out[10])
        n = min(spp, steps - done)
        integral += float(np.sum(u ** 2)) * n * dt
        for _ in range(n):
            x = np.array(rk4(x, u, dt)).ravel()
        done, k = done + n, k + 1
    for g in ("sigma_BN", "omega_BN_B", "gammaDot", "Omega"):
        want = x[getattr(lay, g)]
        assert np.abs(np.array(ex[g]) - want).max() <= 1e-9 * np.abs(want).max(), g
    assert ex["torque_integral"] == pytest.approx(integral, rel=1e-9)


@pytest.mark.parametrize("obj", ["vscmg_mpc", "vscmg_api_mpc"])
def test_objects_allocate_nothing_and_hold_no_writable_data(built, obj):
    """The checks of the model's objects (tests/test_codegen_generate.py) on the MPC's: no allocation
    function referred to, no writable symbol, .data and .bss empty."""
    assert_clean_object(built[1] / "build" / f"{obj}.o")


def test_api_compiles_with_the_strictest_flags(built, tmp_path):
    run_checked([find_compiler(), *STRICT, "-Wconversion", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes",
                 "-O1", "-c", "vscmg_api_mpc.c", "-o", str(tmp_path / "m.o")], built[1])


def test_a_writable_static_is_caught(tmp_path):
    """The symbol check fails on an object with a writable static (what it must catch)."""
    from test_codegen_generate import _symbols

    src = tmp_path / "s.c"
    src.write_text("static double memo[4];\ndouble f(double x) { memo[0] += x; return memo[0]; }\n")
    run_checked([find_compiler(), "-std=c99", "-O1", "-c", str(src), "-o", str(tmp_path / "s.o")])
    assert [k for _, k in _symbols(tmp_path / "s.o") if k in "DdBbCGgSsVv"]


def test_the_comparison_catches_another_mpc(built):
    """The same comparison against an MPC with another attitude weight (Q_sigma doubled) fails by far:
    the first call's torques differ by more than 1e-6 of their size."""
    import dataclasses

    from vscmg.codegen.cli import mpc_code
    from vscmg.model.build import build_model

    scn = load_scenario(built[0])
    other = dataclasses.replace(scn, mpc=dataclasses.replace(scn.mpc, Q_sigma=2 * scn.mpc.Q_sigma))
    code = mpc_code(other, build_model(other.spacecraft), "vscmg")
    got = _parse(built[4])
    X, U, Y = (np.array(v) for v in code.warm_up(got["x 0"]))
    u = np.array(code.step(got["x 0"], X, U, 0.0, Y)[0]).ravel()
    assert np.abs(got["u 0"] - u).max() > 1e-6 * np.abs(u).max()


def test_cmake_builds_the_mpc_example_as_make_does(built, tmp_path):
    """CMake's mpc_example (its default flags, no optimisation) prints what the Makefile's (-O1) does,
    bit for bit but the time per call: the same IEEE operations at any optimisation level of C99."""
    gen = built[1]
    run_checked(["cmake", "-S", str(EXAMPLE_DIR), "-B", str(tmp_path / "cb"), f"-DGEN={gen}",
                 f"-DCMAKE_C_COMPILER={find_compiler()}"])
    run_checked(["cmake", "--build", str(tmp_path / "cb"), "-j2", "--target", "mpc_example"])
    a = json.loads(run_checked([str(tmp_path / "cb" / "mpc_example")]).stdout)
    b = dict(built[3])
    a.pop("ms_per_call"), b.pop("ms_per_call")
    assert a == b
