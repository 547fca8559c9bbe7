"""The MPC's first plan from the ground (``[mpc] warm_start``, vscmg.mpc.plan): started from vscmg slew's
optimum of the same slew, the seed3 shrinking flight costs about the optimum (its warm-up alone ends in
another basin); "slew" poses the same problem as the slew problem file; a solution file is resampled onto
the MPC's intervals; bad input is refused (one line, exit 2) before anything is flown.

The optimum is vscmg slew's global search of examples/problems/seed3_slew30.toml solved here (IPOPT),
never a number of the MPC's own.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from vscmg.codegen import Backend
from vscmg.model.build import build_model, model_initial_state
from vscmg.model.mpc_table import WarmStart
from vscmg.model.scenario import load_scenario
from vscmg.mpc.loop import MpcLoop, simulate_mpc
from vscmg.mpc.nlp import prediction_spacecraft
from vscmg.mpc.plan import resample
from vscmg.ocp import MultipleShooting, load_problem
from vscmg.ocp.output import write_solution
from vscmg.ocp.search import global_search

from cli_support import assert_simulate_refuses
from toml_edit import edit

ROOT = Path(__file__).resolve().parents[1]
SEED3 = (ROOT / "examples" / "mpc" / "seed3_slew30_shrinking.toml").read_text()
RECEDING = (ROOT / "examples" / "mpc" / "seed3_slew30_receding.toml").read_text()
PROBLEM = ROOT / "examples" / "problems" / "seed3_slew30.toml"


def _scenario(folder: Path, text: str, name: str = "seed3.toml"):
    f = folder / name
    f.write_text(text)
    return load_scenario(f)


@pytest.fixture(scope="module")
def ground(tmp_path_factory):
    """vscmg slew's optimum (the global search, compiled) of examples/problems/seed3_slew30.toml, the
    problem examples/mpc/seed3_slew30_shrinking.toml re-solves in flight, written as ``vscmg slew --out
    seed3.npz`` writes it: (the solution, its folder)."""
    sol = global_search(MultipleShooting(Backend.COMPILED), load_problem(PROBLEM), progress=False)
    assert sol.success
    folder = tmp_path_factory.mktemp("ground")
    write_solution(sol, str(folder / "seed3.npz"))
    write_solution(sol, str(folder / "seed3.csv"))
    return sol, folder


@pytest.fixture(scope="module")
def flown(ground):
    sol, folder = ground
    sc = _scenario(folder, edit(SEED3, "mpc", "warm_start", '"seed3.npz"'))
    return sc, simulate_mpc(sc, "compiled")


def test_from_the_ground_optimum_the_flight_costs_about_the_optimum(ground, flown):
    """The seed3 shrinking MPC started from vscmg slew's optimum (read from its file): the flown torque
    integral within 1.15 times the optimum's (the issue's floor for the reference slew), settled to
    0.01 deg within 2 s of the 30 s end time, no bound exceeded on any RK4 step of the flight (the
    prediction's 2 % margin inside the gimbal-rate bound the optimum rides), no call fell back; its first
    plan is the file's, its torque cost the optimum's."""
    sol, _ = ground
    sc, res = flown
    s = res.summary()
    assert s["mpc"]["first_plan"]["cost"] == pytest.approx(sol.objective, rel=1e-9)
    assert s["torque_integral"] <= 1.15 * sol.objective, (s["torque_integral"], sol.objective)
    assert s["settled_s"] is not None and s["settled_s"] <= sc.mpc.end_time + 2.0
    assert all(v == 0.0 for v in s["bound_excess"].values()), s["bound_excess"]
    assert s["peak_gammaDot"] > 0.95 * sc.mpc.gammaDot_max  # the bound is met on this slew
    assert s["mpc"]["fallback"] == 0
    assert res.mpc["cpu_s"][0] < 0.1 * np.sum(res.mpc["cpu_s"])  # no warm-up in the first call


def test_the_warm_up_alone_ends_in_another_basin(ground, flown):
    """What the key is for: the same MPC from its warm-up (60 SQP iterations from the constant guess)
    misses the floor the flight from the ground optimum meets: its torque integral is beyond 1.15 times
    the optimum's (the real-time iterations stay in the basin the warm-up ends in)."""
    sol, folder = ground
    res = simulate_mpc(_scenario(folder, SEED3, "warm_up.toml"), "compiled")
    warm = res.summary()["torque_integral"]
    assert warm > 1.15 * sol.objective, (warm, sol.objective)
    assert warm > flown[1].summary()["torque_integral"]


def test_slew_poses_the_problem_of_the_slew_file(ground, flown):
    """warm_start = "slew" solves, from the [mpc] table, the problem examples/problems/seed3_slew30.toml
    states: its plan is the file's (the same search on the same NLP, 1e-9 of each entry's scale)."""
    sol, folder = ground
    by_file = MpcLoop(flown[0], compiled=True).first_plan
    sc = _scenario(folder, edit(SEED3, "mpc", "warm_start", '"slew"'), "slew.toml")
    assert sc.mpc.warm_start is WarmStart.SLEW
    solved = MpcLoop(sc, compiled=True).first_plan
    assert solved.cost == pytest.approx(sol.objective, rel=1e-9)
    for a, b in ((solved.X, by_file.X), (solved.U, by_file.U)):
        assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max())


