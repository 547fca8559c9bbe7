"""Closed-loop steps per second against Basilisk's same FSW chain, side by side, on the pyramid case.

    python bench/bench_control.py                  # examples/control/pyramid_slew60.toml, 3 repeats
    python bench/bench_control.py --repeat 5 --case seed3_slew30 --no-c

Measured interleaved, the best (minimum) of R repeats of each:

* Basilisk 2.12.1: ``ExecuteSimulation`` of the chain of docs/control.md (vscmgStateEffector and
  spacecraft every dt; simpleNav, inertial3D, attTrackingError, mrpFeedback, vscmgVelocitySteering,
  vscmgGimbalRateServo every fsw_dt; no recorders), divided by its steps
  (``vscmg.oracle.control.time_per_step``);
* the user's path: ``vscmg simulate`` on the compiled backend, as the command line runs it
  (``simulate(scenario)``): its ``wall_s`` (the blocks of FSW periods in C, the logged states' energy
  figures; not the build or the compile, which are cached) and the whole call;
* the C API (``--no-c`` to skip): the example ``control_main.c`` built from ``vscmg codegen`` output,
  its own timing of the loop of ``vscmg_api_control_step`` calls (processor time).

Wall-clock and processor time are both reported for the two Python-driven rows: the machine is shared,
and wall-clock time counts the waits for a core. The floor (issue 12): 30x on the user's path.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FLOOR = 30.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="pyramid_slew60", help="a closed-loop case of examples/control/")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-c", action="store_true", help="leave out the C API example")
    args = ap.parse_args(argv)

    from vscmg.codegen import Backend
    from vscmg.model.build import build_model
    from vscmg.model.scenario import load_scenario
    from vscmg.oracle.control import time_per_step
    from vscmg.sim import simulate
    from vscmg.sim.closed_loop import ClosedLoop

    scn = load_scenario(ROOT / "examples" / "control" / f"{args.case}.toml")
    steps, dt = scn.integrator.steps, scn.integrator.dt
    I = ClosedLoop(build_model(scn.spacecraft), scn).numbers.ISCPntB_B
    simulate(scn, Backend.COMPILED, progress=False)  # compile once (cached)
    bsk_w, bsk_c, ours_w, ours_c, whole = [], [], [], [], []
    for _ in range(args.repeat):
        w, c = time_per_step(scn.spacecraft, scn.control, dt, steps, I)
        bsk_w.append(w)
        bsk_c.append(c)
        t0 = time.perf_counter()
        res = simulate(scn, Backend.COMPILED, progress=False)
        whole.append((time.perf_counter() - t0) / steps)
        ours_w.append(res.wall_s / steps)
        ours_c.append(res.meta["cpu_s"] / steps)
    c_api = None
    if not args.no_c:
        c_api = c_api_time(scn, args.case, args.repeat) / steps
    us = 1e6
    rows = [("Basilisk 2.12.1 chain", min(bsk_w), min(bsk_c)),
            ("vscmg simulate (wall_s)", min(ours_w), min(ours_c)),
            ("vscmg simulate (whole call)", min(whole), None)]
    if c_api is not None:
        rows.append(("C API control_main.c", None, c_api))
    print(f"{args.case}: {steps} RK4 steps of {dt:g} s, FSW every {scn.control.fsw_dt:g} s "
          f"({scn.control.steps_per_fsw} steps), {scn.spacecraft.n} devices; best of {args.repeat}")
    print(f"{'':30s} {'us/step wall':>13s} {'us/step CPU':>12s} {'steps/s (CPU)':>14s} {'x Basilisk (wall, CPU)':>24s}")
    for name, w, c in rows:
        ratio_w = f"{min(bsk_w) / w:6.1f}" if w else "     -"
        ratio_c = f"{min(bsk_c) / c:6.1f}" if c else "     -"
        rate = f"{1 / c:14.0f}" if c else f"{1 / w:14.0f}"
        print(f"{name:30s} {w * us if w else float('nan'):13.3f} {c * us if c else float('nan'):12.3f} {rate} "
              f"{ratio_w:>15s} {ratio_c:>8s}")
    ratio = min(bsk_c) / min(ours_c)
    print(f"floor {FLOOR:g}x on the user's path: {'met' if ratio >= FLOOR else 'NOT met'} ({ratio:.1f}x by processor "
          f"time, {min(bsk_w) / min(ours_w):.1f}x by wall-clock)")
    return 0


def c_api_time(scn, case: str, repeat: int) -> float:
    """Best processor time of the C example's loop (it prints its own wall_s, measured with clock())."""
    from vscmg.codegen.build import find_compiler

    with tempfile.TemporaryDirectory(prefix="vscmg-bench-control-") as tmp:
        gen = Path(tmp)
        src = ROOT / "examples" / "control" / f"{case}.toml"
        subprocess.run([sys.executable, "-m", "vscmg.cli.main", "codegen", str(src), "-o", str(gen / "out"),
                        "--no-jacobians", "--name", "bench"], check=True, capture_output=True)
        subprocess.run(["make", "-s", "-C", str(ROOT / "codegen" / "c" / "example"), "control",
                        f"GEN={gen / 'out'}", f"BUILD={gen / 'build'}", "NAME=bench", f"CC={find_compiler()}"],
                       check=True, capture_output=True)
        best = float("inf")
        for _ in range(repeat):
            out = subprocess.run([str(gen / "build" / "control_example")], check=True, capture_output=True,
                                 text=True).stdout
            best = min(best, json.loads(out)["wall_s"])
        return best


if __name__ == "__main__":
    sys.exit(main())
