"""Bad [control] input: exit status 2, one line naming the file, the key and what is wrong, nothing
written (the same contract as every other table)."""

from __future__ import annotations

import pytest

from vscmg.model.control_table import NominalMomentum, Sampling, Schedule
from vscmg.model.scenario import load_scenario

from cli_support import assert_simulate_refuses
from control_cases import case_path
from toml_edit import edit

BASE = case_path("pyramid_slew60").read_text()

CASES = {
    "period_not_a_multiple": (edit(BASE, "control", "fsw_dt", "0.0105"), "control.fsw_dt", "multiple"),
    "period_shorter_than_dt": (edit(BASE, "control", "fsw_dt", "0.0005"), "control.fsw_dt", "multiple"),
    "zero_K": (edit(BASE, "control", "K", "0.0"), "control.K", "positive"),
    "negative_P": (edit(BASE, "control", "P", "-370.0"), "control.P", "positive"),
    "zero_K_gammaDot": (edit(BASE, "control", "K_gammaDot", "0.0"), "control.K_gammaDot", "positive"),
    "negative_mu": (edit(BASE, "control", "mu", "-1.0"), "control.mu", "negative"),
    "weights_wrong_length": (edit(BASE, "control", "W0_s", "[200.0, 200.0, 200.0]"), "control.W0_s", "expected 4"),
    "weight_not_positive": (edit(BASE, "control", "W_g", "[1.0, 1.0, 0.0, 1.0]"), "control.W_g[2]", "positive"),
    "weight_not_a_number": (edit(BASE, "control", "W_g", '[1.0, "a", 1.0, 1.0]'), "control.W_g[1]", "number"),
    "unknown_key": (edit(BASE, "control", "Kd", "1.0"), "control.Kd", "unknown key"),
    "unknown_schedule": (edit(BASE, "control", "schedule", '"fsw_last"'), "control.schedule", "unknown schedule"),
    "missing_gain": (edit(BASE, "control", "K", None), "control.K", "missing"),
    "law_type": (edit(BASE, "control", "controlLawType", "2"), "control.controlLawType", "0 or 1"),
    "negative_limit": (edit(BASE, "control", "integralLimit", "-0.1"), "control.integralLimit", "negative"),
    "target_shape": (edit(BASE, "control", "sigma_RN", "[0.1, 0.0]"), "control.sigma_RN", "3-vector"),
    "unknown_sampling": (edit(BASE, "control", "sampling", '"late"'), "control.sampling", "unknown sampling"),
    "unknown_h_bar": (edit(BASE, "control", "h_bar", '"IW2"'), "control.h_bar", "unknown h_bar"),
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
    assert (c.integralLimit, c.controlLawType, c.schedule, c.sampling, c.h_bar) == (
        0.0, 0, Schedule.DYN_FIRST, Sampling.BASILISK, NominalMomentum.JS)
    assert c.W0_s == (200.0,) * 4 and c.W_g == (1.0,) * 4 and c.steps_per_fsw == 10
