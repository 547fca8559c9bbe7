"""Generated C against Basilisk, side by side: one RK4 step, generation and compile times, code size, stack.

    python bench/bench_codegen.py            # everything but the 8-device Jacobian build (~3 min)
    python bench/bench_codegen.py --full     # also the 8-device build with Jacobians (~2 more min)
    python bench/bench_codegen.py --json out.json
    python bench/bench_codegen.py --skip build size --cases pyramid4_fully_coupled   # one speed case

1. Speed. For the four seed scenarios and a 4-device fully coupled pyramid: the best time per step
   over several repeats of (a) the compiled step through the C API (bench/bench_step.c: the scenario's
   state and commands, numbers baked in; -O2 portable, and -O2 -march=native), (b) the generated
   <name>_rk4_step alone, and (c) Basilisk's ExecuteSimulation divided by its steps
   (vscmg.oracle.basilisk.time_per_step, same spacecraft, dt and commands); also (d) the cached
   library through casadi.external, fold over the steps (compile_model: -O2 -march=native), the path
   of the Python simulator. Ratios Basilisk / C, with
   the floors (:data:`FLOORS`): 100x balanced, 30x fully coupled with gravity, 20x the pyramid (issue 13),
   30x simple jitter and 10x the 2-device fully coupled scenario (earlier).
2. Generation and compile (-O2) time of 1, 4 and 8 fully coupled devices (pyramid), with and without
   the Jacobians. The issue's bound: the 8-device build without Jacobians in under 60 s.
3. Code size (.text, -O2) of the double and float builds for 3 and 8 devices (every function but the
   Jacobians, and only what the C API calls: --functions with nothing more), and the stack of one
   step through the API (gcc -fstack-usage / -fcallgraph-info; libm's own stack not counted).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from vscmg.codegen import compile_model, generate, measure
from vscmg.codegen.build import find_compiler
from vscmg.model import library
from vscmg.model.build import build_model, model_initial_state
from vscmg.model.params import Integrator, Mode, ParamMode, Scenario, initial_command
from vscmg.model.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "examples" / "scenarios"
HARNESS = ROOT / "bench" / "bench_step.c"
FLOORS = {"balanced_wheels": 100, "jitter_simple": 30, "jitter_fully_coupled": 10,
          "jitter_fully_coupled_gravity": 30, "pyramid4_fully_coupled": 20}
"""Basilisk / C floors: issue 13's for balanced (100x), fully coupled with gravity (30x) and the 4-device
pyramid (20x); the earlier ones (30x, 10x) for the other two."""
FLAGS = {"portable": ["-O2"], "native": ["-O2", "-march=native"]}


def pyramid_fc(n: int) -> Scenario:
    """n fully coupled devices on a pyramid, spinning, gimbals and hub moving (no gravity)."""
    sc = library.pyramid(n, mode=Mode.JITTER_FULLY_COUPLED)
    devs = tuple(replace(d, gammaDot=0.02 * (-1) ** i, u_g=0.01, u_s=0.001) for i, d in enumerate(sc.vscmgs))
    hub = replace(sc.hub, omega_BN_BInit=(0.01, -0.02, 0.005))
    return Scenario(replace(sc, vscmgs=devs, hub=hub), Integrator("rk4", 1e-4, 0.1), f"pyramid{n}_fully_coupled",
                    f"pyramid{n}_fully_coupled")


def cases() -> list[Scenario]:
    out = [load_scenario(SCENARIOS / f"{n}.toml") for n in
           ("balanced_wheels", "jitter_simple", "jitter_fully_coupled", "jitter_fully_coupled_gravity")]
    return out + [pyramid_fc(4)]


def c_time_per_step(scn: Scenario, flags: list[str], mode: ParamMode, steps: int, repeats: int) -> dict:
    """Best ns per step of the compiled step (API and raw) for the scenario, built with ``flags``."""
    cc = find_compiler()
    model = build_model(scn.spacecraft, mode)
    with tempfile.TemporaryDirectory(prefix="vscmg-bench-") as tmp:
        t = Path(tmp)
        generate(model, t, "bm", jacobians=False, scenario=scn)
        exe = t / "bench"
        subprocess.run([cc, "-std=c99", *flags, "-Wno-unused-parameter", f"-I{t}", "-DMODEL=bm",
                        "-DMODEL_UC=BM", str(HARNESS), str(t / "bm.c"), str(t / "vscmg_api.c"),
                        "-o", str(exe), "-lm"], check=True)
        out = subprocess.run([str(exe), str(steps), str(repeats)], capture_output=True, text=True, check=True)
    res = json.loads(out.stdout)
    step = next(f for f in model.functions.items() if f[0] == "rk4_step")[1]
    res["instructions"] = int(step.n_instructions())
    return res


def external_fold_time_per_step(scn: Scenario, steps: int, repeats: int) -> float:
    """Best ns per step of the compiled library through casadi.external, ``fold`` over the steps (the
    simulator's path: one Python call per block of steps)."""
    model = compile_model(build_model(scn.spacecraft), jacobians=False)
    x0 = model_initial_state(model, scn.spacecraft)
    u = initial_command(scn.spacecraft)
    run = model["rk4_step"].fold(steps)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(x0, u, scn.integrator.dt)
        best = min(best, time.perf_counter() - t0)
    return best / steps * 1e9


def basilisk_time_per_step(scn: Scenario, steps: int, repeats: int) -> float | None:
    try:
        from vscmg.oracle.basilisk import available, time_per_step
    except ImportError:
        return None
    if not available():
        return None
    return min(time_per_step(scn.spacecraft, scn.integrator.dt, steps) for _ in range(repeats)) * 1e9


def speed(repeats: int, only: list[str] | None = None) -> list[dict]:
    rows = []
    for scn in cases():
        if only and scn.name not in only:
            continue
        steps = 20000 if scn.spacecraft.n <= 3 else 10000
        row = {"case": scn.name, "devices": scn.spacecraft.n,
               "modes": sorted({d.mode.value for d in scn.spacecraft.vscmgs}),
               "gravity": scn.spacecraft.mu is not None}
        for label, flags in FLAGS.items():
            r = c_time_per_step(scn, flags, ParamMode.BAKED, steps, repeats)
            row[f"api_ns_{label}"], row[f"rk4_step_ns_{label}"] = r["api_ns"], r["rk4_step_ns"]
            row["instructions"] = r["instructions"]
        row["api_ns_vector_native"] = c_time_per_step(scn, FLAGS["native"], ParamMode.VECTOR, steps,
                                                      repeats)["api_ns"]
        row["external_fold_ns"] = external_fold_time_per_step(scn, steps, repeats)
        row["basilisk_ns"] = basilisk_time_per_step(scn, 2000, repeats)
        rows.append(row)
        print_speed_row(row)
    return rows


def print_speed_row(r: dict) -> None:
    if not hasattr(print_speed_row, "header"):
        print_speed_row.header = True
        print(f"{'case':30s} {'instr':>6s} {'C -O2':>8s} {'native':>8s} {'vector':>8s} {'fold':>8s} {'Basilisk':>9s} "
              f"{'ratio':>6s} {'native':>7s} {'floor':>5s}")
        print(f"{'':30s} {'':>6s} {'[us]':>8s} {'[us]':>8s} {'[us]':>8s} {'[us]':>8s} {'[us]':>9s} {'-O2':>6s} "
              f"{'ratio':>7s}")
    b = r["basilisk_ns"]
    ratio = (lambda k: f"{b / r[k]:6.1f}") if b else (lambda k: "   n/a")
    floor = FLOORS.get(r["case"], 0)
    ok = "" if b is None else ("ok" if b / r["api_ns_native"] >= floor else "BELOW")
    print(f"{r['case']:30s} {r['instructions']:6d} {r['api_ns_portable'] / 1e3:8.3f} {r['api_ns_native'] / 1e3:8.3f} "
          f"{r['api_ns_vector_native'] / 1e3:8.3f} {r['external_fold_ns'] / 1e3:8.3f} {(b or math.nan) / 1e3:9.2f} {ratio('api_ns_portable')} "
          f"{ratio('api_ns_native'):>7s} {floor:4d}x {ok}", flush=True)


def build_times(ns: list[int], with_jac: list[int]) -> list[dict]:
    cc = find_compiler()
    rows = []
    print(f"\n{'devices':>7s} {'jacobians':>9s} {'instr (rk4)':>11s} {'generate [s]':>12s} {'compile -O2 [s]':>15s}")
    for n in ns:
        for jac in ([False, True] if n in with_jac else [False]):
            scn = pyramid_fc(n)
            t0 = time.perf_counter()
            model = build_model(scn.spacecraft)
            with tempfile.TemporaryDirectory(prefix="vscmg-bench-") as tmp:
                manifest = generate(model, tmp, "bm", jacobians=jac)
                t1 = time.perf_counter()
                subprocess.run([cc, "-std=c99", "-O2", "-fPIC", "-Wno-unused-parameter", "-c", "bm.c", "-o", "bm.o"],
                               cwd=tmp, check=True)
                t2 = time.perf_counter()
            instr = next(f["instructions"] for f in manifest["functions"] if f["quantity"] == "rk4_step")
            rows.append({"devices": n, "jacobians": jac, "rk4_instructions": instr,
                         "generate_s": t1 - t0, "compile_s": t2 - t1})
            print(f"{n:7d} {str(jac):>9s} {instr:11d} {t1 - t0:12.2f} {t2 - t1:15.2f}", flush=True)
    return rows


def sizes() -> list[dict]:
    """.text and stack of the double and float builds: every function, and only what the C API calls."""
    rows = []
    print(f"\n{'build':58s} {'.text model':>12s} {'.text API':>10s} {'stack/step':>11s}")
    three = load_scenario(SCENARIOS / "jitter_fully_coupled_gravity.toml")
    for label, scn in (("3 fully coupled, gravity", three), ("3 balanced, gravity",
                       load_scenario(SCENARIOS / "balanced_wheels.toml")), ("8 fully coupled", pyramid_fc(8))):
        model = build_model(scn.spacecraft)
        for functions, what in ((None, "all but Jacobians"), ((), "API only")):
            for float_ in (False, True):
                with tempfile.TemporaryDirectory(prefix="vscmg-bench-") as tmp:
                    generate(model, tmp, "bm", float_, jacobians=False, functions=functions)
                    m = measure(tmp, "bm", "-O2")
                row = {"build": f"{label}, {what}, {'float' if float_ else 'double'}",
                       "text_model": m["text_bytes"]["bm"], "text_api": m["text_bytes"]["vscmg_api"],
                       "stack_step_bytes": m["stack_step_via_api"]["bytes"],
                       "stack_bounded": m["stack_step_via_api"]["bounded"]}
                rows.append(row)
                print(f"{row['build']:58s} {row['text_model']:12d} {row['text_api']:10d} "
                      f"{row['stack_step_bytes']:11d}", flush=True)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="also build 8 devices with Jacobians")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", type=Path, help="write all numbers here")
    ap.add_argument("--skip", nargs="*", default=[], choices=["speed", "build", "size"])
    ap.add_argument("--cases", nargs="*", choices=list(FLOORS), help="only these speed cases")
    args = ap.parse_args(argv)
    if find_compiler() is None:
        print("no C compiler found", file=sys.stderr)
        return 1
    out = {}
    if "speed" not in args.skip:
        out["speed"] = speed(args.repeats, args.cases)
    if "build" not in args.skip:
        out["build"] = build_times([1, 4, 8], [1, 4, 8] if args.full else [1, 4])
    if "size" not in args.skip:
        out["size"] = sizes()
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
