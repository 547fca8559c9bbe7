"""`vscmg codegen --fmu` and `build_fmu` refuse what they cannot use before any work (one line, exit
status 2, nothing written): an output that is not a writable .fmu file, a model identifier that would
collide with the FMU's own files or macros, options that do not apply, a closed loop with a parameter
vector, a wrong kind of argument in Python. A write that fails part way (a full disk) is one line, exit
status 1, and leaves nothing; so does a signal. The wrapper's identifiers never collide with a generated
model's. -o and --fmu together write both."""

from __future__ import annotations

import errno
import os
import re
import signal
import tempfile
import time
import zipfile
from pathlib import Path

import pytest

from vscmg.codegen import compiler_available
from vscmg.codegen.fmu import BINDING, FIXED_FILES, WRAPPER, _sources, build_fmu, check_fmu_name
from vscmg.codegen.functions import C_DIR
from vscmg.model.build import build_model
from vscmg.model.params import ParamMode
from vscmg.model.scenario import load_scenario

from cli_support import ROOT, assert_refused, run_main, run_process, vscmg_process
from conftest import scenario_path

SCENARIO = scenario_path("balanced_wheels")
NAME = "balanced_wheels"  # the name test_fmu.py builds it with: one compile in a session
CLOSED_LOOP = ROOT / "examples" / "control" / "pyramid_slew60.toml"


def _codegen(tmp_path: Path, *args: str, scenario: Path = SCENARIO) -> tuple[int, str, str]:
    return run_main(["codegen", str(scenario), *args])


def _nothing_written(tmp_path: Path, before: set[str] = frozenset()) -> None:
    left = {str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")} - set(before)
    assert left == set(), left


# ---- the command line -------------------------------------------------------------------------------

@pytest.mark.parametrize("target,words", [
    ("x.zip", ("x.zip", "--fmu", "ends in .fmu")),
    ("x", ("--fmu", "ends in .fmu")),
    (".fmu", ("--fmu", "ends in .fmu")),
    ("missing/x.fmu", ("--fmu", "does not exist")),
])
def test_an_output_that_is_not_an_fmu_file_is_refused(tmp_path, target, words):
    assert_refused(*_codegen(tmp_path, "--fmu", str(tmp_path / target)), *words)
    _nothing_written(tmp_path)


def test_a_folder_or_a_path_through_a_file_is_refused(tmp_path):
    (tmp_path / "d.fmu").mkdir()
    assert_refused(*_codegen(tmp_path, "--fmu", str(tmp_path / "d.fmu")), "d.fmu", "--fmu", "is a folder")
    (tmp_path / "plain").write_text("a file\n")
    assert_refused(*_codegen(tmp_path, "--fmu", str(tmp_path / "plain" / "x.fmu")), "--fmu",
                   "is a file, not a folder")
    _nothing_written(tmp_path, {"d.fmu", "plain"})
    assert (tmp_path / "plain").read_text() == "a file\n"


def test_a_read_only_folder_is_refused():
    # a child process without root's file access: a read-only folder refuses whoever runs the tests
    with tempfile.TemporaryDirectory() as d:
        ro = Path(d) / "ro"
        ro.mkdir()
        os.chmod(ro, 0o555)
        try:
            status, out, err = run_process(["codegen", str(SCENARIO), "--fmu", str(ro / "x.fmu")],
                                           unprivileged=True, timeout=120)
        finally:
            os.chmod(ro, 0o755)
        assert_refused(status, out, err, "--fmu", "cannot write in", str(ro))
        assert not any(ro.iterdir())


@pytest.mark.parametrize("name,words", [
    ("int", ("--name", "C keyword")),
    ("9lives", ("--name", "not a C identifier")),
    ("fmu", ("--name", "FMU_NX")),
    ("FMU", ("--name", "FMU_NX")),
    ("fmi2Functions", ("--name", "fmi2Functions.h")),
    ("FMI2typesplatform", ("--name", "fmi2TypesPlatform.h")),
    ("vscmg_fmi2", ("--name", "vscmg_fmi2.c")),
    ("vscmg_fmu_model", ("--name", "vscmg_fmu_model.h")),
])
def test_a_name_that_cannot_be_the_model_identifier_is_refused(tmp_path, name, words):
    assert_refused(*_codegen(tmp_path, "--fmu", str(tmp_path / "x.fmu"), "--name", name), *words)
    _nothing_written(tmp_path)


@pytest.mark.parametrize("option,words", [
    (["--float"], ("--float", "double precision")),
    (["--measure"], ("--measure", "-o")),
    (["--no-jacobians"], ("--no-jacobians", "-o")),
    (["--functions", "xdot"], ("--functions", "-o")),
    (["--force"], ("--force", "-o")),
])
def test_options_that_do_not_apply_to_an_fmu_are_refused(tmp_path, option, words):
    assert_refused(*_codegen(tmp_path, "--fmu", str(tmp_path / "x.fmu"), *option), *words)
    _nothing_written(tmp_path)


def test_a_closed_loop_with_a_parameter_vector_is_refused(tmp_path):
    argv = ["--fmu", str(tmp_path / "x.fmu"), "--params", "vector"]
    assert_refused(*_codegen(tmp_path, *argv, scenario=CLOSED_LOOP), str(CLOSED_LOOP), "--params", "baked")
    _nothing_written(tmp_path)


def test_the_output_is_checked_before_the_scenario_is_read(tmp_path):
    """A bad output is refused first (no work at all): the scenario here does not even exist."""
    missing = tmp_path / "no_such.toml"
    assert_refused(*_codegen(tmp_path, "--fmu", str(tmp_path / "x.zip"), scenario=missing), "ends in .fmu")
    assert_refused(*_codegen(tmp_path, "--fmu", str(tmp_path / "x.fmu"), scenario=missing), str(missing))
    _nothing_written(tmp_path)


def test_neither_o_nor_fmu_is_refused(tmp_path):
    assert_refused(*_codegen(tmp_path), "-o", "--fmu")


@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
def test_a_full_disk_while_writing_is_one_line_and_leaves_nothing(tmp_path, monkeypatch):
    real = zipfile.ZipFile.writestr
    calls = []

    def full(self, *a, **k):  # the second member (the binary) does not fit
        calls.append(1)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, *a, **k)

    monkeypatch.setattr(zipfile.ZipFile, "writestr", full)
    out = tmp_path / "x.fmu"
    status, stdout, stderr = _codegen(tmp_path, "--fmu", str(out), "--name", NAME)
    assert status == 1 and stdout == "", stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr
    assert str(out) in lines[0] and "No space left on device" in lines[0] and "nothing written" in lines[0]
    _nothing_written(tmp_path)


