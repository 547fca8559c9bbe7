"""The first plan from the ground in the generated flight C (``[mpc] warm_start`` "slew" or a ``vscmg slew``
file; docs/mpc.md, "Flight C"): ``vscmg codegen`` writes it as constant arrays with their sizes and
``<NAME>_MPC_INIT_GROUND_PLAN``, the example starts from it, and the compiled MPC started from it flies
as mpc/loop.py (CasADi's VM) flies from the same ``warm_start``; with the warm-up nothing of it is written.

The scenario: the small shrinking MPC of tests/mpc_codegen_support.py (the reference pyramid, 5 intervals,
1 RK4 step, 4 QP iterations) on a 2 deg slew about b1 in 5 periods of 0.4 s (what the bounds allow in 2 s:
the 60 deg of the example need 20 s), sampled synchronously (the example samples the whole state at the
period's start), flown 2 s (5 calls). Its plan is vscmg slew's optimum of the MPC's slew (the global
search, IPOPT) written as ``vscmg slew --out`` writes it; both Hessians (the exact one's plan carries its
zero multipliers). Built at -O0 (the build is the test's cost; C99 gives the same IEEE operations at any
level, tests/test_mpc_codegen_compiled.py's CMake check).

Tolerances: 1e-12 of the largest entry for one call of the C against the same call in CasADi's VM (the
same IEEE double operations in the same order, tests/test_mpc_codegen_compiled.py); 1e-9 relative for the
example's closed loop against mpc/loop.py's over 2000 RK4 steps (the C plant's compensated sum against
plain addition, as there), of each state group's largest value over the flight (at the end the rates
are a hundredth of the slew's), with the Gauss-Newton Hessian; 1e-7 with the exact Hessian, whose loop
amplifies the plants' rounding: on this flight its largest difference is 5.2e-9 (the wheel speeds),
against 1.9e-13 for the Gauss-Newton loop on the same plan, 2.8e4 times (tests/test_path_equivalence.py
measures a 600-fold amplification on another flight); each call still equals CasADi's to 1e-12. The
plan's numbers exactly (printed with 17 significant digits, a double's
round trip).
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from vscmg.codegen import Backend
from vscmg.model.scenario import load_scenario

from codegen_support import run_checked
from mpc_codegen_support import assert_close, build_mpc_c, parse_harness, plan_scenario_text

TOL = 1e-12
FLIGHT_RTOL = {"gauss-newton": 1e-9, "exact": 1e-7}  # the example's flight against the loop's (docstring)
CALLS = 5
HESSIANS = ("gauss-newton", "exact")


def _ground_file(folder: Path) -> str:
    """vscmg slew's optimum of the MPC's slew (vscmg.mpc.plan.slew_problem: the problem warm_start = "slew"
    poses), solved by the global search and written as ``vscmg slew --out plan.npz`` writes it; its name."""
    from vscmg.mpc.nlp import MpcFunctions
    from vscmg.mpc.plan import slew_problem
    from vscmg.ocp import MultipleShooting
    from vscmg.ocp.output import write_solution
    from vscmg.ocp.search import global_search

    (folder / "s.toml").write_text(plan_scenario_text(folder, "gauss-newton", '"warm-up"'))
    sc = load_scenario(folder / "s.toml")
    sol = global_search(MultipleShooting(Backend.CASADI), slew_problem(sc, MpcFunctions(sc.spacecraft, sc.mpc)),
                        progress=False)
    assert sol.success
    write_solution(sol, str(folder / "plan.npz"))
    return "plan.npz"


@pytest.fixture(scope="module")
def ground(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mpc-ground")
    return folder, _ground_file(folder)


@pytest.fixture(scope="module", params=HESSIANS)
def built(request, ground):
    """(scenario path, generated folder, the harness's warm-up run, its run from the ground plan, the
    example's output) of the MPC with the Hessian of the param, its warm_start the ground file."""
    folder, name = ground
    base = folder / request.param
    base.mkdir()
    (base / name).write_bytes((folder / name).read_bytes())
    scn = base / "s.toml"
    scn.write_text(plan_scenario_text(base, request.param, f'"{name}"'))
    gen, warm = build_mpc_c(scn, base, CALLS, opt="-O0")
    res = subprocess.run([str(base / "mpc_harness"), "ground"], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    example = json.loads(run_checked([str(gen / "build" / "mpc_example")]).stdout)
    return scn, gen, parse_harness(warm), res.stdout, example


@pytest.fixture(scope="module")
def python_loop(built):
    """mpc/loop.py's flight of the same scenario on CasADi's VM (the MPC's Functions and the model's
    rk4_step), from the same warm_start: (the loop, its result)."""
    from vscmg.mpc.loop import MpcLoop

    loop = MpcLoop(load_scenario(built[0]))
    return loop, loop.run()


def test_the_compiled_mpc_from_the_generated_plan_flies_as_the_python_loop(built, python_loop):
    """The memory started by VSCMG_MPC_INIT_GROUND_PLAN holds the plan mpc/loop.py starts from (the file's,
    resampled and checked by vscmg.mpc.plan), its multipliers zero; the first call's torques are the
    loop's first call's (1e-12), each later call equals CasADi's step from the state the C sampled
    (1e-12), and the example, started from the same generated plan, ends where the loop ends (final
    state and torque integral, FLIGHT_RTOL relative)."""
    scn, gen, _, text, example = built
    loop, res = python_loop
    for check in ("init ground plan", "the memory holds the ground plan", "closed loop from the plan"):
        assert f"{check}: ok" in text, text
    got = parse_harness(text)
    plan = loop.first_plan
    assert plan is not None and plan.source.endswith("plan.npz")
    nY = plan.Y.size
    assert (nY > 0) == (load_scenario(scn).mpc.hessian.value == "exact")
    want = np.concatenate([plan.X.ravel(order="F"), plan.U.ravel(order="F"), np.zeros(nY)])
    assert np.array_equal(got["ground plan"], want)
    assert_close(got["u 0"], res.mpc["u"][0], "call 0: u against mpc/loop.py's", TOL)
    X, U, Y = plan.X, plan.U, plan.Y
    step = loop.functions.step()
    for k in range(CALLS):
        out = [np.array(v) for v in step(got[f"x {k}"], X, U, float(k), Y)]
        X, U, Y = out[1], out[2], out[10]
        assert_close(got[f"u {k}"], out[0], f"call {k}: u", TOL)
        assert_close(got[f"plan {k}"], np.concatenate([X.ravel(order="F"), U.ravel(order="F"), Y.ravel(order="F")]),
                     f"call {k}: the plan kept", TOL)
        assert got[f"info {k}"][0] == out[3].item() and got[f"info {k}"][0] in (0, 1)
    assert example["first_plan"] == "ground" and example["mpc_calls"] == CALLS == res.summary()["mpc"]["calls"] - 1
    lay = loop.plant.layout
    rtol = FLIGHT_RTOL[load_scenario(scn).mpc.hessian.value]
    for g in ("sigma_BN", "omega_BN_B", "gammaDot", "Omega"):
        want, scale = res.x[-1, getattr(lay, g)], np.abs(res.x[:, getattr(lay, g)]).max()
        assert np.abs(np.array(example[g]) - want).max() <= rtol * scale, g
    assert example["torque_integral"] == pytest.approx(res.summary()["torque_integral"], rel=rtol)


def test_the_first_call_starts_from_the_ground_plan_not_the_warm_up(built, python_loop):
    """The first call from the generated plan is not the first call from the warm-up (the same compiled
    MPC through vscmg_api_mpc_init): on this short, easy slew the warm-up's 3 SQP iterations end near the
    same optimum (the torques within about 3e-4 of their size; asked: beyond 1e-5), far beyond the 1e-12
    the comparisons above hold: had the harness started from the warm-up, they would fail (the
    example started from it misses mpc/loop.py's end state by 8e-7 of its size). The ground plan's
    flight costs about the plan's torque cost (within 10 %: the MPC keeps to the optimum it was
    given)."""
    _, _, warm, text, example = built
    u_ground, u_warm = parse_harness(text)["u 0"], warm["u 0"]
    assert np.abs(u_ground - u_warm).max() > 1e-5 * np.abs(u_ground).max()
    loop = python_loop[0]
    assert example["torque_integral"] == pytest.approx(loop.first_plan.cost, rel=0.1)


def _generated(scn: Path, hessian: str, warm_start: str) -> dict[str, str]:
    """The files ``vscmg codegen`` writes for the scenario with this Hessian and warm_start (in memory)."""
    from vscmg.codegen.cli import mpc_code
    from vscmg.codegen.generate import Options, render
    from vscmg.model.build import build_model

    scn.write_text(plan_scenario_text(scn.parent, hessian, warm_start))
    sc = load_scenario(scn)
    model = build_model(sc.spacecraft)
    return render(model, Options("vscmg", jacobians=False), sc, mpc=mpc_code(sc, model, "vscmg", Backend.CASADI))


PLAN_PARTS = (
    re.compile(r"\n/\* ---- written by vscmg: the first call's plan made on the ground .*?\n};\n(?=\Z)", re.S),
    re.compile(r" \*\n \* GROUND PLAN .*?\(vscmg_api_mpc_init\)\.\n", re.S),
    re.compile(r"/\* the first call's plan made on the ground .*?\n#define VSCMG_MPC_INIT_GROUND_PLAN\(mem\) \\\n"
               r"[^\n]*\n", re.S),
)


@pytest.mark.parametrize("hessian", HESSIANS)
def test_the_warm_up_writes_what_it_wrote_and_a_plan_adds_only_itself(ground, tmp_path, hessian):
    """With warm_start = "warm-up" the generated C has no plan (no VSCMG_MPC_HAS_PLAN, no array); with the
    ground file, the files are the warm-up's with the plan's parts added and nothing else changed (the
    same Functions, sizes and work), the manifest naming the plan and its digest; another plan (the
    same file with one torque changed) gives other arrays and another digest: what decides the
    generated text holds the plan."""
    folder, name = ground
    z = dict(np.load(folder / name))
    (tmp_path / name).write_bytes((folder / name).read_bytes())
    scn = tmp_path / "s.toml"
    warm = _generated(scn, hessian, '"warm-up"')
    assert not any("HAS_PLAN" in t or "mpc_plan_" in t for t in warm.values())
    with_plan = _generated(scn, hessian, f'"{name}"')
    assert sorted(with_plan) == sorted(warm)
    for f in ("vscmg_mpc.c", "vscmg_mpc.h"):
        stripped = with_plan[f]
        for part in PLAN_PARTS:
            stripped = part.sub("", stripped, count=1)
        assert stripped == warm[f], f
    h, c = with_plan["vscmg_mpc.h"], with_plan["vscmg_mpc.c"]
    ny = int(re.search(r"#define VSCMG_MPC_NY (\d+)", h).group(1))
    sizes = {k: int(re.search(rf"#define VSCMG_MPC_PLAN_{k}_SIZE (\d+)", h).group(1)) for k in "XUY"}
    assert sizes == {"X": 18 * 6, "U": 8 * 5, "Y": ny * 6} and "#define VSCMG_MPC_HAS_PLAN 1" in h
    assert ("vscmg_mpc_plan_Y[" in c) == (ny > 0) == (hessian == "exact")
    others = {k: v for k, v in with_plan.items() if k not in ("vscmg_mpc.c", "vscmg_mpc.h", "vscmg_manifest.json")}
    assert others == {k: v for k, v in warm.items() if k in others}
    m_plan, m_warm = (json.loads(d["vscmg_manifest.json"])["mpc"] for d in (with_plan, warm))
    assert m_plan.pop("plan")["from"] == name and m_plan == m_warm
    z["u"] = z["u"].copy()
    z["u"][2, 0] *= 0.5
    np.savez(tmp_path / name, **z)
    other = _generated(scn, hessian, f'"{name}"')
    assert other["vscmg_mpc.c"] != with_plan["vscmg_mpc.c"]
    digests = [json.loads(d["vscmg_manifest.json"])["mpc"]["plan"]["sha256"] for d in (other, with_plan)]
    assert digests[0] != digests[1]


def test_slew_generates_the_plan_the_simulator_starts_from(tmp_path):
    """warm_start = "slew": vscmg codegen solves the ground slew before writing anything, and its plan is
    the one mpc/loop.py starts from (the same search of the same NLP: 1e-9 of each array's scale)."""
    from vscmg.codegen.cli import mpc_code
    from vscmg.model.build import build_model
    from vscmg.mpc.loop import MpcLoop

    scn = tmp_path / "s.toml"
    scn.write_text(plan_scenario_text(tmp_path, "gauss-newton", '"slew"'))
    sc = load_scenario(scn)
    code = mpc_code(sc, build_model(sc.spacecraft), "vscmg", Backend.CASADI)
    want = MpcLoop(sc).first_plan
    assert code.plan.source == "slew" and code.plan.cost == pytest.approx(want.cost, rel=1e-9)
    for a, b in ((code.plan.X, want.X), (code.plan.U, want.U)):
        assert a.shape == b.shape and np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max())


def test_codegen_refuses_a_bad_plan_file_before_writing(tmp_path, ground):
    """A plan file of another slew is refused as vscmg simulate refuses it (one line naming the scenario,
    mpc.warm_start and the file; exit 2), the output folder not created."""
    from cli_support import run_main

    folder, name = ground
    z = dict(np.load(folder / name))
    z["t"] = z["t"] * 1.5  # another end time
    np.savez(tmp_path / "other.npz", **z)
    scn = tmp_path / "s.toml"
    scn.write_text(plan_scenario_text(tmp_path, "gauss-newton", '"other.npz"'))
    out = tmp_path / "gen"
    status, stdout, stderr = run_main(["codegen", str(scn), "-o", str(out), "--no-jacobians"])
    assert status == 2 and len(stderr.strip().splitlines()) == 1, (status, stderr)
    assert str(scn) in stderr and "mpc.warm_start" in stderr and "other.npz" in stderr and "the MPC's ends at" in stderr
    assert not out.exists()


def test_codegen_stops_on_a_ground_slew_without_a_solution(tmp_path, monkeypatch):
    """A ground slew the search cannot solve stops vscmg codegen before anything is written: one line
    naming the scenario and the key, exit status 1. (The search itself is replaced, as in
    tests/test_mpc_plan.py.)"""
    import types

    import vscmg.ocp.search

    from cli_support import run_main

    failed = types.SimpleNamespace(diagnosis="infeasible: these limits need at least 9.9 s", success=False,
                                   status="Infeasible_Problem_Detected")
    monkeypatch.setattr(vscmg.ocp.search, "global_search", lambda *a, **k: failed)
    scn = tmp_path / "s.toml"
    scn.write_text(plan_scenario_text(tmp_path, "gauss-newton", '"slew"'))
    out = tmp_path / "gen"
    status, stdout, stderr = run_main(["codegen", str(scn), "-o", str(out), "--no-jacobians"])
    assert status == 1 and len(stderr.strip().splitlines()) == 1, (status, stderr)
    assert str(scn) in stderr and "mpc.warm_start" in stderr and "at least 9.9 s" in stderr
    assert not out.exists()
