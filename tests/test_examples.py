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
