"""What the command line says: argparse errors on one line, a closed stdout, a bad compiler flag, the
clone-folder trap, strict JSON, the conserved-or-not labels, the timing lines and the cold-compile notice."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cli_support import ROOT, assert_refused, run_main, vscmg_process
from conftest import CONSERVED, SEED_SCENARIOS, scenario_path
from ocp_common import PROBLEM
from toml_edit import edit

from vscmg.codegen import compiler_available

SCENARIO = scenario_path("balanced_wheels")


@pytest.mark.parametrize("argv,words", [
    (["simulate", str(SCENARIO), "--log-every", "ten"], "--log-every"),
    (["simulate"], "scenario"),
    (["simulate", str(SCENARIO), "--backend", "gpu"], "--backend"),
    (["frobnicate"], "frobnicate"),
    (["simulate", str(SCENARIO), "--bogus"], "--bogus"),
])
def test_argument_errors_are_one_line(argv, words):
    assert_refused(*run_main(argv), "error:", words, "--help")


@pytest.mark.skipif(not compiler_available(), reason="needs a C compiler")
def test_an_unknown_compiler_flag_is_refused_before_the_solve():
    assert_refused(*run_main(["slew", str(PROBLEM), "--opt=-Obogus", "--no-progress"]), str(PROBLEM), "--opt",
                   "-Obogus")


def test_a_closed_stdout_ends_quietly():
    p = vscmg_process(["simulate", str(SCENARIO), "--backend", "casadi", "--no-progress"])
    p.stdout.close()  # the reader went away, as `| head` does
    err = p.stderr.read()
    p.wait(timeout=120)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert p.returncode == 141


def test_a_clone_folder_named_vscmg_fails_clearly(tmp_path):
    clone = tmp_path / "vscmg"
    shutil.copytree(ROOT, clone, ignore=shutil.ignore_patterns(".git", ".venv", ".vscmg-cache", "*.egg-info",
                                                               "__pycache__", "bench", "docs", "tests"))
    run = subprocess.run([sys.executable, "-m", "vscmg.cli.main", "simulate", str(SCENARIO)], cwd=tmp_path,
                         capture_output=True, text=True)
    assert_refused(run.returncode, run.stdout, run.stderr, "folder", str(clone), "rename")
    run = subprocess.run([sys.executable, "-c", "import vscmg.model.scenario"], cwd=tmp_path,
                         capture_output=True, text=True)
    assert run.returncode == 1 and "ImportError" in run.stderr and "clone" in run.stderr
    assert "__version__" not in run.stderr


def test_json_never_holds_nan(tmp_path):
    # a wheel so heavy that the state overflows: whatever the run does, its JSON is JSON
    f = tmp_path / "heavy_wheel.toml"
    f.write_text(edit(SCENARIO.read_text(), "vscmg", "IW1", "1e300"))
    status, out, err = run_main(["simulate", str(f), "--json", "--backend", "casadi", "--no-progress"])
    assert "NaN" not in out and "Infinity" not in out
    if out:
        def refuse(token):
            raise AssertionError(f"{token} in the JSON")

        json.loads(out, parse_constant=refuse)


def test_print_json_writes_null_for_non_finite():
    import io

    from vscmg.cli.args import print_json

    buf = io.StringIO()
    print_json({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -float("inf")}, "e": 2}, buf)
    assert json.loads(buf.getvalue()) == {"a": None, "b": [1.0, None], "c": {"d": None}, "e": 2}


@pytest.mark.parametrize("name", SEED_SCENARIOS)
def test_conserved_labels_follow_the_scenario(name):
    from vscmg.model.energy import SCALE_MEANING

    # the reference's statement of what each seed scenario conserves (conftest.CONSERVED)
    status, out, err = run_main(["simulate", str(scenario_path(name)), "--json", "--backend", "casadi",
                                 "--no-progress"])
    assert status == 0, err
    conserved = json.loads(out)["conserved"]
    assert {k for k, v in conserved.items() if v} == set(CONSERVED[name])
    status, out, err = run_main(["simulate", str(scenario_path(name)), "--backend", "casadi", "--no-progress"])
    for k in conserved:
        line = next(ln for ln in out.splitlines() if ln.strip().startswith(k))
        if k in CONSERVED[name]:
            assert "conserved: drift" in line and f"({SCALE_MEANING[k]})" in line, line
        else:
            assert "drift" not in line and " change " in line and "not conserved:" in line, line


def test_friction_makes_rotational_energy_not_conserved():
    from vscmg.model.scenario import load_scenario
    from vscmg.sim.conserved import not_conserved

    sc = load_scenario(SCENARIO).spacecraft
    assert all(v is None for v in not_conserved(sc).values())
    rubbing = not_conserved(sc.with_devices(u_s_f=0.001, Omega_max=1e4))
    assert rubbing["totRotEnergy"] == "friction does work"
    assert [k for k, v in rubbing.items() if v] == ["totRotEnergy"]


def test_the_summary_names_the_backend():
    status, out, _ = run_main(["simulate", str(SCENARIO), "--backend", "casadi", "--no-progress"])
    assert status == 0 and "on the CasADi VM in" in out.splitlines()[0]


@pytest.mark.skipif(not compiler_available(), reason="needs a C compiler")
def test_a_cold_compile_says_so_on_a_terminal(tmp_path):
    import pty

    master, slave = pty.openpty()
    env = {**os.environ, "VSCMG_CACHE_DIR": str(tmp_path / "cache")}
    try:
        p = vscmg_process(["simulate", str(scenario_path("jitter_simple"))], stderr=slave, env=env)
        out, _ = p.communicate(timeout=300)
        os.close(slave)
        slave = None
        err = b""
        while True:
            try:
                chunk = os.read(master, 4096)
            except OSError:
                break
            if not chunk:
                break
            err += chunk
    finally:
        if slave is not None:
            os.close(slave)
        os.close(master)
    assert p.returncode == 0
    assert b"compiling the model to C" in err and b"once" in err
    assert "on compiled C in" in out.splitlines()[0]


def test_verify_json_is_strict_when_a_residual_is_not_finite():
    import numpy as np

    from vscmg.verify.result import CheckResult, to_json

    r = CheckResult("reduction/rotation", "seed3", "random 10", float("nan"), 1e-12, False)
    s = CheckResult("balance/power", "seed3", "random 10", np.float32("inf"), 1e-12, False)
    text = to_json([r, s], {"wall_s": np.float64(1.5), "points": np.int64(10)})
    out = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    assert [c["residual"] for c in out["checks"]] == [None, None]
    assert out["wall_s"] == 1.5 and out["points"] == 10 and out["passed"] is False
