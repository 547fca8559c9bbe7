"""Microseconds per RK4 step: our simulator against Basilisk on the four seed scenarios.

Run side by side in one process: ``python bench/bench_simulate.py [--steps N] [--repeat R]``.
Our time is the integration only (``SimResult.wall_s``: no model build or compile), Basilisk's is
``ExecuteSimulation`` only; the best of R repeats for both. Needs the oracle extra (bsk).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from vscmg.model.params import Integrator, Scenario
from vscmg.model.scenario import load_scenario
from vscmg.oracle.basilisk import time_per_step
from vscmg.sim import Backend, prepare_model, simulate

SCENARIOS = Path(__file__).resolve().parents[1] / "examples" / "scenarios"
NAMES = ("balanced_wheels", "jitter_simple", "jitter_fully_coupled", "jitter_fully_coupled_gravity")


def ours_us_per_step(scn: Scenario, backend: Backend, steps: int, repeat: int) -> float:
    model, _ = prepare_model(scn, backend)
    scn = Scenario(scn.spacecraft, Integrator("rk4", scn.integrator.dt, steps * scn.integrator.dt), scn.source)
    best = min(simulate(scn, backend, log_every=steps, progress=False, model=model).wall_s for _ in range(repeat))
    return 1e6 * best / steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--backends", default="casadi,compiled")
    args = ap.parse_args()
    backends = [Backend(b) for b in args.backends.split(",")]
    head = f"{'scenario':<30}{'Basilisk us/step':>18}" + "".join(
        f"{b.value + ' us/step':>20}{'speed-up':>10}" for b in backends)
    print(head)
    print("-" * len(head))
    for name in NAMES:
        scn = load_scenario(SCENARIOS / f"{name}.toml")
        bsk = 1e6 * min(time_per_step(scn.spacecraft, scn.integrator.dt, args.steps) for _ in range(args.repeat))
        row = f"{name:<30}{bsk:>18.2f}"
        for b in backends:
            us = ours_us_per_step(scn, b, args.steps, args.repeat)
            row += f"{us:>20.2f}{bsk / us:>9.1f}x"
        print(row, flush=True)


if __name__ == "__main__":
    main()
