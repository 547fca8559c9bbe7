"""Long output names: a file name the file system takes (250 bytes) is written like any other, one it
does not take (300 bytes, over NAME_MAX = 255 on every common file system) is refused before any work in
one line, and so is a sweep's results name whose journal (``NAME.journal.jsonl``, written beside it) would
be too long, though the name itself is legal."""

from __future__ import annotations

import os

from cli_support import assert_refused, run_main
from conftest import scenario_path

SCENARIO = scenario_path("balanced_wheels")


def _name_max(folder) -> int:
    return os.pathconf(folder, "PC_NAME_MAX")


def test_a_long_legal_trajectory_name_is_written(tmp_path):
    """250 bytes: legal. The streamed temporary beside it once took its name and a prefix and suffix, which
    did not fit (OSError: File name too long, a traceback)."""
    assert _name_max(tmp_path) == 255
    out = tmp_path / ("a" * 246 + ".csv")
    status, stdout, err = run_main(["simulate", str(SCENARIO), "--backend", "casadi", "--no-progress",
                                    "--out", str(out), "--log-every", "250"])
    assert status == 0, err
    assert out.read_text().count("\n") == 1 + 5  # the header, samples 0, 250, 500, 750, 1000
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]


def test_a_trajectory_name_too_long_is_one_line(tmp_path):
    out = tmp_path / ("a" * 296 + ".npz")
    status, stdout, err = run_main(["simulate", str(SCENARIO), "--backend", "casadi", "--no-progress",
                                    "--out", str(out)])
    assert_refused(status, stdout, err, "--out", "file name too long", "300 bytes", "at most 255")
    assert list(tmp_path.iterdir()) == []


def test_a_plot_name_too_long_is_one_line(tmp_path):
    out = tmp_path / ("p" * 300 + ".png")
    status, stdout, err = run_main(["simulate", str(SCENARIO), "--backend", "casadi", "--no-progress",
                                    "--plot", str(out)])
    assert_refused(status, stdout, err, "--plot", "file name too long")
    assert list(tmp_path.iterdir()) == []


def test_a_sweep_whose_journal_name_is_too_long_is_refused_up_front(tmp_path):
    """245 bytes is a legal name, but the journal beside it is 259: the sweep is refused before it runs a
    case (it used to run, then fail on opening the journal with a traceback)."""
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'scenario = "{SCENARIO.as_posix()}"\n[sweep.grid]\n"hub.mHub" = [740.0, 760.0]\n')
    out = tmp_path / ("r" * 241 + ".csv")
    status, stdout, err = run_main(["sweep", str(sweep), "--out", str(out), "--no-plot", "--no-progress",
                                    "--workers", "1", "--backend", "casadi"])
    assert_refused(status, stdout, err, "--out", "file name too long", ".journal.jsonl", "259 bytes")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
