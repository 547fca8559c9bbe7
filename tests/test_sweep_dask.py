"""Sweeps on a 2-worker dask LocalCluster: the same rows as each case alone, killed workers, resume, errors.

Short horizons (1000 RK4 steps of the seed's 2-device fully coupled scenario) keep this file to about
half a minute on two cores.
"""

from __future__ import annotations

import math
import os
import signal
import time

import numpy as np
import pytest

distributed = pytest.importorskip("distributed", reason="sweeps need dask[distributed]: pip install -e .[test]")

from vscmg.model.scenario import scenario_from_dict  # noqa: E402
from vscmg.sim import Backend, simulate  # noqa: E402
from vscmg.sweep.cases import META_COLUMNS, ModelStore  # noqa: E402
from vscmg.sweep.engine import run_alone  # noqa: E402
from vscmg.sweep.engine import local_cluster, prepare_models, run_sweep  # noqa: E402
from vscmg.sweep.results import journal_path, read_results  # noqa: E402
from vscmg.sweep.spec import load_sweep  # noqa: E402

from sweep_common import jitter_sweep  # noqa: E402

GOOD_US = "{ loguniform = [1e-5, 0.05] }"
BAD_US = "{ normal = [0.0, 0.02] }"  # about half the draws are negative: those cases must fail


def sweep_file(tmp_path, N=10, U_s=GOOD_US, name="sweep.toml"):
    p = tmp_path / name
    p.write_text(jitter_sweep(f"seed = 7\nN = {N}\nlog_every = 2",
                              f'"vscmg[0].Omega" = {{ uniform = [150.0, 400.0] }}\n"vscmg[1].U_s" = {U_s}\n'
                              '"vscmg[0].U_d" = { loguniform = [1e-5, 1e-2] }'))
    return load_sweep(p)


def result_part(row: dict) -> dict:
    """A row without where and how fast it ran; NaN as a string, so that equal rows compare equal."""
    return {k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()
            if k not in META_COLUMNS}


@pytest.fixture(scope="module")
def client():
    from distributed import Client

    with local_cluster(2) as cluster, Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def alone_rows(tmp_path_factory):
    """Every case of the 20-case sweep run alone, one after another in this process."""
    sw = sweep_file(tmp_path_factory.mktemp("alone"))
    store = ModelStore()
    specs, _ = prepare_models(sw, sw.cases())
    store.add_specs(specs)
    return {c.hash: run_alone(sw, c, store=store) for c in sw.cases()}


def test_twenty_cases_on_two_workers_equal_each_case_alone(client, tmp_path, alone_rows):
    sw = sweep_file(tmp_path)
    out = tmp_path / "res.parquet"
    res = run_sweep(sw, out, client=client, progress=False)
    assert res.n_cases == res.ran == 20 and res.failed == 0 and res.skipped == 0
    assert all(math.isfinite(r["jitter.wheel_line[0]"]) for r in res.rows)  # 2.4 to 6.4 turns in 0.1 s
    assert all(math.isnan(r["jitter.wheel_line[1]"]) for r in res.rows)  # 1.5 turns: not measured
    assert len({r["worker"] for r in res.rows}) == 2  # both workers took cases
    assert [r["case"] for r in res.rows] == list(range(20))
    for r in res.rows:
        assert result_part(r) == result_part(alone_rows[r["case_hash"]]), r["case"]  # exactly, bit for bit
    # the file holds the same rows (Parquet round trip is exact) and no journal is left behind
    back = read_results(out)
    assert [result_part(r) for r in back] == [result_part(r) for r in res.rows]
    assert not journal_path(out).exists()
    # and a case's tables are a scenario like any other: `vscmg simulate` on one gives the same state
    c = sw.cases()[13]
    data, _ = sw.case_tables(c.values)
    ref = simulate(scenario_from_dict(data, "case 13"), Backend.CASADI, progress=False)
    names = ref.layout.state_names()
    got = np.array([res.rows[13][f"final.{n}"] for n in names])
    np.testing.assert_allclose(got, ref.x[-1], rtol=1e-11, atol=1e-14)


def test_a_failing_case_is_recorded_with_its_error(client, tmp_path):
    sw = sweep_file(tmp_path, U_s=BAD_US)
    res = run_sweep(sw, tmp_path / "res.csv", client=client, progress=False)
    bad = [r for r in res.rows if r["status"] == "error"]
    good = [r for r in res.rows if r["status"] == "ok"]
    assert len(res.rows) == 20 and 0 < len(bad) < 20 and res.failed == len(bad)
    for r in bad:
        assert r["vscmg[1].U_s"] < 0
        assert "InputError" in r["error"] and "vscmg[1].U_s: must not be negative" in r["error"]
        assert f"case {r['case']}" in r["error"]
        assert "jitter.rate_peak" not in r
    for r in good:
        assert r["vscmg[1].U_s"] >= 0 and r["error"] == "" and math.isfinite(r["jitter.rate_peak"])
    # the CSV says the same
    back = {r["case"]: r for r in read_results(tmp_path / "res.csv")}
    assert {c for c, r in back.items() if r["status"] == "error"} == {r["case"] for r in bad}


