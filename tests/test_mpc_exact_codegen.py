"""The exact-Hessian MPC's generated C (hessian = "exact"), compiled: through the C API it equals
CasADi's evaluation of the same Functions call for call, the multipliers it carries in the memory
included, and its objects allocate nothing and hold no writable data.

The small MPC of tests/mpc_codegen_support.py with the exact Hessian, built as
tests/test_mpc_codegen_compiled.py builds the Gauss-Newton one (the example's ``make mpc`` at -O1, the
harness tests/c/mpc_harness.c). Tolerance: 1e-12 of each output's largest entry, as there (the same IEEE
operations in the same order).
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from vscmg.model.scenario import load_scenario

from mpc_codegen_support import assert_clean_object, assert_close, build_mpc_c, parse_harness, small_scenario

TOL = 1e-12
CALLS = 4


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """(scenario path, generated folder, the harness's output)."""
    base = tmp_path_factory.mktemp("mpc-exact-c")
    scn = small_scenario(base, duration=2.0)
    scn.write_text(scn.read_text().replace("[mpc]\n", '[mpc]\nhessian = "exact"\n', 1))
    gen, harness = build_mpc_c(scn, base, CALLS)
    return scn, gen, harness


def _parse(text: str) -> dict[str, np.ndarray]:
    return parse_harness(text)


def _close(got, want, what):
    assert_close(got, want, what, TOL)


def test_the_compiled_exact_mpc_equals_casadi_call_for_call(built):
    """The warm-up, then CALLS calls of the closed loop: torques, the plan and its multipliers Y (which
    the memory carries from call to call), status and the QP's numbers. The multipliers are not zero
    (the check would pass trivially on an MPC that carried none)."""
    from vscmg.codegen.cli import mpc_code
    from vscmg.model.build import build_model

    scn = load_scenario(built[0])
    code = mpc_code(scn, build_model(scn.spacecraft), "vscmg")
    got = _parse(built[2])
    nX, nU = code.nx * (code.N + 1), code.nu * code.N
    assert code.ny > code.nx  # [pi_k; nu_k]: the gap's and the rows' multipliers
    X, U, Y = (np.array(v) for v in code.warm_up(got["x 0"]))
    plan = got["plan0"]
    _close(plan[:nX], X, "warm-up X")
    _close(plan[nX:nX + nU], U, "warm-up U")
    _close(plan[nX + nU:], Y, "warm-up Y")
    assert np.abs(Y).max() > 0
    for k in range(CALLS):
        out = [np.array(v) for v in code.step(got[f"x {k}"], X, U, float(k), Y)]
        u, X, U, status, mu, infeasibility, cost = out[:7]
        Y = out[10]
        _close(got[f"u {k}"], u, f"call {k}: u")
        plan = got[f"plan {k}"]
        _close(plan[:nX], X, f"call {k}: X_next")
        _close(plan[nX:nX + nU], U, f"call {k}: U_next")
        _close(plan[nX + nU:], Y, f"call {k}: Y_next")
        info = got[f"info {k}"]
        assert info[0] == status.item() and info[0] in (0, 1)
        _close(info[1:4], [mu.item(), infeasibility.item(), cost.item()], f"call {k}: mu, infeasibility, cost")


def test_the_compiled_exact_mpc_from_a_given_plan_equals_casadi(built, tmp_path):
    """vscmg_api_mpc_init_plan with multipliers (the warm-up's X and Y, half its torques): CALLS calls
    from it equal CasADi's step from the same plan, Y included (the memory takes the given Y: the calls
    would differ from the first on with another); a non-finite plan is refused (the harness's checks)."""
    from vscmg.codegen.cli import mpc_code
    from vscmg.model.build import build_model

    scn = load_scenario(built[0])
    code = mpc_code(scn, build_model(scn.spacecraft), "vscmg")
    X, U, Y = (np.array(v) for v in code.warm_up(_parse(built[2])["x 0"]))
    U = 0.5 * U
    assert np.abs(Y).max() > 0
    plan = tmp_path / "plan.txt"
    numbers = np.concatenate([X.ravel(order="F"), U.ravel(order="F"), Y.ravel(order="F")])
    plan.write_text(" ".join(f"{v:.17g}" for v in numbers) + "\n")
    res = subprocess.run([str(built[0].parent / "mpc_harness"), str(plan)], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    for check in ("non-finite plan refused", "non-finite plan leaves the plan", "init plan", "closed loop from the plan"):
        assert f"{check}: ok" in res.stdout, res.stdout
    got = _parse(res.stdout)
    _calls_equal(code, got, X, U, Y)


def test_a_given_plan_without_multipliers_starts_them_at_zero(built, tmp_path):
    """vscmg_api_mpc_init_plan(mem, X, U, NULL) with the exact Hessian: the header promises zero
    multipliers (what a plan from the ground has). Over a memory holding the warm-up's non-zero
    multipliers, the plan's X and U are taken and its Y is zero (the harness's checks), and CALLS calls
    from it equal CasADi's step from (X, U, Y = 0) call for call (1e-12); they are not the calls from the
    multipliers the memory held or the file gave (the warm-up's: the first torques differ by far)."""
    from vscmg.codegen.cli import mpc_code
    from vscmg.model.build import build_model

    scn = load_scenario(built[0])
    code = mpc_code(scn, build_model(scn.spacecraft), "vscmg")
    X, U, Y_warm = (np.array(v) for v in code.warm_up(_parse(built[2])["x 0"]))
    U = 0.5 * U
    plan = tmp_path / "plan.txt"
    numbers = np.concatenate([X.ravel(order="F"), U.ravel(order="F"), Y_warm.ravel(order="F")])
    plan.write_text(" ".join(f"{v:.17g}" for v in numbers) + "\n")
    res = subprocess.run([str(built[0].parent / "mpc_harness"), str(plan), "null-y"], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    for check in ("init plan null y", "null y gives zero multipliers", "closed loop from the plan"):
        assert f"{check}: ok" in res.stdout, res.stdout
    got = _parse(res.stdout)
    assert got["multipliers before"][0] > 0  # the memory held multipliers: the zero check can fail
    u_warm = np.array(code.step(got["x 0"], X, U, 0.0, Y_warm)[0]).ravel()
    Y = np.zeros_like(Y_warm)
    _calls_equal(code, got, X, U, Y)
    assert np.abs(got["u 0"] - u_warm).max() > 1e-3 * np.abs(u_warm).max()


def test_the_exact_mpc_objects_allocate_nothing_and_hold_no_writable_data(built):
    """As the Gauss-Newton MPC's (tests/test_mpc_codegen_compiled.py): no allocation or I/O function
    referred to, no writable symbol, .data and .bss empty."""
    assert_clean_object(built[1] / "build" / "vscmg_mpc.o")


def _calls_equal(code, got: dict, X, U, Y) -> None:
    """The harness's CALLS calls from the plan (X, U, Y) equal CasADi's step call for call (1e-12): the
    torques and the plan each call keeps."""
    nX, nU = code.nx * (code.N + 1), code.nu * code.N
    for k in range(CALLS):
        out = [np.array(v) for v in code.step(got[f"x {k}"], X, U, float(k), Y)]
        u, X, U, Y = out[0], out[1], out[2], out[10]
        _close(got[f"u {k}"], u, f"call {k}: u")
        _close(got[f"plan {k}"][:nX], X, f"call {k}: X_next")
        _close(got[f"plan {k}"][nX:nX + nU], U, f"call {k}: U_next")
        _close(got[f"plan {k}"][nX + nU:], Y, f"call {k}: Y_next")
