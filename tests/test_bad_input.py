"""Bad input (docs/scenarios.md, "Checks and errors"): exit status 2, one line on stderr naming the file,
the key and what is wrong, no traceback, and nothing written."""

from __future__ import annotations

import subprocess
import sys

import pytest

from vscmg.cli.main import main

from cli_support import assert_simulate_refuses
from conftest import scenario_path
from toml_edit import bad, edit

BASE = scenario_path("balanced_wheels").read_text()


CASES = {
    # name: (edited text, key named in the message, words of the problem)
    "missing_key": bad(BASE, "hub.mHub", None, "missing"),
    "unknown_key": bad(BASE, "vscmg[1].massWheel", "6.0", "unknown key"),
    "wrong_shape": bad(BASE, "vscmg[0].rGB_B", "[0.1, 0.2]", "3-vector"),
    "not_orthonormal": bad(BASE, "vscmg.gtHat0_B", "[0.0, 0.6, 0.8]", "orthonormal", named="vscmg[0]"),
    "left_handed": bad(BASE, "vscmg[0].ggHat_B", "[0.0, 0.0, -1.0]", "left-handed"),
    "nonpositive_mass": bad(BASE, "vscmg[2].massG", "0.0", "positive"),
    "nonpositive_hub_mass": bad(BASE, "hub.mHub", "-750.0", "positive"),
    "nonpositive_dt": bad(BASE, "integrator.dt", "0.0", "positive"),
    "inertia_not_spd": (edit(BASE, "hub", "IHubPntBc_B", "[[900.0, 0.0, 0.0], [0.0, -800.0, 0.0], [0.0, 0.0, 600.0]]"),
                        "hub.IHubPntBc_B", "positive definite"),
    "inertia_not_symmetric": (edit(BASE, "hub", "IHubPntBc_B", "[[900.0, 5.0, 0.0], [0.0, 800.0, 0.0], [0.0, 0.0, 600.0]]"),
                              "hub.IHubPntBc_B", "symmetric"),
    "nan": bad(BASE, "vscmg[0].Omega", "nan", "finite"),
    "inf_in_vector": bad(BASE, "hub.omega_BN_BInit", "[0.08, inf, 0.0]", "finite"),
    "unknown_model": bad(BASE, "vscmg[0].model", '"jitter_complex"', "unknown model"),
    # the seed's own Table 6: VSCMG 3 gsHat0 = [0, 0, 1] is not perpendicular to its ggHat
    "seed_table6_frame": bad(BASE, "vscmg[2].gsHat0_B", "[0.0, 0.0, 1.0]", "orthonormal", named="vscmg[2]"),
    "not_toml": ("[hub\nmHub = 1", "-", "not valid TOML"),
    "unknown_table": (BASE + "\n[thrusters]\nn = 2\n", "thrusters", "unknown table"),
    "partial_steps": bad(BASE, "integrator.duration", "1.0005", "whole number"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_scenario_exits_2_with_one_line(case, tmp_path):
    text, key, words = CASES[case]
    assert_simulate_refuses(tmp_path, case, text, key, words)


def test_missing_file(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "nope.toml"), "--backend", "casadi"]) == 2
    assert "file not found" in capsys.readouterr().err


def test_bad_output_suffix_is_refused_before_running(tmp_path, capsys):
    out = tmp_path / "traj.xlsx"
    assert main(["simulate", str(scenario_path("balanced_wheels")), "--out", str(out), "--backend", "casadi"]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "unknown format" in err and not out.exists()


def test_console_script_prints_no_traceback(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(CASES["seed_table6_frame"][0])
    p = subprocess.run([sys.executable, "-m", "vscmg.cli.main", "simulate", str(f)], capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and p.stdout == ""
    assert p.stderr.count("\n") == 1 and "vscmg[2]" in p.stderr
