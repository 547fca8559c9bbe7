"""The two closed-loop cases of examples/control/ against Basilisk 2.12.1's results (*.bsk.json).

Tolerance: 1e-9 relative to each final vector's norm (1e-12 absolute where the norm is below 1e-3), as
the open-loop oracle tests; the closed-loop figures (final sigma_BR, attitude error, peak commanded
torques, peak gimbal rate) 1e-9 relative too. The runs agree to ~1e-12: the laws, their scheduling and
the one-step-stale device sample are Basilisk's. Running the textbook variants instead
(sampling = "synchronous", h_bar = "Iws") misses the reference by far more than the tolerance: the
tests can tell Basilisk's chain from a plausible other one.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from vscmg.model.control_table import NominalMomentum, Sampling
from vscmg.model.scenario import load_scenario
from vscmg.sim import Backend, simulate

from control_cases import CONTROL_CASES, STATE_KEYS, STATE_TOL, case_path, state_error

REL = 1e-9


def reference(name: str) -> dict:
    return json.loads(case_path(name).with_suffix(".bsk.json").read_text())


def worst_state_error(summary: dict, ref: dict) -> float:
    return max(state_error(summary[k], ref[k]) for k in STATE_KEYS)


@pytest.fixture(scope="module", params=CONTROL_CASES)
def flown(request):
    scn = load_scenario(case_path(request.param))
    return scn, simulate(scn, Backend.CASADI, progress=False).summary(), reference(request.param)


def test_every_final_state_matches_basilisk(flown):
    _, ours, ref = flown
    for k in STATE_KEYS:
        assert state_error(ours[k], ref[k]) < STATE_TOL, k
    assert ours["steps"] == ref["steps"]


def test_closed_loop_figures_match_basilisk(flown):
    _, ours, ref = flown
    cl = ref["closed_loop"]
    assert state_error(ours["sigma_BR"], cl["sigma_BR_final"]) < STATE_TOL
    assert ours["attitude_error_deg"]["final"] == pytest.approx(cl["att_error_deg_final"], rel=REL)
    peak = np.degrees(4 * np.arctan(cl["sigma_BR_norm_peak"]))
    assert ours["attitude_error_deg"]["peak"] == pytest.approx(peak, rel=REL)
    assert ours["peak_gimbal_torque"] == pytest.approx(cl["peak_gimbal_torque"], rel=REL)
    assert ours["peak_wheel_torque"] == pytest.approx(cl["peak_wheel_torque"], rel=REL)
    assert ours["peak_gammaDot"] == pytest.approx(cl["peak_gammaDot_sampled"], rel=REL)
    assert ours["fsw_steps"] == cl["fsw_steps"]


@pytest.mark.parametrize("variant", [{"sampling": Sampling.SYNCHRONOUS}, {"h_bar": NominalMomentum.IWS}],
                         ids=["synchronous", "h_bar_Iws"])
def test_textbook_variants_are_not_basilisk(variant):
    """Each of Basilisk's two quirks moves the pyramid's final state by much more than the tolerance."""
    name = "pyramid_slew60"
    scn = load_scenario(case_path(name))
    scn = dataclasses.replace(scn, control=dataclasses.replace(scn.control, **variant))
    ours = simulate(scn, Backend.CASADI, progress=False).summary()
    assert worst_state_error(ours, reference(name)) > 100 * STATE_TOL


def test_compiled_closed_loop_equals_the_symbolic_one():
    """The user's path (every block of FSW periods generated as C and compiled) does the symbolic
    Functions' operations: the same states and commands to 1e-13 (relative to each vector's norm)."""
    from vscmg.model.build import build_model
    from vscmg.sim.closed_loop import ClosedLoop

    scn = load_scenario(case_path("seed3_slew30"))
    scn = dataclasses.replace(scn, integrator=dataclasses.replace(scn.integrator, duration=3.0))
    model = build_model(scn.spacecraft)
    sym = ClosedLoop(model, scn).run()
    loop = ClosedLoop(model, scn, compiled=True)
    loop.compile(scn.integrator.steps)
    comp = loop.run()
    for k in STATE_KEYS:
        ref = sym.state(k)
        assert np.linalg.norm(comp.state(k) - ref) <= 1e-13 * np.linalg.norm(ref), k
    assert np.abs(comp.fsw["u"] - sym.fsw["u"]).max() <= 1e-13 * np.abs(sym.fsw["u"]).max()
    assert np.allclose(comp.energy["totRotEnergy"], sym.energy["totRotEnergy"], rtol=1e-13, atol=0)


def test_compiled_blocks_are_cached_on_what_they_depend_on(tmp_path):
    """A second run finds the library without generating C; other gains are another library."""
    from vscmg.model.build import build_model
    from vscmg.sim.closed_loop import ClosedLoop

    scn = load_scenario(case_path("pyramid_slew60"))
    scn = dataclasses.replace(scn, integrator=dataclasses.replace(scn.integrator, duration=0.5))
    model = build_model(scn.spacecraft)
    first = ClosedLoop(model, scn, compiled=True)
    first.compile(scn.integrator.steps, tmp_path)
    again = ClosedLoop(model, scn, compiled=True)
    again.compile(scn.integrator.steps, tmp_path)
    assert first.compile_seconds > 0 and again.compile_seconds == 0 and not again._periods  # nothing generated
    assert np.array_equal(first.run().x, again.run().x)
    other = dataclasses.replace(scn, control=dataclasses.replace(scn.control, K=151.0))
    third = ClosedLoop(model, other, compiled=True)
    third.compile(scn.integrator.steps, tmp_path)
    assert third.compile_seconds > 0 and len(list((tmp_path / "control").glob("cl_*"))) == 2
