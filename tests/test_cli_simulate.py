"""`vscmg simulate`: the JSON contract (README, "Command line"), trajectory files and the plot."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vscmg.cli.main import main

from conftest import SEED_TRUTH, scenario_path

CONTRACT_KEYS = {"r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B", "gamma", "gammaDot", "Omega", "totOrbEnergy",
                 "totRotEnergy", "totOrbAngMomPntN_N", "totRotAngMomPntC_N", "steps", "wall_s", "conserved"}


@pytest.fixture(scope="module")
def json_out(tmp_path_factory):
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        status = main(["simulate", str(scenario_path("jitter_fully_coupled")), "--json", "--backend", "casadi",
                       "--no-progress"])
    assert status == 0
    return buf.getvalue()


def test_json_is_one_object_with_the_contract_keys(json_out):
    assert json_out.count("\n") == 1
    out = json.loads(json_out)
    assert set(out) == CONTRACT_KEYS
    assert out["steps"] == 1000 and out["wall_s"] > 0
    assert len(out["gamma"]) == len(out["Omega"]) == 2  # devices 1 and 3 of the seed
    for k in ("totOrbEnergy", "totRotAngMomPntC_N"):
        assert set(out[k]) == {"initial", "final"}


def test_json_values_are_the_seed_truth(json_out):
    out = json.loads(json_out)
    r, s = SEED_TRUTH["jitter_fully_coupled"]
    assert np.linalg.norm(np.subtract(out["r_BN_N"], r)) / np.linalg.norm(r) < 1e-7  # seed tolerance
    assert np.linalg.norm(np.subtract(out["sigma_BN"], s)) / np.linalg.norm(s) < 1e-7


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_trajectory_file(tmp_path, suffix, capsys):
    out = tmp_path / f"traj{suffix}"
    assert main(["simulate", str(scenario_path("balanced_wheels")), "--out", str(out), "--log-every", "100",
                 "--backend", "casadi", "--no-progress"]) == 0
    if suffix == ".csv":
        header = out.read_text().splitlines()[0].split(",")
        data = np.loadtxt(out, delimiter=",", skiprows=1)
        t, sig = data[:, 0], data[:, [header.index(f"sigma_BN[{j}]") for j in range(3)]]
    else:
        z = np.load(out)
        names = list(z["state_names"])
        t, sig = z["t"], z["x"][:, [names.index(f"sigma_BN[{j}]") for j in range(3)]]
    assert t.shape == (11,) and t[-1] == pytest.approx(1.0)  # 1000 steps logged every 100, plus t = 0
    assert np.linalg.norm(sig[-1] - SEED_TRUTH["balanced_wheels"][1]) / np.linalg.norm(SEED_TRUTH["balanced_wheels"][1]) < 1e-7
    assert not list(tmp_path.glob("*.part"))


def test_plot_is_written(tmp_path):
    png = tmp_path / "run.png"
    assert main(["simulate", str(scenario_path("jitter_simple")), "--plot", str(png), "--backend", "casadi",
                 "--no-progress", "--log-every", "10"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000
