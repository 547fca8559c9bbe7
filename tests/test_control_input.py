"""Bad [control] input: exit status 2, one line naming the file, the key and what is wrong, nothing
written (the same contract as every other table)."""

from __future__ import annotations

import pytest

from vscmg.model.control_table import NominalMomentum, Sampling, Schedule
from vscmg.model.scenario import load_scenario

from cli_support import assert_simulate_refuses
from control_cases import case_path
from toml_edit import bad, edit

BASE = case_path("pyramid_slew60").read_text()

CASES = {
    "period_not_a_multiple": bad(BASE, "control.fsw_dt", "0.0105", "multiple"),
    "period_shorter_than_dt": bad(BASE, "control.fsw_dt", "0.0005", "multiple"),
    "zero_K": bad(BASE, "control.K", "0.0", "positive"),
    "negative_P": bad(BASE, "control.P", "-370.0", "positive"),
    "zero_K_gammaDot": bad(BASE, "control.K_gammaDot", "0.0", "positive"),
    "negative_mu": bad(BASE, "control.mu", "-1.0", "negative"),
    "weights_wrong_length": bad(BASE, "control.W0_s", "[200.0, 200.0, 200.0]", "expected 4"),
    "weight_not_positive": bad(BASE, "control.W_g", "[1.0, 1.0, 0.0, 1.0]", "positive", named="control.W_g[2]"),
    "weight_not_a_number": bad(BASE, "control.W_g", '[1.0, "a", 1.0, 1.0]', "number", named="control.W_g[1]"),
    "unknown_key": bad(BASE, "control.Kd", "1.0", "unknown key"),
    "unknown_schedule": bad(BASE, "control.schedule", '"fsw_last"', "unknown schedule"),
    "missing_gain": bad(BASE, "control.K", None, "missing"),
    "law_type": bad(BASE, "control.controlLawType", "2", "0 or 1"),
    "negative_limit": bad(BASE, "control.integralLimit", "-0.1", "negative"),
    "target_shape": bad(BASE, "control.sigma_RN", "[0.1, 0.0]", "3-vector"),
    "known_torque_shape": bad(BASE, "control.knownTorquePntB_B", "[1.0, 1.0]", "3-vector"),
    "known_torque_not_a_number": bad(BASE, "control.knownTorquePntB_B", '[1.0, "a", 1.0]', "number"),
    "known_torque_not_finite": bad(BASE, "control.knownTorquePntB_B", "[1.0, nan, 1.0]", "finite"),
    "unknown_sampling": bad(BASE, "control.sampling", '"late"', "unknown sampling"),
    "unknown_h_bar": bad(BASE, "control.h_bar", '"IW2"', "unknown h_bar"),
    "synchronous_fsw_first": (edit(edit(BASE, "control", "sampling", '"synchronous"'), "control", "schedule",
                                   '"fsw_first"'), "control.sampling", "fsw_first"),
    "zero_nominal_momentum": (edit(edit(BASE, "vscmg", "Omega", "-418.87902047863906", 0), "vscmg", "Omega",
                                   "-418.87902047863906", 1), "vscmg.Omega", "h_bar"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_control_table_exits_2_with_one_line(case, tmp_path):
    text, key, words = CASES[case]
    assert_simulate_refuses(tmp_path, case, text, key, words)


def test_the_defaults_are_basilisks(tmp_path):
    """Optional keys left out: integralLimit 0, law 0, dyn_first, Basilisk's sampling and h_bar from Js;
    one number as a weight applies to every device."""
    text = BASE
    for k in ("schedule", "controlLawType"):
        text = edit(text, "control", k, None)
    f = tmp_path / "defaults.toml"
    f.write_text(text)
    c = load_scenario(f).control
    assert (c.integralLimit, c.controlLawType, c.schedule, c.sampling, c.h_bar, c.knownTorquePntB_B) == (
        0.0, 0, Schedule.DYN_FIRST, Sampling.BASILISK, NominalMomentum.JS, (0.0, 0.0, 0.0))
    assert c.W0_s == (200.0,) * 4 and c.W_g == (1.0,) * 4 and c.steps_per_fsw == 10
