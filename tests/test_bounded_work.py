"""Bounded work: what cannot finish or cannot fit is refused before it starts, with the estimate in the
message (exit status 2), instead of growing memory until the machine gives out."""

from __future__ import annotations

import resource
import time
from pathlib import Path

import pytest

from cli_support import assert_refused, run_main
from conftest import scenario_path
from ocp_common import PROBLEM
from toml_edit import edit

from vscmg.sim import budget

SCENARIO = scenario_path("balanced_wheels")


def test_a_tiny_step_is_refused_with_the_step_count(tmp_path):
    f = tmp_path / "tiny.toml"
    f.write_text(edit(SCENARIO.read_text(), "integrator", "dt", "1e-300"))
    t0 = time.perf_counter()
    status, out, err = run_main(["simulate", str(f), "--backend", "casadi", "--no-progress"])
    assert_refused(status, out, err, str(f), "integrator.dt", "1e+300 RK4 steps", "more than the 1e+10")
    assert time.perf_counter() - t0 < 30  # refused up front (it used to run until memory ran out)


def test_a_trajectory_file_larger_than_the_disk_is_refused_before_the_run(tmp_path):
    # 1e9 steps logged at every step: about 800 GB of CSV (memory stays bounded: the run streams)
    f = tmp_path / "long.toml"
    f.write_text(edit(SCENARIO.read_text(), "integrator", "duration", "1e6"))
    out = tmp_path / "t.csv"
    t0 = time.perf_counter()
    status, stdout, err = run_main(["simulate", str(f), "--backend", "casadi", "--no-progress", "--out", str(out)])
    assert_refused(status, stdout, err, str(out), "--out", "1000000000 steps logged every 1", "GB", "free there")
    assert time.perf_counter() - t0 < 30 and not out.exists()


def test_the_file_estimate_follows_the_disk(monkeypatch, tmp_path):
    from vscmg.model.scenario import load_scenario
    from vscmg.model.validate import InputError

    f = tmp_path / "mid.toml"
    f.write_text(edit(SCENARIO.read_text(), "integrator", "duration", "10.0"))  # 1e4 steps
    sc = load_scenario(f)
    need = budget.trajectory_bytes(sc, 1, ".csv")
    assert 1e4 * 34 * 20 < need < 1e4 * 34 * 25  # 34 columns of up to 24 characters
    monkeypatch.setattr(budget, "free_disk", lambda path: 10**12)
    budget.check_trajectory_file(sc, 1, str(tmp_path / "t.csv"))
    monkeypatch.setattr(budget, "free_disk", lambda path: 10**6)
    with pytest.raises(InputError, match="MB, more than the 1 MB free there"):
        budget.check_trajectory_file(sc, 1, str(tmp_path / "t.csv"))
    budget.check_trajectory_file(sc, 1000, str(tmp_path / "t.csv"))  # logging fewer samples fits


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
@pytest.mark.parametrize("log_every", [1, 10])
def test_the_closed_loop_file_estimate_bounds_the_file(tmp_path, suffix, log_every):
    """A closed loop's rows are per FSW call, with the commands held from each, and its .npz holds every
    call's outputs too: the estimate is above the streamed file and within the streaming's two copies
    and the CSV's 24 characters a value (21 to 23 written) of it."""
    import dataclasses

    from control_cases import case_path
    from vscmg.model.scenario import load_scenario
    from vscmg.sim.closed_loop import simulate_closed_loop

    sc = load_scenario(case_path("pyramid_slew60"))
    sc = dataclasses.replace(sc, integrator=dataclasses.replace(sc.integrator, duration=1.0))
    out = tmp_path / f"t{suffix}"
    simulate_closed_loop(sc, "casadi", log_every, progress=False, out=str(out))
    size, need = out.stat().st_size, budget.trajectory_bytes(sc, log_every, suffix)
    assert size < need < (budget.NPZ_COPIES if suffix == ".npz" else 1.3) * size


def test_log_every_beyond_the_run_logs_start_and_end(tmp_path):
    out = tmp_path / "t.csv"
    status, _, err = run_main(["simulate", str(SCENARIO), "--backend", "casadi", "--no-progress",
                               "--log-every", "1e30", "--out", str(out)])
    assert status == 2 and "--log-every" in err and err.count("\n") == 1  # beyond 1e15: an argument error
    status, _, err = run_main(["simulate", str(SCENARIO), "--backend", "casadi", "--no-progress",
                               "--log-every", "1e12", "--out", str(out)])
    assert status == 0, err
    assert out.read_text().count("\n") == 3  # header, t = 0 and t = 1 s (1000 steps)


