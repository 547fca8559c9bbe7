"""Basilisk side by side (marker ``oracle``): the seed scenarios and spacecraft nobody has tuned to.

Each case runs Basilisk's vscmgStateEffector (``vscmg.oracle.basilisk``) and our simulator on the same
spacecraft, step and horizon. Tolerances (issue 2): every final state vector within 1e-9 relative to
its norm (1e-12 absolute where that norm is below 1e-3); the four energy/momentum figures at t = 0
within 1e-10 relative. Two correct RK4 implementations differ by round-off that the dynamics amplify,
so each random case is first shown to be well conditioned (docs/verification.md, "How long a comparison
with Basilisk can be"): a 1e-12 relative change of
the initial body rate moves its end by less than 1/100 of the tolerance.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from vscmg.model.build import build_model, model_initial_state
from vscmg.model.energy import ENERGY_NAMES
from vscmg.model.library import random_spacecraft
from vscmg.model.params import Mode, initial_command
from vscmg.model.scenario import load_scenario
from vscmg.sim import Backend, Simulator, simulate

from conftest import SEED_SCENARIOS, scenario_path

pytestmark = pytest.mark.oracle

STATE_KEYS = ("r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B", "gamma", "gammaDot", "Omega")
STATE_TOL, SMALL_NORM, SMALL_ABS = 1e-9, 1e-3, 1e-12
ENERGY_TOL = 1e-10


def state_error(ours, ref) -> float:
    """Relative error of one final vector (absolute, scaled to the tolerance, for small vectors)."""
    ours, ref = np.asarray(ours, float), np.asarray(ref, float)
    n = np.linalg.norm(ref)
    d = np.linalg.norm(ours - ref)
    return d / n if n >= SMALL_NORM else d * STATE_TOL / SMALL_ABS


def basilisk(sc, dt, steps):
    from vscmg.oracle.basilisk import run

    return run(sc, dt, steps)


# ------------------------------------------------------------------ the seed's four scenarios
@pytest.mark.parametrize("name", SEED_SCENARIOS)
def test_seed_scenario_matches_basilisk_live(name):
    scn = load_scenario(scenario_path(name))
    ref = basilisk(scn.spacecraft, scn.integrator.dt, scn.integrator.steps)
    ours = simulate(scn, Backend.CASADI, log_every=scn.integrator.steps, progress=False).summary()
    for k in STATE_KEYS:
        assert state_error(ours[k], ref[k]) < STATE_TOL, k
    for k in ENERGY_NAMES:
        for when in ("initial", "final"):
            assert state_error(ours[k][when], ref[k][when]) < ENERGY_TOL, (k, when)


@pytest.mark.parametrize("name", SEED_SCENARIOS)
def test_recorded_basilisk_results_are_reproduced(name):
    """The shipped *.bsk.json files are what Basilisk 2.12.1 gives now (the oracle driver is right)."""
    scn = load_scenario(scenario_path(name))
    ref = json.loads(scenario_path(name).with_suffix(".bsk.json").read_text())
    live = basilisk(scn.spacecraft, scn.integrator.dt, scn.integrator.steps)
    for k in STATE_KEYS:
        assert state_error(live[k], ref[k]) < 1e-14, k


# ------------------------------------------------------------------ random spacecraft
def random_cases():
    """24 spacecraft from a fixed seed: 1-6 devices; all-balanced, all-simple-jitter, all-fully-coupled
    and mixed modes; gravity on every third; random frames, positions, inertias and torques."""
    rng = np.random.default_rng(2026)
    mode_sets = [None, Mode.BALANCED, Mode.JITTER_SIMPLE, Mode.JITTER_FULLY_COUPLED]
    cases = []
    for k in range(24):
        sc = random_spacecraft(rng, 1 + k % 6, mode_sets[k % 4], gravity=(k % 3 == 0))
        cases.append(pytest.param(sc, 1e-3, 1000, id=f"random{k:02d}-n{sc.n}-{'mixed' if mode_sets[k % 4] is None else mode_sets[k % 4].value}-{'grav' if sc.mu else 'nograv'}"))
    # a tumble at ~1.8 rad/s for 2 s: the attitude passes 180 deg, so sigma switches to its shadow set
    sc = random_spacecraft(np.random.default_rng(7), 4, None)
    sc = dataclasses.replace(sc, hub=dataclasses.replace(sc.hub, omega_BN_BInit=(1.5, -0.8, 0.6)))
    cases.append(pytest.param(sc, 1e-3, 2000, id="tumble-mrp-switch"))
    # a rotor that is not axisymmetric (IW2 != IW3): Basilisk follows the seed's eq. 17 literally
    for mode in (Mode.BALANCED, Mode.JITTER_SIMPLE):
        sc = random_spacecraft(np.random.default_rng(8), 3, mode).with_devices(IW2=0.05, IW3=0.12)
        cases.append(pytest.param(sc, 1e-3, 1000, id=f"non-axisymmetric-{mode.value}"))
    return cases


def run_ours(sc, dt, steps, domega=0.0):
    model = build_model(sc)
    x0 = model_initial_state(model, sc)
    lay = model.layout
    x0[lay.omega_BN_B] *= 1 + domega
    res = Simulator(model, log_every=1).run(x0, initial_command(sc), dt, steps)
    return res


def conditioning(sc, dt, steps):
    """Our run and how far a 1e-12 relative nudge of the initial body rate moves its end."""
    ours = run_ours(sc, dt, steps)
    nudged = run_ours(sc, dt, steps, domega=1e-12)
    return ours, max(state_error(nudged.state(k), ours.state(k).tolist()) for k in STATE_KEYS)


@pytest.mark.parametrize("sc, dt, steps", random_cases())
def test_random_spacecraft_matches_basilisk(sc, dt, steps):
    # the longest horizon (halving from the nominal one) where the run is well conditioned
    for n in (steps, steps // 2, steps // 4):
        ours, amplification = conditioning(sc, dt, n)
        if amplification < STATE_TOL / 100:
            break
    else:
        pytest.fail(f"ill-conditioned even over {n} steps (nudge moved the end by {amplification:.2e})")
    ref = basilisk(sc, dt, n)
    for k in STATE_KEYS:
        assert state_error(ours.state(k), ref[k]) < STATE_TOL, k
    for k in ENERGY_NAMES:
        assert state_error(ours.energy[k][0], ref[k]["initial"]) < ENERGY_TOL, k
    if steps == 2000:
        assert n == steps
        jumps = np.abs(np.diff(ours.series("sigma_BN"), axis=0)).max()
        assert jumps > 0.5, "the tumble case must switch to the shadow set at least once"
