"""The shipped example scripts run and print what they promise."""

from __future__ import annotations

import subprocess
import sys

from conftest import ROOT


def test_simulate_seed_example(tmp_path):
    p = subprocess.run([sys.executable, str(ROOT / "examples" / "simulate_seed.py"), str(tmp_path)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    err = float(p.stdout.split("relative error against the seed:")[1].split()[0])
    assert err < 1e-7  # the seed's tolerance
    assert (tmp_path / "jitter_fully_coupled_gravity.png").exists()


def test_control_vs_optimum_example(tmp_path):
    """The steering chain against the optimum: the optimum is the one `vscmg slew` finds by default on
    the reference slew (the global search reaches 6.72695714 N^2 m^2 s, the path-bounded NLP's optimum
    that a direct full-grid solve of the steered starts gives: docs/slew.md), and each flight of the
    chain costs more and settles later (the optimum is the minimum of that cost, and reaches the target
    in its 20 s)."""
    import json

    p = subprocess.run([sys.executable, str(ROOT / "examples" / "control_vs_optimum.py"), str(tmp_path)],
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr
    rows = json.loads(p.stdout.split("json: ")[1].splitlines()[0])
    opt = rows.pop("optimum (vscmg slew, 20 s)")
    assert abs(opt["J"] - 6.72695714) < 1e-6 and opt["settle"] <= 20.0  # IPOPT's tolerance is 1e-8
    assert len(rows) == 2
    for r in rows.values():
        assert r["J"] > opt["J"] and r["settle"] > opt["settle"]
    assert (tmp_path / "control_vs_optimum.png").exists()