SWEEP_HEAD = f'scenario = "{SCENARIO.as_posix()}"\n'


@pytest.mark.parametrize("body,key,words", [
    ('[sweep]\nN = 1000000000\n[sweep.random]\n"vscmg[0].Omega" = { uniform = [100.0, 200.0] }\n',
     "sweep.N", "N = 1000000000 is 1e+09 cases"),
    ('[sweep.grid]\n"hub.mHub" = { linspace = [700.0, 800.0, 1000000000] }\n',
     "sweep.grid.hub.mHub", "1e+09 cases"),
    ('[sweep]\nN = 100000\n[sweep.grid]\n"hub.mHub" = { linspace = [700.0, 800.0, 100] }\n'
     '[sweep.random]\n"vscmg[0].Omega" = { uniform = [100.0, 200.0] }\n', "sweep.N", "100 x N = 100000 is 1e+07 cases"),
])
def test_a_sweep_too_large_is_refused_even_dry(tmp_path, body, key, words):
    sw = tmp_path / "big.toml"
    sw.write_text(SWEEP_HEAD + body)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    status, out, err = run_main(["sweep", str(sw), "--out", str(tmp_path / "r.csv"), "--dry-run"])
    assert_refused(status, out, err, str(sw), key, words, "more than the 1e+06")
    assert time.perf_counter() - t0 < 10  # nothing was materialised
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 200_000  # KB: no case list built


def test_a_replay_too_long_is_refused_before_the_solve(tmp_path):
    t0 = time.perf_counter()
    status, out, err = run_main(["slew", str(PROBLEM), "--backend", "casadi", "--no-progress",
                                 "--substeps", "100000000"])
    assert_refused(status, out, err, str(PROBLEM), "--substeps", "100 intervals x 100000000 substeps", "in memory")
    assert time.perf_counter() - t0 < 30  # before the solve (which takes longer than that on the VM)


def test_substeps_beyond_any_run_are_an_argument_error():
    status, out, err = run_main(["slew", str(PROBLEM), "--substeps", "1e20"])
    assert status == 2 and out == "" and err.count("\n") == 1 and "--substeps" in err


@pytest.mark.parametrize("value", ["1e20", "100000000000000000000", "0", "2.5"])
def test_verify_devices_out_of_range(value):
    status, out, err = run_main(["verify", "--devices", value])
    assert status == 2 and out == "" and err.count("\n") == 1, err
    assert "--devices" in err and "Traceback" not in err and "OverflowError" not in err


def test_a_sweep_whose_base_run_cannot_be_held_is_refused(tmp_path):
    # every case keeps its logged trajectory for its figures: 1e9 steps logged at every step cannot
    sw = tmp_path / "long.toml"
    base = tmp_path / "base.toml"
    base.write_text(edit(SCENARIO.read_text(), "integrator", "duration", "1e6"))
    sw.write_text(f'scenario = "{base.as_posix()}"\n[sweep.grid]\n"hub.mHub" = [740.0, 760.0]\n')
    status, out, err = run_main(["sweep", str(sw), "--out", str(tmp_path / "r.csv"), "--dry-run"])
    assert_refused(status, out, err, str(sw), "sweep.log_every", "the base scenario", "in memory")


def test_a_sweep_case_that_cannot_be_held_fails_alone_before_running(tmp_path):
    from vscmg.sweep.engine import run_alone
    from vscmg.sweep.spec import load_sweep

    sw = tmp_path / "s.toml"
    sw.write_text(f'scenario = "{SCENARIO.as_posix()}"\n[sweep]\nlog_every = 10\n'
                  '[sweep.grid]\n"integrator.duration" = [0.01, 1e7]\n')
    sweep = load_sweep(sw)
    t0 = time.perf_counter()
    fine, huge = (run_alone(sweep, c, backend="casadi") for c in sweep.cases())
    assert fine["status"] == "ok"
    assert huge["status"] == "error" and "in memory" in huge["error"] and "sweep.log_every" in huge["error"]
    assert time.perf_counter() - t0 < 60


def test_a_sweep_asking_for_thousands_of_local_workers_is_refused(tmp_path):
    sw = tmp_path / "s.toml"
    sw.write_text(SWEEP_HEAD + '[sweep.grid]\n"hub.mHub" = [740.0, 760.0]\n')
    status, out, err = run_main(["sweep", str(sw), "--out", str(tmp_path / "r.csv"), "--workers", "100000"])
    assert_refused(status, out, err, str(sw), "--workers", "per core")
    assert not (tmp_path / "r.csv").exists()


