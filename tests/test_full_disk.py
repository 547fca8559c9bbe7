"""A disk that fills is one line: exit status 1, the output named, nothing half-written (no temporary file,
no partial output, the file it was to replace as it was). And what the free space cannot take is refused
before any work (exit 2): a trajectory (tests/test_bounded_work.py), a plot, the generated C.

A full disk is made for one child process by a file-size limit (RLIMIT_FSIZE): every write past it fails
with EFBIG, as one onto a full file system fails with ENOSPC (both are :data:`DISK_FULL`; a tiny tmpfs
shows the same with ENOSPC, but mounting one needs privileges a test run may not have). The limit is
far below each output and far above everything else the command writes (nothing else is written: the
CasADi VM, no compile)."""

from __future__ import annotations

import errno
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from cli_support import assert_refused, run_main
from conftest import scenario_path
from vscmg.model import files

SCENARIO = scenario_path("balanced_wheels")
LIMIT = 16 * 1024
"""[bytes] the largest file the child may write: a plot is 100-200 KB, a run's trajectory 720 KB, the
generated C 330 KB; the results table of a two-case sweep 1 KB."""


def _limit_file_size() -> None:
    resource.setrlimit(resource.RLIMIT_FSIZE, (LIMIT, LIMIT))


def _full(argv: list[str], cwd: Path) -> tuple[int, str, str]:
    from matplotlib import font_manager

    assert font_manager.fontManager.ttflist  # matplotlib's font cache (40 KB) made here, not in the child
    p = subprocess.Popen([sys.executable, "-m", "vscmg.cli.main", *argv], preexec_fn=_limit_file_size, cwd=cwd,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = p.communicate(timeout=300)
    return p.returncode, out, err


def _assert_one_line(status: int, out: str, err: str, path: Path) -> None:
    assert "Traceback" not in err, err
    assert status == 1, (status, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(path) in lines[0] and "File too large" in lines[0] and "nothing written" in lines[0], lines[0]


def _ours(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.parametrize("name", ["run.png", "run.svg", "run.pdf"])
def test_a_plot_that_does_not_fit_is_one_line(tmp_path, name):
    """It was an OSError traceback with exit status 0, and a truncated PNG in place."""
    plot = tmp_path / name
    status, out, err = _full(["simulate", str(SCENARIO), "--backend", "casadi", "--no-progress", "--plot", str(plot)],
                             tmp_path)
    _assert_one_line(status, out, err, plot)
    assert _ours(tmp_path) == []


def test_a_plot_that_does_not_fit_leaves_the_old_one(tmp_path):
    plot = tmp_path / "run.png"
    plot.write_bytes(b"the plot of an earlier run")
    status, out, err = _full(["simulate", str(SCENARIO), "--backend", "casadi", "--no-progress", "--plot", str(plot)],
                             tmp_path)
    _assert_one_line(status, out, err, plot)
    assert plot.read_bytes() == b"the plot of an earlier run" and _ours(tmp_path) == ["run.png"]


@pytest.mark.parametrize("name", ["t.csv", "t.npz"])
def test_a_trajectory_that_does_not_fit_is_one_line(tmp_path, name):
    """The free-space check up front passes (the file system has room); the disk fills while the run
    streams: the streamed temporary folder goes."""
    traj = tmp_path / name
    status, out, err = _full(["simulate", str(SCENARIO), "--backend", "casadi", "--no-progress", "--out", str(traj)],
                             tmp_path)
    _assert_one_line(status, out, err, traj)
    assert _ours(tmp_path) == []


@pytest.mark.parametrize("name", ["t.csv", "t.npz"])
def test_a_closed_loop_trajectory_that_does_not_fit_is_one_line(tmp_path, name):
    """The closed loop streams its --out as the open loop does: the disk fills at its first block of
    FSW periods (256 rows, more than the limit), the temporary folder goes."""
    from control_cases import case_path

    traj = tmp_path / name
    status, out, err = _full(["simulate", str(case_path("pyramid_slew60")), "--backend", "casadi", "--no-progress",
                              "--out", str(traj)], tmp_path)
    _assert_one_line(status, out, err, traj)
    assert _ours(tmp_path) == []


def test_generated_code_that_does_not_fit_is_one_line(tmp_path):
    gen = tmp_path / "gen"
    status, out, err = _full(["codegen", str(SCENARIO), "-o", str(gen), "--no-jacobians"], tmp_path)
    _assert_one_line(status, out, err, gen)
    assert _ours(tmp_path) == []  # neither the folder nor its staging folder


def test_a_sweep_summary_plot_that_does_not_fit_is_one_line(tmp_path):
    """The results (1 KB) are written; the summary plot is not, in one line, exit 1."""
    pytest.importorskip("distributed", reason="sweeps need dask[distributed]")
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'scenario = "{SCENARIO.as_posix()}"\n[sweep.grid]\n"hub.mHub" = [740.0, 760.0]\n')
    results, plot = tmp_path / "r.csv", tmp_path / "r.png"
    status, out, err = _full(["sweep", str(sweep), "--out", str(results), "--no-progress", "--workers", "1",
                              "--backend", "casadi"], tmp_path)
    _assert_one_line(status, out, err, plot)
    assert _ours(tmp_path) == ["r.csv", "s.toml"]
    assert results.read_text().count("\n") == 3


def test_the_message_of_a_full_file_system():
    """ENOSPC itself (/dev/full) through the one owner of output writes."""
    if not Path("/dev/full").exists():
        pytest.fail("/dev/full is missing")  # every Linux has it
    with pytest.raises(files.WriteFailed, match=r"^out\.csv: No space left on device; nothing written$"):
        with files.disk_errors("out.csv"), open("/dev/full", "w") as fh:
            fh.write("x" * 10000)
            fh.flush()
    with pytest.raises(OSError) as info:  # anything else is not a full disk
        with files.disk_errors("out.csv"):
            raise OSError(errno.EACCES, "Permission denied")
    assert not isinstance(info.value, files.WriteFailed)


@pytest.mark.parametrize("suffix", [".png", ".svg"])
def test_a_plot_larger_than_the_free_space_is_refused_before_the_run(tmp_path, monkeypatch, suffix):
    monkeypatch.setattr(files, "free_disk", lambda path: 50_000)
    plot = tmp_path / f"run{suffix}"
    status, out, err = run_main(["simulate", str(SCENARIO), "--backend", "casadi", "--no-progress", "--plot", str(plot)])
    assert_refused(status, out, err, str(plot), "--plot", "the plot is about", "more than the 50 KB free there")
    assert list(tmp_path.iterdir()) == []


def test_generated_code_larger_than_the_free_space_is_refused_before_writing(tmp_path, monkeypatch):
    monkeypatch.setattr(files, "free_disk", lambda path: 50_000)
    gen = tmp_path / "gen"
    status, out, err = run_main(["codegen", str(SCENARIO), "-o", str(gen), "--no-jacobians"])
    assert_refused(status, out, err, "-o", str(gen), "the generated code is about", "KB, more than the 50 KB free")
    assert list(tmp_path.iterdir()) == []


def test_the_plot_estimate_follows_the_format():
    """PNG by pixels (a run's 1210 x 990 PNG measured 225 KB: the estimate is above it), SVG and PDF by
    the points plotted (380000 points measured 1.5 MB of SVG)."""
    png = files.figure_bytes("a.png", (11, 9), 110, 1e6)
    assert 225e3 < png < 2e6
    assert files.figure_bytes("a.svg", (11, 9), 110, 380000) > 1.5e6
    assert files.figure_bytes("a.svg", (11, 9), 110, 380000) < files.figure_bytes("a.svg", (11, 9), 110, 3.8e6)
