"""The plan's RK4 check (vscmg.ocp.replay.rk4_error): each interval integrated on the fine step from its
node with its torque, against the next node, relative to each state group's range along the plan.

Reference values (none is the check's own output):

* an independent integration: the model's own ``rk4_step`` (the simulator's step, with its MRP switch)
  called step by step from each node;
* a plan whose nodes are that integration itself, chained from the start: the check must read zero
  (to rounding), which it would not if it compared an interval's end with the wrong node;
* the reference slew from the documented guess on its own grid (0.1 s RK4 steps; flown with the servo its
  optimum ends 5e-5 rad from the target, docs/slew.md) far below the threshold, and the same slew on 25
  intervals of one RK4 step each (0.8 s steps, where RK4 is not accurate for the spacecraft's 4 rad/s
  gimbal nutation) far above it.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from vscmg.codegen import Backend, compiler_available
from vscmg.model.build import build_model
from vscmg.ocp import MultipleShooting, load_problem
from vscmg.ocp.guess import Trajectory
from vscmg.ocp.replay import RK4_GROUPS, RK4_WARN, rk4_error

from cli_support import run_main as run_cli
from ocp_common import PROBLEM, TEST_OPT
from toml_edit import edit

needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler: the compiled backend is tested")
SUBSTEPS = 5  # fine steps per interval of the checks here (the command line's default is 20)
AGREE = 1e-6  # relative: the two integrations are the same RK4 on the same xdot, apart in the last bits


@pytest.fixture(scope="module")
def method():
    return MultipleShooting(Backend.COMPILED, opt=TEST_OPT)


@pytest.fixture(scope="module")
def documented(method):
    """The reference slew from the documented guess alone (49 iterations)."""
    p = load_problem(PROBLEM)
    sol = method.solve(p, progress=False, starts=1)
    assert sol.success
    return p, sol


def _step_by_step(problem, sol, x0=None):
    """Each interval's end on SUBSTEPS steps of the model's rk4_step from its node (or, from ``x0``, the
    chained integration of every interval: the nodes of a plan on the fine step)."""
    model = build_model(problem.spacecraft)
    dt = problem.interval / SUBSTEPS
    ends, x = [], None if x0 is None else np.asarray(x0, dtype=float)
    for k in range(problem.intervals):
        y = sol.x[k] if x0 is None else x
        for _ in range(SUBSTEPS):
            y = np.array(model.call("rk4_step", y, sol.u[k], dt), dtype=float).ravel()
        ends.append(y)
        x = y
    return np.array(ends)


@needs_cc
def test_the_check_is_the_fine_integration_against_the_next_node(documented):
    p, sol = documented
    check = rk4_error(p, sol, SUBSTEPS)
    ends = _step_by_step(p, sol)
    for name in RK4_GROUPS:
        idx = getattr(sol.layout, name)
        span = max(float(np.max(np.ptp(sol.x[:, idx], axis=0))), 1e-9)
        want = float(np.max(np.abs(ends[:, idx] - sol.x[1:, idx]))) / span
        assert check["groups"][name] == pytest.approx(want, rel=AGREE), name
    assert check["value"] == max(check["groups"].values()) and check["dt"] == pytest.approx(p.interval / SUBSTEPS)
    assert check["value"] < RK4_WARN / 10 and not check["warn"]


@needs_cc
def test_a_plan_on_the_fine_step_reads_zero(documented):
    p, sol = documented
    X = np.vstack([sol.x[0], _step_by_step(p, sol, x0=sol.x[0])])
    fine = dataclasses.replace(sol, trajectory=Trajectory(X, sol.u.copy()))
    assert rk4_error(p, fine, SUBSTEPS)["value"] < 1e-9
    assert rk4_error(p, sol, SUBSTEPS)["value"] > 1e-6  # the solved plan's own RK4 steps do differ


def _coarse(tmp_path):
    f = tmp_path / "coarse.toml"
    f.write_text(edit(edit(PROBLEM.read_text(), "slew", "intervals", "25"), "slew", "steps_per_interval", "1"))
    return f


@needs_cc
def test_steps_too_coarse_for_the_motion_are_flagged(method, tmp_path):
    p = load_problem(_coarse(tmp_path))
    sol = method.solve(p, progress=False, starts=1)
    assert sol.success  # the NLP is solved on its own steps: only the fine integration shows the error
    check = rk4_error(p, sol, SUBSTEPS)
    assert check["warn"] and check["value"] > 10 * RK4_WARN


@needs_cc
def test_vscmg_slew_warns_and_reports_the_check(tmp_path):
    status, out, err = run_cli(["slew", str(_coarse(tmp_path)), "--starts", "1", "--json", "--no-replay",
                                f"--opt={TEST_OPT}", "--no-progress"])
    assert status == 0
    s = json.loads(out)
    check = s["rk4_check"]
    assert check["warn"] and check["substeps"] == 20 and set(check["groups"]) == set(RK4_GROUPS)
    warnings = [line for line in err.splitlines() if "RK4 steps" in line]
    assert len(warnings) == 1 and "too coarse" in warnings[0] and "steps_per_interval" in warnings[0]