def test_resume_runs_only_the_missing_cases(client, tmp_path, alone_rows):
    out = tmp_path / "res.csv"
    first = run_sweep(sweep_file(tmp_path, N=6), out, client=client, progress=False)
    assert first.ran == 12
    seen = []
    full = sweep_file(tmp_path, N=10)  # the same first six draws, four more
    res = run_sweep(full, out, client=client, progress=False, on_row=seen.append)
    assert res.ran == 8 and res.skipped == 12 and len(seen) == 8
    assert {r["draw"] for r in seen} == {6, 7, 8, 9}
    assert len(res.rows) == 20
    for r in res.rows:
        assert result_part(r) == result_part(alone_rows[r["case_hash"]])
    again = run_sweep(full, out, client=client, progress=False, on_row=seen.append)
    assert again.ran == 0 and again.skipped == 20 and len(seen) == 8


def test_a_stopped_sweep_resumes_from_its_journal(client, tmp_path, alone_rows):
    out = tmp_path / "res.parquet"
    sw = sweep_file(tmp_path)

    class Stop(Exception):
        pass

    got = []

    def stop_after_five(row):
        got.append(row)
        if len(got) == 5:
            raise Stop

    with pytest.raises(Stop):
        run_sweep(sw, out, client=client, progress=False, on_row=stop_after_five)
    assert len(read_results(out)) == 5  # what finished was saved when the run stopped
    # a run killed harder leaves only its journal: move the rows there and drop the table
    lines = [__import__("json").dumps(r) for r in read_results(out)]
    out.unlink()
    journal_path(out).write_text("\n".join(lines) + "\n{\"torn")
    res = run_sweep(sw, out, client=client, progress=False)
    assert res.skipped == 5 and res.ran == 15 and len(res.rows) == 20
    assert not journal_path(out).exists()
    for r in res.rows:
        assert result_part(r) == result_part(alone_rows[r["case_hash"]])


def test_a_worker_killed_mid_sweep_loses_and_duplicates_nothing(client, tmp_path, alone_rows):
    sw = sweep_file(tmp_path)
    pids = client.run(os.getpid)
    killed = {}

    def kill_a_busy_worker(row):
        if killed:
            return
        for _ in range(200):  # a worker that holds a case right now
            busy = [a for a, keys in client.processing().items() if keys and a in pids]
            if busy:
                break
            time.sleep(0.01)
        addr = busy[0]
        killed["addr"], killed["pid"], killed["cases"] = addr, pids[addr], list(client.processing()[addr])
        os.kill(pids[addr], signal.SIGKILL)

    rows = []
    res = run_sweep(sw, tmp_path / "res.parquet", client=client, progress=False,
                    on_row=lambda r: (rows.append(r), kill_a_busy_worker(r)))
    assert killed["cases"], "the killed worker held no case"
    assert res.ran == 20 and res.failed == 0
    assert sorted(r["case"] for r in res.rows) == list(range(20))  # none lost
    assert len(rows) == 20 and len({r["case_hash"] for r in rows}) == 20  # none recorded twice
    # the cases the killed worker held were run again elsewhere
    held = {k.removeprefix("vscmg-case-") for k in killed["cases"]}
    for r in res.rows:
        if r["case_hash"] in held:
            assert int(r["worker"].rsplit(":", 1)[1]) != killed["pid"]
    for r in res.rows:
        assert result_part(r) == result_part(alone_rows[r["case_hash"]])
    # the nanny restarted the worker and the cluster is whole again for whatever comes next
    client.wait_for_workers(2, timeout=60)


def test_a_worker_killed_while_holding_finished_results_loses_nothing(client, tmp_path, alone_rows):
    """A worker killed while it holds results not yet collected (finished cases still in its memory):
    those cases come back lost and are recomputed elsewhere. They are not failures (they used to be
    recorded as error rows "NoneType: None": a lost future was read as a failed one)."""
    sw = sweep_file(tmp_path)
    client.wait_for_workers(2, timeout=120)
    pids = client.run(os.getpid)
    killed = {}

    def kill_a_holder(row):
        if killed:
            return
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:  # a finished case whose result waits on its worker
            held = {k: ws for k, ws in client.who_has().items() if str(k).startswith("vscmg-case-") and ws}
            holders = [w for ws in held.values() for w in ws if w in pids]
            if holders:
                break
            time.sleep(0.005)
        else:
            return
        killed["keys"] = [k for k, ws in held.items() if holders[0] in ws]
        os.kill(pids[holders[0]], signal.SIGKILL)
        # let the scheduler notice and tell the client those results are lost before the sweep reads them
        deadline = time.monotonic() + 30
        while holders[0] in client.scheduler_info()["workers"] and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.2)

    res = run_sweep(sw, tmp_path / "res.parquet", client=client, progress=False, on_row=kill_a_holder)
    assert killed.get("keys"), "no finished result was held when the worker was killed"
    assert res.failed == 0, [r.get("error") for r in res.rows if r["status"] != "ok"]
    assert sorted(r["case"] for r in res.rows) == list(range(20))
    for r in res.rows:
        assert result_part(r) == result_part(alone_rows[r["case_hash"]])
    client.wait_for_workers(2, timeout=120)


