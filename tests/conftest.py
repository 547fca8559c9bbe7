"""Shared fixtures: the shipped scenarios and the seed's truth values; the session's build cache."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "examples" / "scenarios"
SEED_SCENARIOS = ("balanced_wheels", "jitter_simple", "jitter_fully_coupled", "jitter_fully_coupled_gravity")

# The seed's truth values (the seed's test description; docs/scenarios.md): final r_BN_N [m] and sigma_BN.
SEED_TRUTH = {
    "balanced_wheels": (
        [-4025537.664298894, 7487128.570444949, 5249339.643828076],
        [0.0185829763256, 0.00212563436704, -0.00118728497031],
    ),
    "jitter_simple": (
        [-4025537.659558947, 7487128.570662447, 5249339.653774626],
        [0.018774477186285467, 0.0018376842577357564, -0.00023633044221463834],
    ),
    "jitter_fully_coupled": (
        [0.0970572658434, -0.195562924079, 0.191874379545],
        [0.000201909373901, 2.9217809421e-05, 4.00231302121e-06],
    ),
    "jitter_fully_coupled_gravity": (
        [-4020390.68802, 7490532.37502, 5248309.52745],
        [0.000201662012765, 2.92123940252e-05, 4.15606551702e-06],
    ),
}

# Which energy/momentum figures each seed scenario conserves (docs/scenarios.md, "What is conserved").
CONSERVED = {
    "balanced_wheels": ("totOrbEnergy", "totRotEnergy", "totOrbAngMomPntN_N", "totRotAngMomPntC_N"),
    "jitter_simple": (),
    "jitter_fully_coupled": ("totOrbEnergy", "totRotEnergy", "totOrbAngMomPntN_N", "totRotAngMomPntC_N"),
    "jitter_fully_coupled_gravity": ("totOrbEnergy", "totOrbAngMomPntN_N", "totRotAngMomPntC_N"),
}


def scenario_path(name: str) -> Path:
    return SCENARIOS / f"{name}.toml"


_SESSION_CACHE: list[Path] = []


def pytest_configure(config):
    """The suite never writes the user's build cache: every build goes to a temporary folder of the
    session (removed at its end), or to $VSCMG_TEST_CACHE_DIR when that is set (a cache kept for tests
    only, to rerun them warm)."""
    kept = os.environ.get("VSCMG_TEST_CACHE_DIR")
    if kept:
        os.environ["VSCMG_CACHE_DIR"] = kept
        return
    tmp = Path(tempfile.mkdtemp(prefix="vscmg-pytest-cache-"))
    _SESSION_CACHE.append(tmp)
    os.environ["VSCMG_CACHE_DIR"] = str(tmp)


def pytest_unconfigure(config):
    for tmp in _SESSION_CACHE:
        shutil.rmtree(tmp, ignore_errors=True)


def pytest_collection_modifyitems(config, items):
    """Oracle tests skip with a clear reason when Basilisk is not installed."""
    try:
        import Basilisk  # noqa: F401
    except ImportError:
        skip = pytest.mark.skip(reason="Basilisk (bsk) is not installed: pip install -e .[oracle]")
        for item in items:
            if "oracle" in item.keywords:
                item.add_marker(skip)
