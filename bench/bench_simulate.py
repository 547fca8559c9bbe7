"""Microseconds per RK4 step on the user's path and on the bare C step, against Basilisk, in one script.

    python bench/bench_simulate.py                       # the floors table (about 2 min)
    python bench/bench_simulate.py --breakdown           # also where each microsecond goes
    python bench/bench_simulate.py --steps 100000 --repeat 5 --cases balanced_wheels

Measured side by side, interleaved, the best (minimum) of R repeats of each:

* Basilisk 2.12.1: ``ExecuteSimulation`` divided by its steps (vscmg.oracle.basilisk.time_per_step),
  the same spacecraft, dt and commands;
* the user's path: ``vscmg simulate`` on the compiled backend with default logging (every step, with
  its energy figures), as the command line runs it: ``simulate(..., keep=2)``, its ``wall_s``
  (integration, logging and energy; not the model build or compile) and the whole call;
* the bare C step: bench/bench_step.c, the generated ``<name>_rk4_step`` in a C loop (x copied back),
  -O2 -march=native, as the library is built.

Ratios Basilisk / ours with the floors of issue 13: balanced 100x, fully coupled with gravity 30x, the
4-device fully coupled pyramid 20x. The machine is shared: run it more than once (``--repeat``).

``--breakdown`` measures each piece of the path in isolation, per step (see docs/embedding.md): the
generated step alone, the C API's step (compensated sum, work set-up), one casadi.external call, the
CasADi mapaccum path over the external step (the simulator's former loop), the energy figures per
logged sample through a casadi map (former) and in the generated loop, and the state copy per sample.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_codegen import FLAGS, c_time_per_step, pyramid_fc  # noqa: E402

from vscmg.model.build import model_initial_state  # noqa: E402
from vscmg.model.params import Integrator, ParamMode, Scenario, initial_command  # noqa: E402
from vscmg.model.scenario import load_scenario  # noqa: E402
from vscmg.sim import Backend, Simulator, prepare_model, simulate  # noqa: E402

SCENARIOS = Path(__file__).resolve().parents[1] / "examples" / "scenarios"
FLOORS = {"balanced_wheels": 100, "jitter_fully_coupled_gravity": 30, "pyramid4_fully_coupled": 20}


def case(name: str) -> Scenario:
    return pyramid_fc(4) if name == "pyramid4_fully_coupled" else load_scenario(SCENARIOS / f"{name}.toml")


def with_steps(scn: Scenario, steps: int) -> Scenario:
    return Scenario(scn.spacecraft, Integrator("rk4", scn.integrator.dt, steps * scn.integrator.dt), scn.source,
                    scn.name)


def basilisk_us(scn: Scenario, steps: int) -> float:
    from vscmg.oracle.basilisk import time_per_step

    return 1e6 * time_per_step(scn.spacecraft, scn.integrator.dt, steps)


def user_path_us(scn: Scenario, model, steps: int) -> tuple[float, float]:
    """(wall_s per step, whole simulate() call per step) of the command line's run, logging every step."""
    long = with_steps(scn, steps)
    t0 = time.perf_counter()
    res = simulate(long, Backend.COMPILED, log_every=1, progress=False, model=model, keep=2)
    whole = time.perf_counter() - t0
    return 1e6 * res.wall_s / steps, 1e6 * whole / steps


def bare_step_us(scn: Scenario, steps: int) -> dict:
    r = c_time_per_step(scn, FLAGS["native"], ParamMode.BAKED, steps, 3)
    return {"rk4_step": r["rk4_step_ns"] / 1e3, "api": r["api_ns"] / 1e3}


def floors(names: list[str], steps: int, bsk_steps: int, repeat: int) -> list[dict]:
    rows = []
    print(f"{'case':30s} {'Basilisk':>9s} {'user path':>10s} {'(whole)':>8s} {'bare C':>8s} {'ratio':>7s} "
          f"{'ratio':>7s} {'floor':>6s}")
    print(f"{'':30s} {'[us]':>9s} {'[us]':>10s} {'[us]':>8s} {'[us]':>8s} {'user':>7s} {'bare':>7s}")
    for name in names:
        scn = case(name)
        model, _ = prepare_model(scn, Backend.COMPILED)
        best = {"bsk": math.inf, "user": math.inf, "whole": math.inf, "bare": math.inf}
        for _ in range(repeat):  # interleaved: the machine's load hits every column alike
            best["bsk"] = min(best["bsk"], basilisk_us(scn, bsk_steps))
            w, t = user_path_us(scn, model, steps)
            best["user"], best["whole"] = min(best["user"], w), min(best["whole"], t)
            best["bare"] = min(best["bare"], bare_step_us(scn, min(steps, 50000))["rk4_step"])
        row = {"case": name, **{f"{k}_us": v for k, v in best.items()}, "floor": FLOORS[name]}
        row["ratio_user"], row["ratio_bare"] = best["bsk"] / best["user"], best["bsk"] / best["bare"]
        ok = "ok" if row["ratio_user"] >= row["floor"] and row["ratio_bare"] >= row["floor"] else "BELOW"
        print(f"{name:30s} {best['bsk']:9.2f} {best['user']:10.3f} {best['whole']:8.3f} {best['bare']:8.3f} "
              f"{row['ratio_user']:6.1f}x {row['ratio_bare']:6.1f}x {row['floor']:5d}x {ok}", flush=True)
        rows.append(row)
    return rows