# ---- Python ------------------------------------------------------------------------------------------

def test_build_fmu_checks_its_arguments_before_work(tmp_path):
    sc = load_scenario(SCENARIO)
    out = tmp_path / "x.fmu"
    with pytest.raises(TypeError, match="build_fmu: scenario must be a Scenario.*load_scenario"):
        build_fmu(str(SCENARIO), out)
    with pytest.raises(TypeError, match="build_fmu: out must be a file name"):
        build_fmu(sc, 3)
    with pytest.raises(TypeError, match="build_fmu: name must be a str"):
        build_fmu(sc, out, name=None)
    with pytest.raises(ValueError, match="C keyword"):
        build_fmu(sc, out, name="int")
    with pytest.raises(ValueError, match="ends in .fmu"):
        build_fmu(sc, tmp_path / "x.zip")
    with pytest.raises(ValueError, match=r"build_fmu: param_mode: unknown param_mode 'vectr' \(expected one of 'baked'"):
        build_fmu(sc, out, param_mode="vectr")
    with pytest.raises(ValueError, match="--params baked only"):
        build_fmu(load_scenario(CLOSED_LOOP), out, param_mode="vector")
    with pytest.raises(TypeError, match="build_fmu: model must be a Model"):
        build_fmu(sc, out, model="vscmg.so")
    other = load_scenario(scenario_path("jitter_simple"))
    with pytest.raises(ValueError, match="model is not the baked model of the scenario's spacecraft"):
        build_fmu(sc, out, model=build_model(other.spacecraft))
    with pytest.raises(ValueError, match="model is not the baked model"):
        build_fmu(sc, out, model=build_model(sc.spacecraft, ParamMode.VECTOR))
    _nothing_written(tmp_path)


# ---- names: the wrapper's identifiers and a generated model's ---------------------------------------

IDENT = re.compile(r"\b[A-Za-z_][A-Za-z0-9_]*\b")


def _identifiers(text: str) -> set[str]:
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r'"(\\.|[^"\\])*"', " ", text)
    return set(IDENT.findall(text))


