"""Load a seed scenario, simulate it, read a state and compare with the seed's truth values.

    python examples/simulate_seed.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from vscmg.model.scenario import load_scenario
from vscmg.sim import simulate
from vscmg.sim.plot import plot_simulation

HERE = Path(__file__).resolve().parent
SEED_SIGMA_BN = [0.000201662012765, 2.92123940252e-05, 4.15606551702e-06]  # test-description.tex

scenario = load_scenario(HERE / "scenarios" / "jitter_fully_coupled_gravity.toml")
result = simulate(scenario, log_every=10)
sigma = result.state("sigma_BN")  # final attitude (MRP)
print("final sigma_BN:", sigma)
print("relative error against the seed:", np.linalg.norm(sigma - SEED_SIGMA_BN) / np.linalg.norm(SEED_SIGMA_BN))
print("wheel speeds [rad/s]:", result.state("Omega"))
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(".")
plot_simulation(result, str(out / "jitter_fully_coupled_gravity.png"))