# --------------------------------------------------------------------------------------------------
# Where each microsecond goes

def _best(fn, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def breakdown(name: str, steps: int, repeat: int) -> dict:
    scn = case(name)
    model, _ = prepare_model(scn, Backend.COMPILED)
    x0 = model_initial_state(model, scn.spacecraft)
    u = initial_command(scn.spacecraft)
    dt = scn.integrator.dt
    nx = model.layout.nx
    out = {"case": name}
    bare = min((bare_step_us(scn, steps) for _ in range(repeat)), key=lambda r: r["rk4_step"])
    out["generated step alone (C loop over <name>_rk4_step)"] = bare["rk4_step"]
    out["C API step (vscmg_api_run: increment + compensated sum)"] = bare["api"]
    step = model["rk4_step"]
    n_calls = 2000
    out["one casadi.external call of rk4_step from Python"] = 1e6 * _best(
        lambda: [step(x0, u, dt) for _ in range(n_calls)], repeat) / n_calls
    block = step.mapaccum(2000)
    out["former loop: mapaccum(2000) over the external step, per step"] = 1e6 * _best(
        lambda: block(x0, u, dt), repeat) / 2000
    X = np.array(block(x0, u, dt))
    emap = model["energy"].map(X.shape[1])  # the former simulator mapped it over every logged sample
    out["former energy: energy.map over the logged samples, per sample"] = 1e6 * _best(lambda: emap(X), repeat) / X.shape[1]
    Xdm = block(x0, u, dt)
    out["former copy: DM block to numpy, per sample"] = 1e6 * _best(lambda: np.array(Xdm, dtype=float),
                                                                    repeat) / 2000
    # the generated loop
    sim = Simulator(model, log_every=1)
    loop = sim._loop  # the ctypes binding of <name>_rk4_run
    Xb, Eb = np.empty((steps, nx)), np.empty((steps, 8))

    def run_loop(every: int, energy: bool):
        x = x0.copy()
        n = steps // every
        fn, ptr = loop._fn, loop._ptr
        E = ptr(Eb) if energy else ctypes.POINTER(ctypes.c_double)()
        fn(ptr(x), ptr(np.ascontiguousarray(u)), float(dt), n, every, ptr(Xb), E)

    no_log = 1e6 * _best(lambda: run_loop(steps, False), repeat) / steps
    log_state = 1e6 * _best(lambda: run_loop(1, False), repeat) / steps
    log_all = 1e6 * _best(lambda: run_loop(1, True), repeat) / steps
    out["generated loop <name>_rk4_run, no logging, per step"] = no_log
    out["generated loop: state logged every step, per step"] = log_state
    out["generated loop: state and energy logged every step, per step"] = log_all
    out["  of which the energy figures, per sample"] = log_all - log_state
    out["  of which the state copy, per sample"] = log_state - no_log
    long = with_steps(scn, steps)
    out["user path: simulate(), compiled, logging every step: wall_s per step"] = min(
        user_path_us(scn, model, steps)[0] for _ in range(repeat))
    print(f"\n{name}: microseconds")
    for k, v in out.items():
        if k != "case":
            print(f"  {k:72s} {v:8.3f}")
    del long
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100000, help="steps of our runs (default 100000)")
    ap.add_argument("--basilisk-steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cases", nargs="*", choices=list(FLOORS), default=list(FLOORS))
    ap.add_argument("--breakdown", action="store_true", help="also where each microsecond goes")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    out = {"floors": floors(args.cases, args.steps, args.basilisk_steps, args.repeat)}
    if args.breakdown:
        out["breakdown"] = [breakdown(n, min(args.steps, 50000), args.repeat) for n in args.cases]
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
