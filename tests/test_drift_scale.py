"""What a conserved figure's drift is measured against: its scale, the sum of the magnitudes of the bodies'
terms it is made of (docs/scenarios.md, "What is conserved"), in the summary and in both plots.

The pyramid of examples/control/pyramid_slew60.toml starts with four wheel momenta that cancel:
|totRotAngMomPntC_N(0)| = 1.9e-14 N m s is round-off, and the drift relative to it read 1.155e+02. Its
scale is the four wheels' momenta summed, 4 IW1 Omega = 266.7 N m s.

Bounds: DRIFT_BOUND = 1e-12 for a run the equations conserve. The equations conserve each figure exactly;
what moves it is RK4's truncation (momentum and energy are not invariants of the discrete map, but at
these step sizes that is below round-off) and the round-off of each step, about eps = 1.1e-16 of the scale
per step, adding up like a random walk: sqrt(60000) eps = 2.7e-14 for the pyramid's 60000 steps, 3.5e-15
for the seed's 1000. 1e-12 leaves a factor of 35 above the longer walk; measured: 8e-15 (pyramid) and
1e-14 at most (seed). A model with one wrong term (the hub's gyroscopic term 0.1 % too large, the
verification's fault hook) drifts by more than FAULT_DRIFT = 1e-8 over the same seed run.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vscmg.model.build import ModelForm, ModelOptions, build_model, energy_scales_of, model_initial_state
from vscmg.model.energy import ENERGY_NAMES, SCALE_MEANING
from vscmg.model.library import random_spacecraft
from vscmg.model.scenario import load_scenario
from vscmg.sim import Backend, simulate
from vscmg.sim.conserved import drift, drift_scales, not_conserved

from cli_support import run_main
from conftest import CONSERVED, scenario_path
from control_cases import case_path

DRIFT_BOUND = 1e-12
FAULT_DRIFT = 1e-8


@pytest.fixture(scope="module")
def pyramid():
    return load_scenario(case_path("pyramid_slew60"))


def test_pyramid_scale_is_the_wheels_momenta_summed(pyramid):
    """At t = 0 the hub and the gimbals are at rest: each wheel's momentum about C is IW1 Omega."""
    sc = pyramid.spacecraft
    model = build_model(sc)
    x0 = model_initial_state(model, sc)
    H0 = np.linalg.norm(np.asarray(model.call("energy", x0)[3], dtype=float))
    scale = energy_scales_of(sc, [x0])["totRotAngMomPntC_N"]
    assert scale == pytest.approx(sum(d.IW1 * abs(d.Omega) for d in sc.vscmgs), rel=1e-14)
    assert H0 < 1e-12 * scale  # (the momenta cancel: |q0| is no scale)


def test_scales_bound_the_figures():
    """The rotational momentum's scale is at least |H| (triangle inequality), the energies' at least |E|
    (m |v_C|^2 <= sum m_b |v_b|^2): at random states of random spacecraft of every mode, with gravity."""
    rng = np.random.default_rng(4)
    for n, mode in ((1, None), (3, None), (4, None)):
        sc = random_spacecraft(rng, n, mode, gravity=True)
        model = build_model(sc)
        x = model_initial_state(model, sc)
        for _ in range(5):
            x = x + rng.normal(size=x.size) * 0.1
            figs = [np.linalg.norm(np.asarray(v, dtype=float)) for v in model.call("energy", x)]
            scales = energy_scales_of(sc, [x])
            for k, q in zip(ENERGY_NAMES, figs):
                if k != "totOrbAngMomPntN_N":
                    assert scales[k] >= q * (1 - 1e-14), k


def test_pyramid_closed_loop_conserves_momentum_on_its_scale(pyramid):
    """The issue's run: `vscmg simulate` prints the drift against the scale and names it."""
    status, out, err = run_main(["simulate", str(case_path("pyramid_slew60")), "--backend", "casadi", "--no-progress"])
    assert status == 0, err
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("totRotAngMomPntC_N"))
    assert f"({SCALE_MEANING['totRotAngMomPntC_N']})" in line and "conserved: drift" in line, line
    value = float(line.split("drift")[1].split()[0])
    assert value < DRIFT_BOUND, line
    rot = next(ln for ln in out.splitlines() if ln.strip().startswith("totRotEnergy"))
    assert "not conserved" in rot and "drift" not in rot