def collisions(wrapper_ids: set[str], header: str, name: str) -> set[tuple[str, str]]:
    """(identifier, prefix) of every wrapper identifier that a model of another name would also declare:
    ``prefix_<suffix>`` (or ``PREFIX_<SUFFIX>``) where ``name_<suffix>`` is a symbol or macro of the
    model's header and check_fmu_name takes ``prefix``."""
    suffixes = {m.group(2) for m in re.finditer(rf"\b({name}|{name.upper()})_(\w+)", header)}
    out = set()
    for ident in wrapper_ids:
        for s in suffixes:
            if ident.endswith("_" + s) and len(ident) > len(s) + 1:
                prefix = ident[:-len(s) - 1]
                try:
                    check_fmu_name(prefix)
                except ValueError:
                    continue
                out.add((ident, prefix))
    return out


@pytest.mark.parametrize("scenario", [SCENARIO, CLOSED_LOOP])
def test_no_model_name_collides_with_the_wrappers_identifiers(scenario):
    """Every identifier of the wrapper, its binding (but the model's own symbols it names) and the FMI
    headers against every symbol and macro a generated header declares: no name check_fmu_name takes
    makes one the other. The same check finds the collision the wrapper once had (a static
    ``update_xdot``: ``--name update`` failed to compile)."""
    sc = load_scenario(scenario)
    model = build_model(sc.spacecraft)
    src, _, _ = _sources(model, sc, "vscmg")
    ids = _identifiers(src[WRAPPER])
    for f in FIXED_FILES:
        if f not in (WRAPPER, BINDING):
            ids |= _identifiers(src[f])
    ids |= {i for i in _identifiers(src[BINDING]) if not i.startswith("vscmg_")}
    assert collisions(ids, src["vscmg.h"], "vscmg") == set()
    old = (C_DIR / WRAPPER).read_text().replace("refresh_derivatives", "update_xdot")
    assert ("update_xdot", "update") in collisions(_identifiers(old), src["vscmg.h"], "vscmg")


# ---- signals -----------------------------------------------------------------------------------------

@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
@pytest.mark.parametrize("sig,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_building_stops_it_and_leaves_nothing(tmp_path, sig, status):
    """SIGINT or SIGTERM while the FMU's binary is compiled (a cold cache) ends the command within a
    second, with its status and one line; no FMU, no temporary file, no staging folder in the cache."""
    cache = tmp_path / "cache"
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    env = {**os.environ, "VSCMG_CACHE_DIR": str(cache)}
    p = vscmg_process(["codegen", str(scenario_path("jitter_fully_coupled_gravity")), "--fmu",
                       str(out_dir / "x.fmu")], env=env)
    try:
        deadline = time.monotonic() + 120
        while not (cache / "fmu").is_dir() or not list((cache / "fmu").glob(".*")):  # compiling
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline, "the build never started"
            time.sleep(0.02)
        p.send_signal(sig)
        t0 = time.monotonic()
        _, err = p.communicate(timeout=30)
        waited = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == status, err
    assert waited < 1.5, waited
    assert "Traceback" not in err and err.strip().splitlines()[-1].endswith(("interrupted", "terminated"))
    assert list(out_dir.iterdir()) == []
    staged = [q for q in cache.rglob(".*") if q.is_dir()] if cache.exists() else []  # (.NAME-XXXX)
    assert staged == [], staged


@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
def test_o_and_fmu_together_write_both_from_one_model(tmp_path):
    """`-o DIR --fmu OUT.fmu`: the C sources and the FMU, whose model sources are the folder's (with
    --no-jacobians), and a line for each on stdout."""
    status, out, err = _codegen(tmp_path, "-o", str(tmp_path / "c"), "--no-jacobians", "--fmu",
                                str(tmp_path / "bw.fmu"), "--name", NAME)
    assert status == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 2 and lines[0].startswith(str(tmp_path / "c"))
    assert lines[1].startswith(str(tmp_path / "bw.fmu"))
    assert "Model Exchange and Co-Simulation" in lines[1]
    with zipfile.ZipFile(tmp_path / "bw.fmu") as z:
        assert z.read(f"sources/{NAME}.c") == (tmp_path / "c" / f"{NAME}.c").read_bytes()
        assert f"binaries/linux64/{NAME}.so" in z.namelist()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bw.fmu", "c"]
