"""`vscmg sweep`: the command line end to end (its own LocalCluster), resume, bad input, dry run."""

from __future__ import annotations

import pytest

pytest.importorskip("distributed", reason="sweeps need dask[distributed]: pip install -e .[test]")


from cli_support import run_main as run  # noqa: E402
from conftest import scenario_path  # noqa: E402
from sweep_common import jitter_sweep  # noqa: E402

SWEEP = jitter_sweep("seed = 1\nN = 3\nlog_every = 10",
                     '"vscmg[0].Omega" = { uniform = [150.0, 400.0] }\n"vscmg[1].U_s" = { loguniform = [1e-4, 0.05] }',
                     head='name = "cli_test"\n', tail='[summary]\ncompare = "vscmg[*].model"\n')


def test_sweep_command_runs_summarises_plots_and_resumes(tmp_path):
    sw = tmp_path / "s.toml"
    sw.write_text(SWEEP)
    res = tmp_path / "r.csv"
    status, out, err = run(["sweep", str(sw), "--out", str(res), "--workers", "2", "--no-progress"])
    assert status == 0, err
    assert "sweep cli_test: 6 cases; ran 6, resumed 0, 6 recorded, 0 failed" in out
    assert "jitter_simple against jitter_fully_coupled" in out and "jitter.pointing_peak_rad" in out
    assert res.read_text().count("\n") == 7
    png = tmp_path / "r.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000
    status, out, err = run(["sweep", str(sw), "--out", str(res), "--no-plot", "--no-progress"])
    assert status == 0 and "ran 0, resumed 6" in out


def test_dry_run_lists_cases_and_shapes(tmp_path):
    sw = tmp_path / "s.toml"
    sw.write_text(SWEEP)
    status, out, _ = run(["sweep", str(sw), "--out", str(tmp_path / "r.parquet"), "--dry-run"])
    assert status == 0 and "6 cases" in out and out.count("model shape") == 2
    assert not (tmp_path / "r.parquet").exists()


@pytest.mark.parametrize("change,key", [
    (('"vscmg[0].Omega"', '"vscmg[0].Omegax"'), "sweep.random.vscmg[0].Omegax"),
    (("N = 3", "N = 0"), "sweep.N"),
])
def test_bad_sweep_file_exits_2_with_one_line(tmp_path, change, key):
    sw = tmp_path / "s.toml"
    sw.write_text(SWEEP.replace(*change))
    status, out, err = run(["sweep", str(sw), "--out", str(tmp_path / "r.csv")])
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and f"{sw}: {key}:" in err
    assert not (tmp_path / "r.csv").exists()


def test_bad_output_path_exits_2(tmp_path):
    sw = tmp_path / "s.toml"
    sw.write_text(SWEEP)
    status, _, err = run(["sweep", str(sw), "--out", str(tmp_path / "r.xlsx")])
    assert status == 2 and "--out" in err
    status, _, err = run(["sweep", str(sw), "--out", str(tmp_path / "nope" / "r.csv")])
    assert status == 2 and "does not exist" in err


@pytest.mark.parametrize("change,key,words", [
    (("massW", "massWheel"), "vscmg[0].massWheel", "unknown key"),
    (("mHub", "mhub"), "hub.mhub", "unknown key"),
])
def test_a_bad_base_file_is_refused_before_any_case(tmp_path, change, key, words):
    base = tmp_path / "base.toml"
    base.write_text(scenario_path("jitter_fully_coupled").read_text().replace(*change, 1))
    sw = tmp_path / "s.toml"
    sw.write_text(SWEEP.replace(scenario_path("jitter_fully_coupled").as_posix(), base.as_posix()))
    for extra in ([], ["--dry-run"]):
        status, out, err = run(["sweep", str(sw), "--out", str(tmp_path / "r.csv"), "--no-progress", *extra])
        assert status == 2 and out == "", err
        assert err.count("\n") == 1 and f"{base}: {key}: {words}" in err and str(sw) in err
        assert not (tmp_path / "r.csv").exists() and not (tmp_path / "r.png").exists()
        assert not list(tmp_path.glob("r.csv*"))