def _seed_run(model=None):
    scn = load_scenario(scenario_path("balanced_wheels"))
    res = simulate(scn, Backend.CASADI, log_every=10, progress=False, model=model)
    scales = drift_scales(scn.spacecraft, res)
    return {k: float(drift(res.energy[k], scales[k]).max()) for k in ENERGY_NAMES}


def test_a_conserving_run_drifts_by_round_off():
    assert set(CONSERVED["balanced_wheels"]) == set(ENERGY_NAMES)
    d = _seed_run()
    assert max(d.values()) < DRIFT_BOUND, d


def test_a_wrong_model_drifts():
    """The check can fail: the per-body form with the hub's gyroscopic term w x [I] w 0.1 % too large does
    not conserve the rotational momentum, and its drift shows it (the term does no work, w . (w x [I] w)
    = 0, so the energy stays); the same form unmutated conserves both."""
    sc = load_scenario(scenario_path("balanced_wheels")).spacecraft

    def wrong(name, e):
        return 1.001 * e if name == "hdot.gyro:hub" else e

    right = _seed_run(build_model(sc, options=ModelOptions(form=ModelForm.PER_BODY)))
    bad = _seed_run(build_model(sc, options=ModelOptions(form=ModelForm.PER_BODY, mutate=wrong)))
    assert max(right.values()) < DRIFT_BOUND, right
    assert bad["totRotAngMomPntC_N"] > FAULT_DRIFT, bad


def test_closed_loop_plot_says_what_is_conserved(pyramid, tmp_path, monkeypatch):
    """The closed-loop plot labels the rotational energy "not conserved" (the loop's torques do work) and
    the conserved figures "drift", each with its scale, as the open-loop plot does."""
    import vscmg.sim.plot_control as pc

    drawn = []
    real = pc.energy_panel

    def recording(*args, **kw):
        drawn.append(real(*args, **kw))
        return drawn[-1]

    monkeypatch.setattr(pc, "energy_panel", recording)
    short = tmp_path / "short.toml"
    short.write_text(case_path("pyramid_slew60").read_text().replace("duration = 60.0", "duration = 0.5"))
    status, _, err = run_main(["simulate", str(short), "--backend", "casadi", "--no-progress",
                               "--plot", str(tmp_path / "p.png")])
    assert status == 0, err
    assert (tmp_path / "p.png").stat().st_size > 0
    (labels,) = drawn
    why = not_conserved(pyramid.spacecraft, controlled=True)
    for k, label in labels.items():
        assert ("not conserved" in label) == (why[k] is not None) and ("drift" in label) == (why[k] is None), label
        assert SCALE_MEANING[k] in label
    assert why["totRotEnergy"] is not None and sum(v is None for v in why.values()) == 3


def test_a_sweep_case_reports_the_same_drift(tmp_path):
    """A sweep's ``drift.<figure>`` (the case runner, as a worker runs it) is the summary's drift: the
    largest over the run against the same scale, bit for bit on the same backend."""
    from vscmg.sweep import load_sweep
    from vscmg.sweep.engine import run_alone

    spec = tmp_path / "one.toml"
    spec.write_text(f"""
scenario = "{scenario_path("balanced_wheels").as_posix()}"
[sweep]
[sweep.grid]
"integrator.duration" = [0.05]
[collect]
figures = ["drift"]
""")
    sweep = load_sweep(spec)
    (case,) = sweep.cases()
    row = run_alone(sweep, case, Backend.CASADI)
    assert row["status"] == "ok", row["error"]
    scn = load_scenario(scenario_path("balanced_wheels"))
    scn = dataclasses.replace(scn, integrator=dataclasses.replace(scn.integrator, duration=0.05))
    res = simulate(scn, Backend.CASADI, progress=False)
    scales = drift_scales(scn.spacecraft, res)
    for k in ENERGY_NAMES:
        assert row[f"drift.{k}"] == float(drift(res.energy[k], scales[k]).max()), k
        assert row[f"drift.{k}"] < DRIFT_BOUND
