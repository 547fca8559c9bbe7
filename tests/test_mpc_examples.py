"""The MPC example scenarios of examples/mpc/: each loads as an MPC scenario; the seed3_slew30 pair flies
the case of examples/control/seed3_slew30.toml (its spacecraft, start, target and duration) with bounds
Basilisk's own flight of that case respects, the shrinking one re-solves the slew problem of
examples/problems/seed3_slew30.toml, and the receding one keeps its bounds in closed loop.

The chain's envelope is Basilisk 2.12.1's (examples/control/seed3_slew30.bsk.json), not our flight."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from vscmg.model.mpc_table import BOUND_KEYS
from vscmg.model.scenario import load_scenario
from vscmg.mpc.loop import simulate_mpc
from vscmg.ocp import load_problem

ROOT = Path(__file__).resolve().parents[1]
MPC = ROOT / "examples" / "mpc"
CONTROL = ROOT / "examples" / "control" / "seed3_slew30.toml"
SEED3 = {"receding": MPC / "seed3_slew30_receding.toml", "shrinking": MPC / "seed3_slew30_shrinking.toml"}


@pytest.mark.parametrize("path", sorted(MPC.glob("*.toml")), ids=lambda p: p.stem)
def test_every_mpc_example_loads(path):
    """Every example is an MPC scenario (no [control]) of the form its name says."""
    sc = load_scenario(path)
    assert sc.control is None and sc.mpc is not None
    assert sc.mpc.form.value in path.stem


@pytest.mark.parametrize("form", sorted(SEED3))
def test_the_seed3_examples_fly_the_control_case(form):
    """The same spacecraft, start, integrator and target as the closed-loop case, and bounds Basilisk's
    chain keeps on it over its 120 s (its peak commanded torques and sampled gimbal rate, its sampled
    wheel speeds), with the gimbal-rate bound 0.5 rad/s above its 0.33 (a bound the chain does not reach
    would make the comparison hold the MPC alone)."""
    sc, ctl = load_scenario(SEED3[form]), load_scenario(CONTROL)
    assert sc.spacecraft == ctl.spacecraft and sc.integrator == ctl.integrator
    assert sc.mpc.sigma_RN == ctl.control.sigma_RN
    bsk = json.loads(CONTROL.with_suffix(".bsk.json").read_text())["closed_loop"]
    c = sc.mpc
    assert bsk["peak_gimbal_torque"] <= c.u_g_max and bsk["peak_wheel_torque"] <= c.u_s_max
    assert bsk["peak_gammaDot_sampled"] <= c.gammaDot_max
    assert c.Omega_min <= min(bsk["Omega_min_sampled"]) and max(bsk["Omega_max_sampled"]) <= c.Omega_max


def test_the_seed3_shrinking_mpc_solves_the_slew_problem():
    """examples/problems/seed3_slew30.toml is the shrinking MPC's problem: the same spacecraft and start,
    target, end time, grid, objective weight and bounds."""
    sc, p = load_scenario(SEED3["shrinking"]), load_problem(ROOT / "examples" / "problems" / "seed3_slew30.toml")
    c = sc.mpc
    assert p.spacecraft == sc.spacecraft and p.sigma_BN_final == c.sigma_RN
    assert (p.duration, p.intervals, p.steps_per_interval) == (c.end_time, c.intervals, c.steps_per_interval)
    assert p.wheel_torque_weight == c.wheel_torque_weight
    assert all(getattr(p, k) == getattr(c, k) for k in BOUND_KEYS)


def first_seconds(**mpc):
    """The first 3 s of the receding example on the CasADi VM (13 calls), ``mpc`` keys replaced."""
    sc = load_scenario(SEED3["receding"])
    sc = dataclasses.replace(sc, integrator=dataclasses.replace(sc.integrator, duration=3.0),
                             mpc=dataclasses.replace(sc.mpc, **mpc))
    return sc, simulate_mpc(sc, "casadi")


def test_the_seed3_receding_mpc_keeps_its_bounds():
    """The seed3 spacecraft turning out of rest at full torque: every torque bound is pressed (the
    applied torques are clamped to them), the gimbal rate rides its bound's 2 % margin and never exceeds
    the bound on any RK4 step of the flight, the wheel speeds stay in the band (the third wheel turning
    the other way), no call falls back."""
    sc, res = first_seconds()
    c, s, n = sc.mpc, res.summary(), res.layout.n
    u = np.abs(res.mpc["u"])
    assert u[:, :n].max() <= c.u_g_max and u[:, n:].max() <= c.u_s_max
    assert u[:, :n].max() > 0.95 * c.u_g_max and u[:, n:].max() > 0.95 * c.u_s_max
    assert s["peak_gammaDot"] > 0.95 * c.gammaDot_max
    assert all(v == 0.0 for v in s["bound_excess"].values()), s["bound_excess"]
    assert c.Omega_min <= s["Omega_range"][0] < 0 < s["Omega_range"][1] <= c.Omega_max
    assert s["mpc"]["calls"] == 13 and s["mpc"]["fallback"] == 0


def test_without_the_margin_the_seed3_flight_exceeds_the_gimbal_rate_bound():
    """What the check above holds the MPC to: with bound_margin = 0 the same 3 s exceed the gimbal-rate
    bound (by 0.4 %, the real-time iteration's departure from its plan)."""
    _, res = first_seconds(bound_margin=0.0)
    assert res.summary()["bound_excess"]["gammaDot"] > 0.002