def test_the_csv_file_gives_the_npz_files_plan(ground, flown):
    """vscmg slew --out writes either; the CSV's numbers (17 significant digits) are the NPZ's."""
    from vscmg.mpc.nlp import MpcFunctions
    from vscmg.mpc.plan import read_plan

    sol, folder = ground
    sc = flown[0]
    mf = MpcFunctions(sc.spacecraft, sc.mpc)
    a, b = read_plan(sc, mf, str(folder / "seed3.npz")), read_plan(sc, mf, str(folder / "seed3.csv"))
    assert np.array_equal(a.X, b.X) and np.array_equal(a.U, b.U) and a.cost == b.cost


def test_a_solution_on_another_grid_is_resampled():
    """Nodes at other times are interpolated, torques averaged over each MPC interval: a torque
    history of 2N intervals gives on N the mean of each pair, its integral kept; on the same grid the
    solution itself."""
    t = np.linspace(0.0, 3.0, 21)
    x = np.column_stack([np.sin(t), t ** 2])
    u = np.column_stack([np.arange(20.0), -np.arange(20.0) ** 2])
    tau = np.linspace(0.0, 3.0, 11)
    xs, us = resample(t, x, u, tau)
    assert np.allclose(xs, x[::2], rtol=0, atol=1e-15)
    assert np.allclose(us, 0.5 * (u[0::2] + u[1::2]), rtol=1e-14)
    assert np.sum(us, axis=0) * 0.3 == pytest.approx(np.sum(u, axis=0) * 0.15, rel=1e-14)
    same = resample(t, x, u, t)
    assert np.array_equal(same[0], x) and np.array_equal(same[1], u)


# ------------------------------------------------------------------------------- bad input

SMALL = edit(edit(edit(SEED3, "mpc", "intervals", "10"), "mpc", "hold_intervals", "2"), "integrator", "duration", "3.0")
"""The seed3 MPC on 10 intervals (a 3 s slew): its Functions build in seconds; a plan file's content is
checked before anything is compiled or flown."""


def _plan_file(folder: Path, name: str, **change) -> str:
    """A plan of SMALL's slew in vscmg slew --out's npz layout (nodes at rest from the start, the attitude
    moving to the target, no torque: it passes every check), with ``change`` applied; its name."""
    sc = load_scenario(_write(folder, "probe.toml", SMALL))
    cfg, sp = sc.mpc, prediction_spacecraft(sc.spacecraft)
    model = build_model(sp)
    lay = model.layout
    N = cfg.intervals
    t = cfg.period * np.arange(N + 1)
    x = np.tile(model_initial_state(model, sp), (N + 1, 1))
    x[:, lay.sigma_BN] = np.linspace(x[0, lay.sigma_BN], cfg.sigma_RN, N + 1)
    u = np.zeros((N, lay.nu))
    arrays = {"t": t, "x": x, "u": u, "state_names": np.array(lay.state_names()),
              "control_names": np.array(lay.control_names())}
    for k, f in change.items():
        arrays[k] = f(arrays[k], lay)
    np.savez(folder / name, **arrays)
    return name


def _write(folder: Path, name: str, text: str) -> Path:
    (folder / name).write_text(text)
    return folder / name


def _set(k, v):
    def f(a, lay):
        a = a.copy()
        a[k] = v
        return a
    return f


def _refuses(tmp_path, name, text, *words):
    assert_simulate_refuses(tmp_path, name, text, "mpc.warm_start", *words)


@pytest.mark.parametrize("value, words", [
    ('"warmup"', "unknown warm start"), ("1", "expected a string"), ('""', "unknown warm start"),
    ('"plan.txt"', "unknown warm start"), ('"absent.npz"', "not found"), ('"folder.npz"', "directory"),
])
def test_a_bad_word_or_path_is_refused(tmp_path, value, words):
    (tmp_path / "folder.npz").mkdir()
    _refuses(tmp_path, "bad", edit(SMALL, "mpc", "warm_start", value), words)


def test_the_receding_form_has_no_ground_plan(tmp_path):
    for value in ('"slew"', '"plan.npz"'):
        (tmp_path / "plan.npz").write_bytes(b"")
        _refuses(tmp_path, "receding", edit(RECEDING, "mpc", "warm_start", value), "shrinking")


def test_a_slew_that_cannot_be_posed_is_refused(tmp_path):
    """One interval cannot meet the 9 end conditions of 3 devices with 6 torques: refused as the slew
    problem refuses it, under the MPC's key."""
    text = edit(edit(SMALL, "mpc", "intervals", "1"), "mpc", "hold_intervals", "1")
    _refuses(tmp_path, "one", edit(text, "mpc", "warm_start", '"slew"'), "slew.intervals", "at least 2")


