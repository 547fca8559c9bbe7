"""Bad [mpc] input: exit status 2, one line naming the file, the key and what is wrong, nothing written
(the contract of every other table); the defaults of the optional keys."""

from __future__ import annotations

from pathlib import Path

import pytest

from vscmg.model.mpc_table import Form, Hessian
from vscmg.model.control_table import Sampling, Schedule
from vscmg.model.scenario import load_scenario

from cli_support import assert_simulate_refuses
from toml_edit import bad, edit

ROOT = Path(__file__).resolve().parents[1]
SHRINKING = (ROOT / "examples" / "mpc" / "pyramid_slew60_shrinking.toml").read_text()
RECEDING = (ROOT / "examples" / "mpc" / "pyramid_slew60_receding.toml").read_text()
CONTROL = (ROOT / "examples" / "control" / "pyramid_slew60.toml").read_text()
SEED3_SHRINKING = (ROOT / "examples" / "mpc" / "seed3_slew30_shrinking.toml").read_text()
SEED3_RECEDING = (ROOT / "examples" / "mpc" / "seed3_slew30_receding.toml").read_text()

CASES = {
    "unknown_form": bad(SHRINKING, "mpc.form", '"expanding"', "unknown form"),
    "missing_form": bad(SHRINKING, "mpc.form", None, "missing"),
    "period_not_a_multiple": bad(SHRINKING, "mpc.period", "0.2005", "multiple"),
    "period_not_positive": bad(SHRINKING, "mpc.period", "0.0", "positive"),
    "intervals_zero": bad(SHRINKING, "mpc.intervals", "0", "intervals"),
    "intervals_not_whole": bad(SHRINKING, "mpc.intervals", "10.5", "intervals"),
    "steps_zero": bad(SHRINKING, "mpc.steps_per_interval", "0", "steps_per_interval"),
    "negative_torque_bound": bad(SHRINKING, "mpc.u_g_max", "-1.0", "positive"),
    "empty_wheel_band": bad(SHRINKING, "mpc.Omega_max", "100.0", "empty"),
    "target_shape": bad(SHRINKING, "mpc.sigma_RN", "[0.1, 0.0]", "3-vector"),
    "unknown_key": bad(SHRINKING, "mpc.horizon", "10", "unknown key"),
    "receding_key_in_shrinking": bad(SHRINKING, "mpc.Q_sigma", "1.0", "receding"),
    "shrinking_key_in_receding": bad(RECEDING, "mpc.terminal_weight", "1.0", "shrinking"),
    "zero_torque_weight": bad(RECEDING, "mpc.R_g", "0.0", "> 0"),
    "negative_weight": bad(RECEDING, "mpc.Q_omega", "-1.0", "negative"),
    "negative_margin": bad(SHRINKING, "mpc.bound_margin", "-0.1", "negative"),
    "margin_too_large": bad(SHRINKING, "mpc.bound_margin", "0.5", "at most 0.5"),
    "qp_iterations_zero": bad(SHRINKING, "mpc.qp_iterations", "0", "qp_iterations"),
    "hold_longer_than_horizon": bad(SHRINKING, "mpc.hold_intervals", "101", "hold_intervals"),
    "unknown_hessian": bad(SHRINKING, "mpc.hessian", '"bfgs"', "unknown hessian"),
    "unknown_schedule": bad(SHRINKING, "mpc.schedule", '"fsw_last"', "unknown schedule"),
    "synchronous_fsw_first": (edit(edit(SHRINKING, "mpc", "sampling", '"synchronous"'), "mpc", "schedule",
                                   '"fsw_first"'), "mpc.sampling", "fsw_first"),
    "start_outside_wheel_band": bad(SHRINKING, "vscmg[0].Omega", "50.0", "band"),
    "start_beyond_gimbal_rate": bad(SHRINKING, "vscmg[2].gammaDot", "2.0", "gammaDot_max"),
    "not_a_table": (SHRINKING.replace("[mpc]", "mpc = 1\n[unused]"), "mpc", "table"),
    # the seed3 examples: one band for wheels turning both ways (the third at -94.2 rad/s)
    "seed3_wheel_below_band": bad(SEED3_RECEDING, "vscmg[2].Omega", "-120.0", "band"),
    "seed3_start_beyond_gimbal_rate": bad(SEED3_SHRINKING, "vscmg[0].gammaDot", "0.6", "gammaDot_max"),
    "seed3_shrinking_key_in_receding": bad(SEED3_RECEDING, "mpc.hold_intervals", "5", "shrinking"),
    "seed3_hold_longer_than_horizon": bad(SEED3_SHRINKING, "mpc.hold_intervals", "101", "hold_intervals"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_mpc_table_exits_2_with_one_line(case, tmp_path):
    text, key, words = CASES[case]
    assert_simulate_refuses(tmp_path, case, text, key, words)


def test_control_and_mpc_together_are_refused(tmp_path):
    both = SHRINKING + CONTROL[CONTROL.index("[control]"):]
    assert_simulate_refuses(tmp_path, "both", both, "mpc", "not both")


def test_the_defaults(tmp_path):
    """Optional keys left out: Gauss-Newton, one SQP iteration per call, dyn_first with Basilisk's
    sampling; the receding terminal weights are the stage's."""
    text = RECEDING
    f = tmp_path / "defaults.toml"
    f.write_text(text)
    c = load_scenario(f).mpc
    assert (c.form, c.hessian, c.sqp_iterations, c.schedule, c.sampling) == (
        Form.RECEDING, Hessian.GAUSS_NEWTON, 1, Schedule.DYN_FIRST, Sampling.BASILISK)
    assert (c.terminal_sigma, c.terminal_omega, c.steps_per_period) == (c.Q_sigma, c.Q_omega, 250)
    assert c.manipulability_min is None


def test_the_exact_hessian_is_read(tmp_path):
    """hessian = "exact" selects the exact Hessian of the Lagrangian (docs/mpc.md)."""
    f = tmp_path / "exact.toml"
    f.write_text(RECEDING.replace("[mpc]", '[mpc]\nhessian = "exact"', 1))
    assert load_scenario(f).mpc.hessian is Hessian.EXACT
