"""`vscmg slew`: the summary, --json, --out, --plot; infeasible problems exit 1, bad files exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vscmg.codegen import compiler_available

from cli_support import assert_refused, run_main as run_cli
from ocp_common import PROBLEM, TEST_OPT
from toml_edit import bad, edit

BASE = PROBLEM.read_text()
QUICK = [f"--opt={TEST_OPT}", "--no-progress"]
FAST = [*QUICK, "--starts", "1"]


BAD = {
    "missing_key": bad(BASE, "slew.duration", None, "missing"),
    "unknown_key": bad(BASE, "slew.durration", "20.0", "unknown key"),
    "fractional_intervals": bad(BASE, "slew.intervals", "100.5", "whole number"),
    "zero_intervals": bad(BASE, "slew.intervals", "0", "between 1"),
    "negative_duration": bad(BASE, "slew.duration", "-20.0", "positive"),
    "zero_weight": bad(BASE, "slew.wheel_torque_weight", "0.0", "positive"),
    "empty_band": bad(BASE, "slew.Omega_min", "700.0", "empty", named="slew.Omega_max"),
    "start_outside_band": bad(BASE, "slew.Omega_max", "400.0", "outside", named="vscmg[0].Omega"),
    "start_too_fast": bad(BASE, "vscmg[2].gammaDot", "2.0", "beyond"),
    "target_shape": bad(BASE, "slew.sigma_BN_final", "[0.2, 0.0]", "3-vector"),
    "target_nan": bad(BASE, "slew.sigma_BN_final", "[nan, 0.0, 0.0]", "finite"),
    "jitter_device": bad(BASE, "vscmg[1].model", '"jitter_simple"', "balanced"),
    "conditioning_key": bad(BASE, "vscmg[3].u_g_max", "5.0", "conditioning"),
    "manipulability_negative": (edit(BASE, "slew", "manipulability_min", "-1.0"), "slew.manipulability_min",
                                "negative"),
    "manipulability_above_start": (edit(BASE, "slew", "manipulability_min", "2.0"), "slew.manipulability_min",
                                   "start state breaks"),
    "no_slew_table": (BASE.split("[slew]")[0], "slew", "missing"),
    "integrator_table": (BASE + "\n[integrator]\nmethod = \"rk4\"\ndt = 0.1\nduration = 1.0\n", "integrator",
                         "unknown table"),
    "bad_hub": bad(BASE, "hub.mHub", "-1.0", "positive"),
    "not_toml": ("[slew\nduration = 1", "-", "not valid TOML"),
    "zero_starts": bad(BASE, "slew.starts", "0", "between 1"),
    "unknown_solver": bad(BASE, "slew.solver", '"snopt"', "unknown solver"),
    "fatrop_with_node_constraint": (edit(edit(BASE, "slew", "solver", '"fatrop"'), "slew", "manipulability_min", "0.1"),
                                    "slew.solver", "fatrop"),
    "duration_bounds_reversed": (edit(edit(edit(BASE, "slew", "duration", '"free"'), "slew", "duration_min", "30.0"),
                                      "slew", "duration_max", "10.0"), "slew.duration_max", "reversed"),
    "free_duration_without_bounds": bad(BASE, "slew.duration", '"free"', "needs", named="slew.duration_min"),
    "duration_word": bad(BASE, "slew.duration", '"fast"', '"free"'),
    "time_weight_fixed_duration": bad(BASE, "slew.time_weight", "1.0", "only with"),
    "negative_time_weight": (edit(edit(edit(edit(BASE, "slew", "duration", '"free"'), "slew", "duration_min", "10.0"),
                                       "slew", "duration_max", "30.0"), "slew", "time_weight", "-1.0"),
                             "slew.time_weight", "must not be negative"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_problem_file_exits_2(tmp_path, case):
    text, key, words = BAD[case]
    f = tmp_path / "bad.toml"
    f.write_text(text)
    assert_refused(*run_cli(["slew", str(f), "--json", *FAST]), str(f), key, words)


def test_missing_file_exits_2(tmp_path):
    status, _, err = run_cli(["slew", str(tmp_path / "nope.toml"), *FAST])
    assert status == 2 and "file not found" in err


@pytest.mark.parametrize("flag, value", [("--starts", "0"), ("--workers", "0"), ("--singular-threshold", "-1"),
                                         ("--solver", "snopt")])
def test_bad_option_exits_2_before_solving(flag, value):
    assert_refused(*run_cli(["slew", str(PROBLEM), *QUICK, flag, value]), flag, str(PROBLEM))


def test_quick_and_starts_together_are_refused():
    assert_refused(*run_cli(["slew", str(PROBLEM), *QUICK, "--quick", "--starts", "4"]), "--quick", str(PROBLEM))


@pytest.mark.parametrize("flag, name", [("--out", "traj.txt"), ("--plot", "plot.gif")])
def test_bad_output_path_exits_2_before_solving(tmp_path, flag, name):
    status, _, err = run_cli(["slew", str(PROBLEM), flag, str(tmp_path / name), *FAST])
    assert status == 2 and "unknown format" in err


needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler")


@needs_cc
def test_infeasible_problem_exits_1_with_a_message(tmp_path):
    """60 deg in 2 s with these limits: IPOPT proves it infeasible; the user reads why, not a traceback."""
    f = tmp_path / "too_fast.toml"
    f.write_text(edit(edit(BASE, "slew", "duration", "2.0"), "slew", "intervals", "10"))
    status, out, err = run_cli(["slew", str(f), *FAST])
    assert status == 1 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert "no solution" in lines[0] and "Infeasible_Problem_Detected" in lines[0] and "too tight" in lines[0]


@pytest.fixture(scope="module")
def json_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("slew")
    status, out, err = run_cli(["slew", str(PROBLEM), "--json", "--out", str(d / "slew.npz"),
                                "--plot", str(d / "slew.png"), *QUICK])  # the default global search
    return status, out, err, d


@needs_cc
def test_json_summary(json_run):
    status, out, err, _ = json_run
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "singular gimbal array" in warnings[0]
    assert status == 0 and out.count("\n") == 1
    s = json.loads(out)
    for k in ("status", "objective", "iterations", "solve_s", "final_attitude_error", "max_violation", "replay"):
        assert k in s, k
    assert s["status"] == "Solve_Succeeded" and s["max_violation"] < 1e-8
    starts = s["starts"]  # the default global search: every refined start listed, the best of them returned,
    search = s["search"]  # with the screened optima and why the screening stopped
    assert len(starts) > 1 and search["screened"] > len(starts) and search["stop"]
    assert s["objective"] == min(r["objective"] for r in starts) and 1 <= s["starts_reached_best"] <= len(starts)
    assert search["optima"][0]["objective"] == s["objective"] and search["screen_optima"]
    assert search["path_search"]["screened"] >= 1 and search["path_search"]["refined"] >= 1  # searched twice
    assert sum(r["best"] for r in starts) == 1
    sing = s["singularity"]  # the optimum flies through a singular array: reported from the flown samples
    assert sing["singular"] and sing["time_below"] > 1.0 and sing["manipulability_min"] < 1e-6
    assert sing["samples"] == "flown"
    r = s["replay"]  # the path bounds hold in flight (the floor: 1 %)
    assert r["final_attitude_error"] < 1e-4 and r["largest_bound_excess"] <= 0.01
    parts = s["time_parts"]  # the time covers every part of the command
    assert set(parts) >= {"solve", "replay", "output", "plot", "total"}
    assert parts["total"] >= parts["solve"] + parts["replay"] + parts["output"] + parts["plot"] - 1e-6
    assert r["torques"]["gimbal"]["feedback_peak_ratio"] < 0.05
    for k in ("final_rate_error", "largest_bound_excess_kind", "gains"):
        assert k in r


@needs_cc
def test_npz_and_plot_are_written(json_run):
    _, out, _, d = json_run
    z = np.load(d / "slew.npz")
    assert z["x"].shape == (101, 24) and z["u"].shape == (100, 8)
    assert list(z["state_names"])[6] == "sigma_BN[0]"
    assert z["replay_x"].shape == (2001, 24) and z["replay_u_fb"].shape == (2000, 8)
    assert json.loads(str(z["summary"]))["objective"] == pytest.approx(json.loads(out)["objective"])
    png = (d / "slew.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 50000
    assert not list(d.glob("*.part"))


@needs_cc
def test_text_summary_and_csv(tmp_path):
    csv = tmp_path / "slew.csv"
    status, out, err = run_cli(["slew", str(PROBLEM), "--out", str(csv), "--no-replay", *FAST])
    assert status == 0
    for words in ("Solve_Succeeded", "objective", "iterations", "solving", "final attitude error",
                  "largest constraint violation"):
        assert words in out, words
    header = csv.read_text().splitlines()[0].split(",")
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert header[0] == "t" and "u_g[0]" in header and header[-1] == "manipulability"
    assert data.shape == (101, len(header)) and data[-1, 0] == pytest.approx(20.0)
    i = header.index("sigma_BN[0]")
    assert data[-1, i] == pytest.approx(0.2679491924311227, abs=1e-12)


@needs_cc
def test_quick_searches_once():
    """--quick: the first search alone (screened with the bounds at the nodes), no second search."""
    status, out, _ = run_cli(["slew", str(PROBLEM), "--json", "--no-replay", "--quick", *QUICK])
    s = json.loads(out)
    assert status == 0 and s["search"]["relaxed"] and s["search"]["path_search"] is None
    assert len(s["starts"]) == s["search"]["polished"]


@needs_cc
def test_verbose_json_keeps_stdout_for_the_json(tmp_path):
    """--verbose shows IPOPT's log; with --json it goes to stderr so stdout stays one JSON object."""
    status, out, err = run_cli(["slew", str(PROBLEM), "--json", "--verbose", "--no-replay", *FAST])
    assert status == 0
    assert json.loads(out)["status"] == "Solve_Succeeded"
    assert "EXIT: Optimal Solution Found" in err and "iter    objective" in err
