"""Actuator-command conditioning against Basilisk's ConfigureVSCMGRequests.

The cases (saturation, deadband, speed cut-off, Coulomb friction, linear friction bands) and their
expected applied torques are Basilisk 2.12.1's outputs, recorded in ``vscmg.oracle.requests``; the
oracle test reruns Basilisk live on the same cases.
"""

from __future__ import annotations

import numpy as np
import pytest

from vscmg.model.build import build_model
from vscmg.model.layout import Layout
from vscmg.model.params import ParamMode, pack
from vscmg.oracle.requests import CONFIGURE_REQUEST_CASES, case_spacecraft

# Conditioning is a few additions and one division per torque: reproduce Basilisk to round-off
# (one unit in the last place of the torque, and exactly where the result is 0).
TOL = 4e-16


@pytest.fixture(scope="module")
def conditioner():
    sc = case_spacecraft(CONFIGURE_REQUEST_CASES[:1])
    model = build_model(sc, ParamMode.VECTOR)  # one build serves every case (same shape)
    return model


def ours(model, case):
    sc = case_spacecraft([case])
    lay = Layout(sc.shape)
    x = np.zeros(lay.nx)
    x[lay.gammaDot] = case["gammaDot"]
    x[lay.Omega] = case["Omega"]
    u = np.array([case["u_g_cmd"], case["u_s_cmd"]])
    ua = np.array(model["condition"](x, u, pack(sc))).ravel()
    return ua[1], ua[0]  # (u_s, u_g)


@pytest.mark.parametrize("case", CONFIGURE_REQUEST_CASES, ids=[c["name"] for c in CONFIGURE_REQUEST_CASES])
def test_applied_torques_match_basilisk(conditioner, case):
    us, ug = ours(conditioner, case)
    es, eg = case["expected"]
    assert abs(us - es) <= TOL * max(1.0, abs(es))
    assert abs(ug - eg) <= TOL * max(1.0, abs(eg))


@pytest.mark.oracle
def test_recorded_cases_are_what_basilisk_gives_now():
    from vscmg.oracle.requests import run_cases

    live = run_cases(CONFIGURE_REQUEST_CASES)
    for case, got in zip(CONFIGURE_REQUEST_CASES, live):
        assert got == pytest.approx(case["expected"], rel=0, abs=1e-15), case["name"]


def test_conditioning_off_passes_commands_through(conditioner):
    case = dict(CONFIGURE_REQUEST_CASES[0], device={}, gammaDot=0.3, Omega=-250.0, u_s_cmd=0.7, u_g_cmd=-1.1)
    assert ours(conditioner, case) == (0.7, -1.1)