def test_one_model_per_shape(tmp_path):
    sw = sweep_file(tmp_path)
    specs, stats = prepare_models(sw, sw.cases())
    # two models (simple and fully coupled), their references share them: one build each, not one per case
    assert stats["shapes"] == len(specs) == 2
    if stats["backend"] == "compiled":
        assert stats["compile_calls"] == 2 and stats["compiles"] <= 2


def test_a_case_whose_worker_dies_too_often_is_recorded_as_killed(tmp_path):
    """With no failures allowed, the cases a killed worker held come back as errors; the rest complete."""
    import dask
    from distributed import Client

    sw = sweep_file(tmp_path)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), local_cluster(2) as cluster, \
            Client(cluster) as c:
        pids = c.run(os.getpid)
        held = {}

        def kill(row):
            if held:
                return
            for _ in range(200):
                busy = [a for a, keys in c.processing().items() if keys and a in pids]
                if busy:
                    break
                time.sleep(0.01)
            held["keys"] = {k.removeprefix("vscmg-case-") for k in c.processing()[busy[0]]}
            os.kill(pids[busy[0]], signal.SIGKILL)

        res = run_sweep(sw, tmp_path / "res.csv", client=c, progress=False, on_row=kill)
    assert sorted(r["case"] for r in res.rows) == list(range(20))
    bad = {r["case_hash"] for r in res.rows if r["status"] == "error"}
    # the keys are read just before the kill: in between the scheduler may hand the worker its next
    # cases (it queues at most two: worker-saturation 1.1 on one thread), which die with it
    assert bad & held["keys"] and len(bad - held["keys"]) <= 2
    assert all("KilledWorker" in r["error"] for r in res.rows if r["status"] == "error")
    assert res.failed == len(bad)
    # rerunning with --retry-failed runs exactly those again (on a healthy cluster now)
    res2 = run_sweep(sw, tmp_path / "res.csv", workers=2, progress=False, retry_failed=True)
    assert res2.ran == len(bad) and res2.failed == 0


def test_a_slew_sweep_solves_and_records_a_bad_problem(client, tmp_path):
    """Slew cases through vscmg.ocp on the cluster (CasADi VM, a coarse 20-interval grid to stay fast)."""
    pytest.importorskip("vscmg.ocp", reason="slew sweeps need vscmg.ocp")
    from conftest import ROOT

    p = tmp_path / "slew.toml"
    p.write_text(f'''problem = "{(ROOT / "examples" / "problems" / "slew_pyramid.toml").as_posix()}"
[sweep.grid]
"slew.intervals" = [20]
"slew.steps_per_interval" = [1]
"slew.duration" = [20.0, -5.0]
[collect]
figures = ["slew"]
''')
    sw = load_sweep(p)
    res = run_sweep(sw, tmp_path / "r.csv", client=client, backend="casadi", progress=False)
    ok, bad = res.rows
    assert ok["status"] == "ok" and ok["slew.status"] == "Solve_Succeeded" and ok["slew.objective"] > 0
    assert ok["slew.final_attitude_error"] < 1e-8
    assert bad["status"] == "error" and "slew.duration: must be positive" in bad["error"]
    alone = run_alone(sw, sw.cases()[0], backend="casadi")
    assert result_part(ok) == result_part(alone)


def test_a_slew_sweep_over_skew_angles_compiles_once(client, tmp_path):
    """Three pyramid skews (one problem shape): the shared slew NLP is compiled once, on the client, and
    shipped; no worker compiles (a fresh cache, coarse 20-interval grid)."""
    pytest.importorskip("vscmg.ocp", reason="slew sweeps need vscmg.ocp")
    from vscmg.codegen import compiler_available

    if not compiler_available():
        pytest.skip("no C compiler: nothing is compiled")
    from conftest import ROOT

    p = tmp_path / "skew.toml"
    p.write_text(f'''problem = "{(ROOT / "examples" / "problems" / "slew_pyramid.toml").as_posix()}"
[sweep.grid]
"pyramid.skew_deg" = [50.0, 55.0, 60.0]
"slew.intervals" = [20]
"slew.steps_per_interval" = [2]
[collect]
figures = ["slew"]
''')
    sw = load_sweep(p)
    res = run_sweep(sw, tmp_path / "r.csv", client=client, backend="compiled", progress=False,
                    cache_dir=tmp_path / "cache")
    st = res.stats
    assert st["shapes"] == 1 and st["compile_calls"] == 1 and st["compiles"] == 1, st
    assert [r["status"] for r in res.rows] == ["ok"] * 3, [r.get("error") for r in res.rows]
    assert all(r["slew.compile_s"] == 0.0 for r in res.rows)  # the workers found the shipped library
    objectives = [r["slew.objective"] for r in res.rows]
    assert len(set(objectives)) == 3  # the skew reaches each case
    # a second sweep of the same shape finds the library in the cache: nothing is compiled
    _, again = prepare_models(sw, sw.cases(), "compiled", cache_dir=tmp_path / "cache")
    assert again["shapes"] == 1 and again["compiles"] == 0
