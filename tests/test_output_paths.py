"""Output locations are checked before any work: a folder given as the file, a path through a file, a
folder that cannot be written; `codegen -o` keeps out of folders of other files; SIGTERM leaves no
temporary file behind, as SIGINT does."""

from __future__ import annotations

import json
import os
import signal
import tempfile
import time
from pathlib import Path

import pytest

from cli_support import assert_refused, run_main, run_process, vscmg_process
from conftest import scenario_path
from ocp_common import PROBLEM
from toml_edit import edit

SCENARIO = scenario_path("balanced_wheels")
SWEEP = f"""scenario = "{SCENARIO.as_posix()}"
[sweep.grid]
"hub.mHub" = [740.0, 760.0]
"""


def commands(target: str, tmp: Path) -> dict[str, list[str]]:
    """Every output option, pointed at ``target`` (a file name: .csv/.png suffixes added)."""
    sw = tmp / "s.toml"
    sw.write_text(SWEEP)
    return {
        "simulate --out": ["simulate", str(SCENARIO), "--backend", "casadi", "--no-progress", "--out", target + ".csv"],
        "simulate --plot": ["simulate", str(SCENARIO), "--backend", "casadi", "--no-progress", "--plot", target + ".png"],
        "slew --out": ["slew", str(PROBLEM), "--backend", "casadi", "--no-progress", "--out", target + ".csv"],
        "slew --plot": ["slew", str(PROBLEM), "--backend", "casadi", "--no-progress", "--plot", target + ".png"],
        "sweep --out": ["sweep", str(sw), "--out", target + ".csv", "--no-plot"],
        "sweep --plot": ["sweep", str(sw), "--out", str(tmp / "fine.csv"), "--plot", target + ".png"],
        "codegen -o": ["codegen", str(SCENARIO), "-o", target],
    }


OPTIONS = sorted(commands("x", Path(tempfile.gettempdir())))


@pytest.mark.parametrize("option", OPTIONS)
def test_an_output_inside_a_file_is_refused_before_work(tmp_path, option):
    f = tmp_path / "plain"
    f.write_text("a file, not a folder\n")
    t0 = time.perf_counter()
    status, out, err = run_main(commands(str(f / "sub" / "x"), tmp_path)[option])
    assert_refused(status, out, err, "is a file, not a folder")
    assert time.perf_counter() - t0 < 20  # before the work (a slew on the VM takes longer)
    assert f.read_text() == "a file, not a folder\n" and not (tmp_path / "fine.csv").exists()


@pytest.mark.parametrize("option", [o for o in OPTIONS if o != "codegen -o"])
def test_a_folder_given_as_the_output_file_is_refused(tmp_path, option):
    argv = commands(str(tmp_path / "x"), tmp_path)[option]
    target = Path(argv[-1] if "--no-plot" not in argv else argv[-2])
    target.mkdir()
    assert_refused(*run_main(argv), str(target), "is a folder")
    assert not any(target.iterdir())


@pytest.mark.parametrize("option", OPTIONS)
def test_a_read_only_folder_is_refused_before_work(option):
    # a child process without root's file access: a read-only folder refuses whoever runs the tests
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        ro = tmp / "ro"
        ro.mkdir()
        argv = commands(str(ro / "x"), tmp)[option]
        os.chmod(ro, 0o555)
        os.chmod(tmp, 0o777)
        try:
            status, out, err = run_process(argv, unprivileged=True, timeout=120)
        finally:
            os.chmod(ro, 0o755)
        assert_refused(status, out, err, "cannot write in", str(ro))
        assert not any(ro.iterdir()) and not (tmp / "fine.csv").exists()


def test_codegen_refuses_a_folder_of_other_files(tmp_path):
    d = tmp_path / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("the user's own file\n")
    assert_refused(*run_main(["codegen", str(SCENARIO), "-o", str(d)]), str(d), "not empty", "--force")
    assert sorted(p.name for p in d.iterdir()) == ["notes.txt"]


def test_codegen_rewrites_its_own_output_and_writes_elsewhere_with_force(tmp_path):
    d = tmp_path / "gen"
    assert run_main(["codegen", str(SCENARIO), "-o", str(d), "--no-jacobians"])[0] == 0
    manifest = json.loads((d / "vscmg_manifest.json").read_text())
    assert "vscmg_version" in manifest
    status, _, err = run_main(["codegen", str(SCENARIO), "-o", str(d), "--no-jacobians"])  # its own manifest
    assert status == 0, err
    other = tmp_path / "other"
    other.mkdir()
    (other / "keep.txt").write_text("x\n")
    status, _, err = run_main(["codegen", str(SCENARIO), "-o", str(other), "--no-jacobians", "--force"])
    assert status == 0, err
    assert (other / "keep.txt").read_text() == "x\n" and (other / "vscmg.c").is_file()


@pytest.mark.parametrize("sig,status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_while_writing_leaves_no_temporary_file(tmp_path, sig, status):
    f = tmp_path / "long.toml"
    f.write_text(edit(SCENARIO.read_text(), "integrator", "duration", "1000.0"))  # 1e6 steps, ~300 MB of CSV
    out = tmp_path / "t.csv"
    p = vscmg_process(["simulate", str(f), "--out", str(out), "--no-progress"])
    try:
        deadline = time.monotonic() + 120
        while not list(tmp_path.glob("*.part")):  # the trajectory is being written
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline, "no temporary file appeared"
            time.sleep(0.05)
        p.send_signal(sig)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == status, err
    assert err.strip().splitlines()[-1].endswith(("terminated", "interrupted")) and "Traceback" not in err
    assert not out.exists() and not list(tmp_path.glob("*.part"))


def test_codegen_that_fails_part_way_leaves_its_folder_as_it_was(tmp_path, monkeypatch):
    # A failure after the C is generated (here the --measure compile, as a full disk or a broken
    # compiler would fail it) must write nothing: no new folder, no change to an earlier output, no
    # staging folder left behind.
    import vscmg.codegen as codegen_pkg

    def broken_measure(*_a, **_k):
        raise OSError(28, "No space left on device")

    def fails(argv):
        try:
            status = run_main(argv)[0]
        except OSError:
            return True
        return status != 0

    monkeypatch.setattr(codegen_pkg, "measure", broken_measure)
    fresh = tmp_path / "fresh" / "out"
    assert fails(["codegen", str(SCENARIO), "-o", str(fresh), "--no-jacobians", "--measure"])
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # neither the folder nor its parent nor a stage

    earlier = tmp_path / "earlier"
    monkeypatch.undo()
    assert run_main(["codegen", str(SCENARIO), "-o", str(earlier), "--no-jacobians"])[0] == 0
    before = {f.name: f.read_bytes() for f in earlier.iterdir()}
    monkeypatch.setattr(codegen_pkg, "measure", broken_measure)
    assert fails(["codegen", str(SCENARIO), "-o", str(earlier), "--name", "other", "--no-jacobians", "--measure"])
    assert {f.name: f.read_bytes() for f in earlier.iterdir()} == before