BAD_FILES = {
    "end_time": ({"t": lambda a, lay: a * 31.0 / 30.0}, "the MPC's ends at"),
    "start": ({"x": lambda a, lay: _set((0, lay.gammaDot.start), 0.1)(a, lay)}, "another start"),
    "target": ({"x": lambda a, lay: _set((-1, lay.sigma_BN.start), 0.2)(a, lay)}, "another target"),
    "gimbal_torque": ({"u": _set((3, 0), 1.5)}, "mpc.u_g_max"),
    "wheel_torque": ({"u": _set((3, 5), -0.2)}, "mpc.u_s_max"),
    "gimbal_rate": ({"x": lambda a, lay: _set((4, lay.gammaDot.start + 1), 0.6)(a, lay)}, "mpc.gammaDot_max"),
    "wheel_band": ({"x": lambda a, lay: _set((4, lay.Omega.start), 300.0)(a, lay)}, "band"),
    "another_spacecraft": ({"state_names": lambda a, lay: a[:-1], "x": lambda a, lay: a[:, :-1]}, "another spacecraft"),
    "non_finite": ({"u": _set((2, 1), math.nan)}, "NaN"),
    "unequal_sizes": ({"t": lambda a, lay: a[:-1]}, "not the nodes"),
    "no_torques": ({"u": lambda a, lay: a[:0]}, "not the nodes"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_a_plan_file_of_another_slew_is_refused(tmp_path, case):
    change, words = BAD_FILES[case]
    name = _plan_file(tmp_path, "plan.npz", **change)
    _refuses(tmp_path, case, edit(SMALL, "mpc", "warm_start", f'"{name}"'), "plan.npz", words)


def test_a_file_that_is_no_solution_is_refused(tmp_path):
    (tmp_path / "junk.npz").write_bytes(b"not a zip archive")
    _refuses(tmp_path, "junk", edit(SMALL, "mpc", "warm_start", '"junk.npz"'), "not a readable .npz")
    (tmp_path / "table.csv").write_text("a,b\n1,2\n")
    _refuses(tmp_path, "csv", edit(SMALL, "mpc", "warm_start", '"table.csv"'), "not the node table")
    np.savez(tmp_path / "other.npz", t=np.zeros(3))
    _refuses(tmp_path, "other", edit(SMALL, "mpc", "warm_start", '"other.npz"'), "has no x, u")


def test_the_checked_plan_file_is_accepted(tmp_path):
    """The probe plan itself passes every check (what the cases above break one at a time): its plan is
    its nodes in the prediction state's layout."""
    name = _plan_file(tmp_path, "plan.npz")
    sc = load_scenario(_write(tmp_path, "ok.toml", edit(SMALL, "mpc", "warm_start", f'"{name}"')))
    from vscmg.mpc.nlp import MpcFunctions
    from vscmg.mpc.plan import read_plan

    mf = MpcFunctions(sc.spacecraft, sc.mpc)
    plan = read_plan(sc, mf, sc.mpc.warm_start_file)
    z = np.load(tmp_path / name)
    assert np.array_equal(plan.X, z["x"][:, list(mf.states)].T) and np.array_equal(plan.U, z["u"].T)
    assert plan.cost == 0.0


def test_vscmg_simulate_says_where_the_first_plan_came_from(tmp_path):
    """--json: mpc.first_plan names the file and the plan's torque cost; the summary prints it."""
    import json

    from cli_support import run_main

    name = _plan_file(tmp_path, "plan.npz")
    text = edit(edit(SMALL, "mpc", "warm_start", f'"{name}"'), "integrator", "duration", "0.6")
    f = _write(tmp_path, "ok.toml", text)
    status, out, err = run_main(["simulate", str(f), "--backend", "casadi", "--json", "--no-progress"])
    assert status == 0, err
    s = json.loads(out)
    assert s["mpc"]["first_plan"] == {"from": str(tmp_path / name), "cost": 0.0} and s["mpc"]["calls"] == 3
    status, out, err = run_main(["simulate", str(f), "--backend", "casadi", "--no-progress"])
    assert status == 0 and f"first plan: {tmp_path / name} (0 N^2 m^2 s)" in out, out + err


def test_a_ground_slew_without_a_solution_stops_the_run(tmp_path, monkeypatch):
    """A ground slew the search cannot solve (its diagnosis, as vscmg slew reports it) stops the run before
    the flight: one line naming the scenario and the key, exit status 1, nothing written. (The search
    itself is replaced: a real infeasible search of the seed3 slew takes a minute.)"""
    import types

    import vscmg.ocp.search

    from cli_support import run_main

    failed = types.SimpleNamespace(diagnosis="infeasible: these limits need at least 41.2 s", success=False,
                                   status="Infeasible_Problem_Detected")
    monkeypatch.setattr(vscmg.ocp.search, "global_search", lambda *a, **k: failed)
    f = _write(tmp_path, "slew.toml", edit(SMALL, "mpc", "warm_start", '"slew"'))
    out = tmp_path / "traj.csv"
    status, stdout, stderr = run_main(["simulate", str(f), "--backend", "casadi", "--out", str(out), "--no-progress"])
    assert status == 1 and stdout == "" and len(stderr.strip().splitlines()) == 1, (status, stderr)
    assert str(f) in stderr and "mpc.warm_start" in stderr and "at least 41.2 s" in stderr
    assert not out.exists()
