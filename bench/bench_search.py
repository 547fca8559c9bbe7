"""The global search's CPU time and optimum on the reference slew and on problems not in the repository.

    python bench/bench_search.py [--problems ref,b3,d75,mm0.3,free] [--nlp path|nodes|both] [--opt -O2]

Problems (the reference spacecraft and limits of examples/problems/slew_pyramid.toml):

* ``ref``: the reference slew, 60 deg about b1 in 20 s;
* ``b3``: 45 deg about b3 in 12 s;
* ``d75``: 75 deg about (0.3, -0.5, 0.8) in 20 s;
* ``mm0.3``: the reference slew with ``manipulability_min = 0.3``;
* ``free``: the reference slew with a free duration over [4, 40] s and no time weight;
* ``seed3``: examples/problems/seed3_slew30.toml (the seed's three devices, 30 deg in 30 s).

Each is solved by ``vscmg.ocp.search.global_search`` with its defaults (``vscmg slew``'s), on the
path-bounded NLP (``vscmg slew``'s default: screened and refined on the NLP bounded at the nodes,
polished on the path-bounded one; a free duration at fixed durations, then polished free), on the
NLP bounded at the nodes only, or both. The table prints the objective (and the duration found), the starts screened, why the screening stopped, and the
CPU seconds of the process over the search (every thread: on a shared machine the wall clock waits for
other jobs, the CPU seconds are the work) beside the wall seconds. The NLPs are built (and their
libraries compiled or found in the cache) before the clock starts. docs/slew.md has the figures.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from vscmg.codegen import Backend
from vscmg.ocp import MultipleShooting, load_problem
from vscmg.ocp.problem import manipulability_bound
from vscmg.ocp.search import SearchSettings, coarse_intervals, global_search, search_starts

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ("ref", "b3", "d75", "mm0.3", "free", "seed3")


def problem(name: str):
    if name == "seed3":
        return load_problem(ROOT / "examples" / "problems" / "seed3_slew30.toml")
    p = load_problem(ROOT / "examples" / "problems" / "slew_pyramid.toml")
    if name == "b3":
        return p.replace(sigma_BN_final=(0.0, 0.0, math.tan(math.radians(45.0) / 4)), duration=12.0)
    if name == "d75":
        axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
        return p.replace(sigma_BN_final=tuple(math.tan(math.radians(75.0) / 4) * axis))
    if name == "mm0.3":
        return p.with_constraint(manipulability_bound(0.3))
    if name == "free":
        return p.replace(duration="free", duration_min=4.0, duration_max=40.0, time_weight=0.0)
    return p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", default="ref,b3,d75,mm0.3,seed3", help=f"comma-separated, of {', '.join(PROBLEMS)}")
    ap.add_argument("--nlp", choices=("path", "nodes", "both"), default="path")
    ap.add_argument("--opt", default="-O2")
    args = ap.parse_args()
    names = [n for n in args.problems.split(",") if n]
    bad = [n for n in names if n not in PROBLEMS]
    if bad:
        ap.error(f"unknown problem {bad[0]!r}: one of {', '.join(PROBLEMS)}")
    kinds = ("path", "nodes") if args.nlp == "both" else (args.nlp,)
    print("| problem | NLP | objective | duration s | screened | stopped | CPU s | wall s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for kind in kinds:
        method = MultipleShooting(Backend.COMPILED, opt=args.opt, substep_bounds=kind == "path")
        for name in names:
            p = problem(name)
            for m in (method, method.node_bounded()):  # the path-bounded search screens on the relaxed NLP
                m.transcribe(p)
                if not p.free_duration:
                    m.transcribe(p.replace(intervals=coarse_intervals(p, SearchSettings())))
                    continue
                m.transcribe(p.fixed(p.duration))  # a free duration: refined and polished at fixed durations
                for d in {st.duration for st in search_starts(p, SearchSettings())}:  # and screened at them
                    m.transcribe(p.fixed(d).replace(intervals=coarse_intervals(p, SearchSettings(), d)))
            c0, w0 = time.process_time(), time.perf_counter()
            sol = global_search(method, p, progress=False)
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            r = sol.search
            screened = f"{r.screened}" if r.path_search is None else f"{r.screened} + {r.path_search.screened}"
            stop = r.stop if r.path_search is None else f"{r.stop}; then {r.path_search.stop}"
            print(f"| {name} | {kind} | {sol.objective:.8g} | {sol.duration:.4g} | {screened} | "
                  f"{stop} | {cpu:.1f} | {wall:.1f} |", flush=True)


if __name__ == "__main__":
    main()
