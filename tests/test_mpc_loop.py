"""The closed loop through the MPC (vscmg.mpc.loop, vscmg simulate): the bounds hold on the flown
trajectory, the slew arrives on time at nearly the optimum's cost, the MPC runs on Basilisk's schedule,
and the command line reports, writes and refuses as it does for every scenario.

The comparison numbers come from IPOPT (vscmg slew's optimum of the same problem) and from Basilisk's
documented task schedule, never from the MPC itself."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from vscmg.model.scenario import read_toml, scenario_from_dict
from vscmg.mpc.loop import simulate_mpc
from vscmg.ocp import MultipleShooting, SlewProblem

from cli_support import run_main
from toml_edit import edit

ROOT = Path(__file__).resolve().parents[1]
SHRINKING = ROOT / "examples" / "mpc" / "pyramid_slew60_shrinking.toml"
DT = 0.01


def small(**mpc) -> dict:
    """The reference pyramid, 10 deg about b1 in 10 s: 40 intervals of 0.25 s, then a hold 2 s ahead; the
    plant at dt = 0.01 s for 12 s."""
    _, data = read_toml(SHRINKING)
    data["mpc"].update({"intervals": 40, "period": 0.25, "steps_per_interval": 2, "warmup_iterations": 20,
                        "hold_intervals": 8,
                        "sigma_RN": [math.tan(math.radians(10) / 4), 0.0, 0.0], **mpc})
    data["integrator"].update(dt=DT, duration=12.0)
    return data


@pytest.fixture(scope="module")
def flown():
    sc = scenario_from_dict(small(), "small.toml")
    return sc, simulate_mpc(sc, "casadi")


def test_the_bounds_hold_in_flight(flown):
    """On every RK4 step of the flight: the torques within their bounds (they are clamped), the gimbal
    rate within its bound (the prediction holds it 2 % inside, bound_margin's default, at vscmg slew's
    path samples of its linearisation; the flight departs from that by the real-time iteration's
    nonlinearity: 1.3 % with no margin on this slew, the check below fails without it), the wheel
    speeds in the band, and no call fell back."""
    sc, res = flown
    cfg, s = sc.mpc, res.summary()
    u = res.mpc["u"]
    n = res.layout.n
    assert np.abs(u[:, :n]).max() <= cfg.u_g_max and np.abs(u[:, n:]).max() <= cfg.u_s_max
    assert s["peak_gammaDot"] > 0.95 * cfg.gammaDot_max  # the bound matters on this slew
    assert s["bound_excess"]["gammaDot"] == 0.0
    assert cfg.Omega_min <= s["Omega_range"][0] and s["Omega_range"][1] <= cfg.Omega_max
    assert s["mpc"]["fallback"] == 0


def test_without_the_margin_the_flight_exceeds_the_bound():
    """The margin is what holds the bound: with bound_margin = 0 the same flight exceeds it."""
    res = simulate_mpc(scenario_from_dict(small(bound_margin=0.0), "small.toml"), "casadi")
    assert res.summary()["bound_excess"]["gammaDot"] > 0.005


def test_the_slew_arrives_on_time_near_the_optimum(flown):
    """Settled to 0.01 deg within 2 s of the slew's end time, at a torque integral within 1.15 times
    vscmg slew's optimum of the same problem from the same start (IPOPT)."""
    sc, res = flown
    cfg, s = sc.mpc, res.summary()
    problem = SlewProblem(sc.spacecraft, cfg.sigma_RN, cfg.end_time, cfg.u_g_max, cfg.u_s_max, cfg.gammaDot_max,
                          cfg.Omega_min, cfg.Omega_max, intervals=cfg.intervals,
                          steps_per_interval=cfg.steps_per_interval)
    best = MultipleShooting(backend="casadi").solve(problem)
    assert best.success
    assert s["settled_s"] is not None and s["settled_s"] <= cfg.end_time + 2.0
    assert s["torque_integral"] <= 1.15 * best.objective


def test_the_mpc_runs_on_basilisks_schedule():
    """dyn_first: the commands are held over (t_k, t_k+1]; fsw_first: from t_k - dt (the first from 0),
    docs/control.md's table. So the calls' hold starts are k T and k T - dt."""
    for schedule, starts in (("dyn_first", [0.0, 0.25, 0.5, 0.75]), ("fsw_first", [0.0, 0.24, 0.49, 0.74])):
        data = small(schedule=f"{schedule}", warmup_iterations=2)
        data["integrator"]["duration"] = 0.75
        res = simulate_mpc(scenario_from_dict(data, "s.toml"), "casadi")
        assert np.allclose(res.mpc_t, starts), (schedule, res.mpc_t)


def test_vscmg_simulate_reports_and_writes(tmp_path):
    """--json holds the MPC's counts and the flown figures; --out a row per hold with the torques held
    from it and the call's status."""
    text = SHRINKING.read_text()
    for key, value in (("intervals", "40"), ("period", "0.25"), ("warmup_iterations", "2"),
                       ("sigma_RN", f"[{math.tan(math.radians(10) / 4)}, 0.0, 0.0]")):
        text = edit(text, "mpc", key, value)
    text = edit(edit(text, "integrator", "dt", "0.01"), "integrator", "duration", "0.5")
    f = tmp_path / "mpc.toml"
    f.write_text(text)
    out = tmp_path / "traj.csv"
    status, stdout, stderr = run_main(["simulate", str(f), "--backend", "casadi", "--json", "--out", str(out),
                                       "--no-progress"])
    assert status == 0, stderr
    s = json.loads(stdout)
    assert s["mpc"]["calls"] == 3 and set(s["bound_excess"]) >= {"gammaDot", "u_g", "u_s"}
    with open(out) as fh:
        rows = list(csv.reader(fh))
    assert "mpc_status" in rows[0] and "u_g[0]" in rows[0] and len(rows) == 1 + 3


def test_the_python_simulate_points_to_the_mpc():
    from vscmg.sim import simulate

    with pytest.raises(ValueError, match="simulate_mpc"):
        simulate(scenario_from_dict(small(), "s.toml"))