@pytest.mark.parametrize("option,value", [("--gimbal-bandwidth", "1e300"), ("--gimbal-damping", "1e5"),
                                          ("--wheel-bandwidth", "400")])
def test_a_servo_too_fast_for_the_replay_step_is_refused_before_the_solve(option, value):
    t0 = time.perf_counter()
    status, out, err = run_main(["slew", str(PROBLEM), "--backend", "casadi", "--no-progress", option, value])
    key = "--wheel-bandwidth" if option == "--wheel-bandwidth" else "--gimbal-bandwidth"
    assert_refused(status, out, err, str(PROBLEM), key, "unstable on the replay's RK4 step of 0.01 s", "--substeps")
    assert time.perf_counter() - t0 < 30  # before the solve


def test_a_replay_that_diverges_is_named_not_reported():
    import numpy as np
    from types import SimpleNamespace

    from vscmg.ocp.cli import _diverged

    fine = SimpleNamespace(x=np.zeros((4, 3)), t=np.arange(4.0), coupled=False)
    bad = SimpleNamespace(x=np.array([[0.0] * 3, [0.0] * 3, [np.nan, 0.0, 0.0], [np.inf] * 3]), t=np.arange(4.0) * 0.5,
                          coupled=True)
    assert _diverged([fine]) is None
    assert _diverged([fine, bad]) == "the replay on the fully coupled model diverged: its state is not finite at t = 1 s"


def test_a_closed_loop_with_more_fsw_calls_than_memory_is_refused(tmp_path):
    # 1e9 s of FSW calls every 0.01 s: 1e11 calls, each kept for the summary and the plot
    src = (Path(__file__).resolve().parents[1] / "examples" / "control" / "seed3_slew30.toml").read_text()
    f = tmp_path / "forever.toml"
    f.write_text(edit(src, "integrator", "duration", "1e7"))
    t0 = time.perf_counter()
    status, out, err = run_main(["simulate", str(f), "--backend", "casadi", "--no-progress"])
    assert_refused(status, out, err, str(f), "control.fsw_dt", "1e+09 calls", "TB in memory")
    assert time.perf_counter() - t0 < 30


def test_a_run_at_the_step_limit_holds_no_list_of_its_blocks():
    """1e10 steps (the limit a scenario may ask for): the run's memory is one block, from its first block
    on. It held the plan of its 5e6 blocks as a list (400 MB, built for 20 s before the first step)."""
    import tracemalloc

    from vscmg.model.build import model_initial_state
    from vscmg.model.params import initial_command
    from vscmg.model.scenario import load_scenario
    from vscmg.model.validate import MAX_STEPS
    from vscmg.sim import Backend, Simulator, prepare_model

    scn = load_scenario(SCENARIO)
    model, _ = prepare_model(scn, Backend.CASADI)
    sim = Simulator(model, log_every=1)
    blocks = sim.blocks(model_initial_state(model, scn.spacecraft), initial_command(scn.spacecraft),
                        scn.integrator.dt, int(MAX_STEPS), energy=False)
    tracemalloc.start()
    try:
        t0 = time.perf_counter()
        first = next(blocks)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
        blocks.close()
    assert len(first.t) == 1 + sim.samples_per_call
    assert peak < 5e6, f"{peak / 1e6:.0f} MB before the first block"  # a block: 2000 x 21 doubles, 0.3 MB
    assert time.perf_counter() - t0 < 10


def test_a_spacecraft_of_a_thousand_devices_is_refused_up_front(tmp_path):
    """1000 [[vscmg]] tables ran past 60 s without a word (the model grows with the square of the count):
    refused at once, in one line; 64 (the limit) loads."""
    from vscmg.model.scenario import MAX_DEVICES, load_scenario

    text = SCENARIO.read_text()
    first = text.index("[[vscmg]]")
    device = text[first:text.index("[[vscmg]]", first + 1)]
    others = text[text.index("[integrator]"):]
    assert "[[vscmg]]" not in others

    def spacecraft(n: int) -> Path:
        f = tmp_path / f"n{n}.toml"
        f.write_text(text[:first] + device * n + others)
        return f

    t0 = time.perf_counter()
    status, out, err = run_main(["simulate", str(spacecraft(1000)), "--backend", "casadi", "--no-progress"])
    assert_refused(status, out, err, "n1000.toml", "vscmg", "1000 [[vscmg]] tables", f"more than the {MAX_DEVICES}")
    assert time.perf_counter() - t0 < 10
    assert len(load_scenario(spacecraft(MAX_DEVICES)).spacecraft.vscmgs) == MAX_DEVICES
