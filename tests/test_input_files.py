"""The TOML reader of every command that reads a file: a file it cannot read, bytes that are not UTF-8,
integers beyond a double, booleans where numbers belong, and a file of the wrong kind. Each is refused
with one line naming the file (and the key), exit status 2, no traceback and nothing written."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

from cli_support import assert_refused, run_main, run_process
from conftest import scenario_path
from ocp_common import PROBLEM
from toml_edit import edit

SCENARIO = scenario_path("balanced_wheels")
SWEEP = ROOT_SWEEP = Path(__file__).resolve().parents[1] / "examples" / "sweeps" / "jitter_monte_carlo.toml"


def command(kind: str, path: Path, tmp: Path) -> list[str]:
    """The command line that reads ``path`` as its input file, with an output that must stay unwritten."""
    return {
        "simulate": ["simulate", str(path), "--backend", "casadi", "--no-progress", "--out", str(tmp / "o.csv")],
        "codegen": ["codegen", str(path), "-o", str(tmp / "gen")],
        "slew": ["slew", str(path), "--backend", "casadi", "--no-progress", "--out", str(tmp / "o.csv")],
        "sweep": ["sweep", str(path), "--out", str(tmp / "o.csv"), "--dry-run"],
    }[kind]


def nothing_written(tmp: Path) -> None:
    assert not (tmp / "o.csv").exists() and not (tmp / "gen").exists()


READS = ("simulate", "codegen", "slew", "sweep")


@pytest.mark.parametrize("kind", READS)
def test_bytes_that_are_not_utf8(tmp_path, kind):
    f = tmp_path / "latin1.toml"
    f.write_bytes(SCENARIO.read_bytes().replace(b"[hub]", b"# r\xe9sum\xe9\n[hub]"))
    assert_refused(*run_main(command(kind, f, tmp_path)), str(f), "not a text file in UTF-8")
    nothing_written(tmp_path)


@pytest.mark.parametrize("kind", READS)
def test_a_file_that_cannot_be_read(kind):
    # a child process without root's file access, so that mode 000 refuses whoever runs the tests
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        os.chmod(tmp, 0o777)
        f = tmp / "secret.toml"
        f.write_text(SCENARIO.read_text())
        os.chmod(f, 0)
        assert_refused(*run_process(command(kind, f, tmp), unprivileged=True), str(f), "permission denied")
        nothing_written(tmp)


def _big_int_cases():
    base = SCENARIO.read_text()
    return {
        "simulate": ("simulate", edit(base, "hub", "mHub", "1" + "0" * 400), "hub.mHub", "too large"),
        "codegen": ("codegen", edit(base, "vscmg", "Omega", "9" * 330), "vscmg[0].Omega", "too large"),
        "vector": ("simulate", edit(base, "hub", "r_CN_NInit", "[1, " + "7" * 320 + ", 0]"), "hub.r_CN_NInit",
                   "too large"),
        "slew": ("slew", edit(PROBLEM.read_text(), "slew", "duration", "1" + "0" * 320), "slew.duration",
                 "too large"),
    }


@pytest.mark.parametrize("case", sorted(_big_int_cases()))
def test_integers_too_large_for_a_double(tmp_path, case):
    kind, text, key, words = _big_int_cases()[case]
    f = tmp_path / "big.toml"
    f.write_text(text)
    assert_refused(*run_main(command(kind, f, tmp_path)), str(f), key, words)
    nothing_written(tmp_path)


def test_big_integers_in_a_sweep_file(tmp_path):
    sw = tmp_path / "s.toml"
    sw.write_text(f'scenario = "{SCENARIO.as_posix()}"\n[sweep.grid]\n"hub.mHub" = [750.0, {"1" + "0" * 330}]\n')
    assert_refused(*run_main(command("sweep", sw, tmp_path)), str(sw), "sweep.grid.hub.mHub[1]", "too large")


def test_a_boolean_in_a_vector_is_named(tmp_path):
    f = tmp_path / "bool.toml"
    f.write_text(edit(SCENARIO.read_text(), "hub", "omega_BN_BInit", "[0.08, true, 0.0]"))
    status, out, err = run_main(command("simulate", f, tmp_path))
    assert_refused(status, out, err, str(f), "hub.omega_BN_BInit", "3-vector of numbers", "true")
    assert "shape" not in err  # the old message said "expected a 3-vector, got shape [3]"


@pytest.mark.parametrize("kind,path,words", [
    ("slew", SCENARIO, "a scenario file, not a slew problem file: use vscmg simulate"),
    ("simulate", PROBLEM, "a slew problem file, not a scenario file: use vscmg slew"),
    ("codegen", SWEEP, "a sweep file, not a scenario file: use vscmg sweep"),
    ("sweep", SCENARIO, "a scenario file, not a sweep file: use vscmg simulate"),
    ("sweep", PROBLEM, "a slew problem file, not a sweep file: use vscmg slew"),
])
def test_a_file_of_the_wrong_kind_says_what_it_is(tmp_path, kind, path, words):
    assert_refused(*run_main(command(kind, path, tmp_path)), str(path), words)
    nothing_written(tmp_path)


def test_a_misspelt_table_is_still_an_unknown_table(tmp_path):
    f = tmp_path / "typo.toml"
    f.write_text(SCENARIO.read_text().replace("[integrator]", "[integratr]"))
    assert_refused(*run_main(command("simulate", f, tmp_path)), str(f), "integratr: unknown table")


def test_a_mass_that_overflows_the_energy_is_refused_without_warnings(tmp_path):
    f = tmp_path / "heavy.toml"
    f.write_text(edit(SCENARIO.read_text(), "hub", "mHub", "1e300"))
    status, out, err = run_main(command("simulate", f, tmp_path))
    assert_refused(status, out, err, str(f), "hub.mHub", "overflows a double")
    assert "RuntimeWarning" not in err


def test_an_empty_file_name():
    assert_refused(*run_main(["simulate", ""]), "no file name given")
