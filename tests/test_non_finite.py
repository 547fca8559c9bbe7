"""Non-finite output never exits 0: a start the model cannot evaluate is refused up front as bad input (a
spacecraft at the attracting centre of [gravity], or so near it that its potential energy overflows), and
a run whose state or reported energy and momentum figures are NaN or inf stops with exit status 1, one
line and nothing written."""

from __future__ import annotations

import json

import pytest

from cli_support import assert_simulate_refuses, run_main
from conftest import scenario_path
from toml_edit import edit

GRAVITY = scenario_path("jitter_fully_coupled_gravity")
WHEELS = scenario_path("balanced_wheels")
FREE = scenario_path("jitter_fully_coupled")  # no [gravity]


def test_a_spacecraft_at_the_attracting_centre_is_refused(tmp_path):
    """r_CN_NInit = 0 with gravity: mu / |r| is infinite (the run used to "succeed" with non-finite
    energy figures)."""
    text = edit(GRAVITY.read_text(), "hub", "r_CN_NInit", "[0.0, 0.0, 0.0]")
    assert_simulate_refuses(tmp_path, "centre", text, "hub.r_CN_NInit", "is zero with [gravity]", "attracting centre")


def test_a_start_so_near_the_centre_that_its_potential_overflows_is_too_small(tmp_path):
    text = edit(GRAVITY.read_text(), "hub", "r_CN_NInit", "[1e-320, 0.0, 0.0]")
    assert_simulate_refuses(tmp_path, "near", text, "hub.r_CN_NInit", "too small", "potential energy")


def test_without_gravity_the_origin_is_a_start_like_any_other(tmp_path):
    f = tmp_path / "origin.toml"
    assert "[gravity]" not in FREE.read_text()
    f.write_text(edit(FREE.read_text(), "hub", "r_CN_NInit", "[0.0, 0.0, 0.0]"))
    status, out, err = run_main(["simulate", str(f), "--backend", "casadi", "--no-progress", "--json"])
    assert status == 0, err
    assert all(v is not None for v in json.loads(out)["totRotEnergy"].values())


@pytest.mark.parametrize("option", [[], ["--out", "t.csv"], ["--json"]], ids=["summary", "out", "json"])
def test_a_figure_that_overflows_stops_the_run_with_exit_1(tmp_path, option):
    """A wheel speed of 1e160 rad/s is a finite state, but its kinetic energy (J Omega^2 ~ 1e320) is not:
    with no step to take, the state check never fires, and the run reported totRotEnergy = inf (drift
    nan) with exit status 0."""
    f = tmp_path / "fast.toml"
    text = edit(WHEELS.read_text(), "vscmg", "Omega", "1e160")
    f.write_text(edit(text, "integrator", "duration", "0.0"))
    argv = ["simulate", str(f), "--backend", "casadi", "--no-progress",
            *[str(tmp_path / a) if a.endswith(".csv") else a for a in option]]
    status, out, err = run_main(argv)
    assert status == 1, (status, out, err)
    assert out == "" and "Traceback" not in err
    assert err.strip().splitlines() == [f"vscmg simulate: error: {f}: the totRotEnergy figure is not finite at step 0 "
                                        "(t = 0 s); nothing written"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fast.toml"]


def test_a_state_that_overflows_mid_run_stops_it_with_exit_1(tmp_path):
    f = tmp_path / "fast.toml"
    f.write_text(edit(WHEELS.read_text(), "vscmg", "Omega", "1e160"))
    status, out, err = run_main(["simulate", str(f), "--backend", "casadi", "--no-progress"])
    assert status == 1 and out == "" and "Traceback" not in err, (status, err)
    assert "is not finite" in err and len(err.strip().splitlines()) == 1
