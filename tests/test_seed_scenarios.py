"""The seed's four integrated scenarios: final position and attitude against the seed's truth values,
and the conserved quantities (docs/scenarios.md says which, per scenario)."""

from __future__ import annotations

import numpy as np
import pytest

from vscmg.model.scenario import load_scenario
from vscmg.sim import Backend, simulate
from vscmg.sim.plot import relative_drift

from conftest import CONSERVED, SEED_SCENARIOS, SEED_TRUTH, scenario_path

SEED_TOL = 1e-7  # the seed's own tolerance on position and attitude (relative)
CONSERVATION_TOL = 1e-10  # the seed's tolerance on energy and momentum conservation (relative)
BACKENDS = [Backend.CASADI, Backend.COMPILED]


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.fixture(scope="module", params=[(n, b) for n in SEED_SCENARIOS for b in BACKENDS],
                ids=lambda nb: f"{nb[0]}-{nb[1].value}")
def run(request):
    name, backend = request.param
    if backend is Backend.COMPILED:
        codegen = pytest.importorskip("vscmg.codegen")
        if not getattr(codegen, "compiler_available", lambda: False)():
            pytest.skip("no C compiler")
    return name, simulate(load_scenario(scenario_path(name)), backend, log_every=10, progress=False)


def test_final_position_matches_seed(run):
    name, res = run
    assert _rel(res.state("r_BN_N"), SEED_TRUTH[name][0]) < SEED_TOL


def test_final_attitude_matches_seed(run):
    name, res = run
    assert _rel(res.state("sigma_BN"), SEED_TRUTH[name][1]) < SEED_TOL


@pytest.mark.parametrize("quantity", ["totOrbEnergy", "totRotEnergy", "totOrbAngMomPntN_N", "totRotAngMomPntC_N"])
def test_conserved_quantities(run, quantity):
    name, res = run
    drift = relative_drift(res.energy[quantity])
    if quantity in CONSERVED[name]:
        assert drift.max() < CONSERVATION_TOL
    else:
        # torques or jitter forces do work here: the figure must visibly change (a model that drops
        # the jitter force or the commanded torque would keep it constant)
        assert drift.max() > 1e-8
