"""Sweep throughput: cases per second with 1 and 2 Dask workers, and compiles per sweep.

``python bench/bench_sweep.py [--draws N] [--workers 1,2] [--backend auto]``

Runs the first N draws of the shipped jitter Monte Carlo (examples/sweeps/jitter_monte_carlo.toml:
2 N cases, two model shapes, each case two 4000-step RK4 runs of the 3-device seed spacecraft) on a
LocalCluster of 1 and of 2 single-threaded worker processes, and the same cases one after another
in this process without Dask. Each sweep starts from an empty build cache, so the compile count is
the real one: it must be one per model shape, whatever the number of cases or workers. Cases per
second count from the first submission to the last result (cluster start-up and the one compile per
shape are reported apart). "CPU busy" is the CPU time the cases took over workers x wall time: below
100 % the workers waited (for the scheduler, or for a core that another program held).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MC = ROOT / "examples" / "sweeps" / "jitter_monte_carlo.toml"


def worker_loads(client) -> dict:
    from vscmg.sweep.engine import PLUGIN_NAME

    return client.run(lambda dask_worker: dask_worker.plugins[PLUGIN_NAME].store.loads)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=60, help="random draws (cases = 2 x draws)")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--backend", default="auto", choices=["auto", "compiled", "casadi"])
    args = ap.parse_args()

    from distributed import Client

    from vscmg.sweep.cases import ModelStore
    from vscmg.sweep.engine import local_cluster, prepare_models, run_alone, run_sweep
    from vscmg.sweep.spec import load_sweep

    sweep = load_sweep(MC)
    sweep.N = args.draws
    cases = sweep.cases()
    print(f"{MC.name}: first {args.draws} draws = {len(cases)} cases, {os.cpu_count()} cores", flush=True)

    # alone: one process, no Dask (models built and compiled once, as a sweep does)
    with tempfile.TemporaryDirectory() as cache:
        specs, st = prepare_models(sweep, cases, args.backend, cache)
        store = ModelStore()
        store.add_specs(specs, cache)
        run_alone(sweep, cases[0], store=store, backend=st["backend"])  # warm up (loads, mapaccum blocks)
        t0, c0 = time.perf_counter(), time.process_time()
        for c in cases:
            run_alone(sweep, c, store=store, backend=st["backend"])
        wall = time.perf_counter() - t0
        alone, alone_busy = len(cases) / wall, (time.process_time() - c0) / wall
    print(f"backend {st['backend']}; one build per shape: {st['shapes']} shapes, {st['compiles']} compiles "
          f"in {st['prepare_s']:.1f} s")
    head = (f"{'run':<22}{'cases/s':>9}{'speed-up':>10}{'CPU busy':>10}{'shapes':>8}{'compiles':>10}"
            f"{'model loads':>13}{'cluster start s':>17}{'compile s':>11}")
    print(head)
    print("-" * len(head))
    print(f"{'alone (no Dask)':<22}{alone:>9.2f}{1.0:>9.2f}x{100 * alone_busy:>9.0f}%{st['shapes']:>8}"
          f"{st['compiles']:>10}{'1 per shape':>13}"
          f"{'-':>17}{st['prepare_s']:>11.1f}", flush=True)
    for n in (int(w) for w in args.workers.split(",")):
        with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            with local_cluster(n) as cluster, Client(cluster) as client:
                start = time.perf_counter() - t0
                res = run_sweep(sweep, Path(out) / "r.parquet", client=client, backend=args.backend,
                                cache_dir=cache, progress=False)
                loads = sum(worker_loads(client).values())
            s = res.stats
            assert res.ran == len(cases) and res.failed == 0, (res.ran, res.failed)
            assert s["compiles"] == s["shapes"], s  # one compile per shape, not per case
            busy = sum(r["cpu_s"] for r in res.rows) / (n * res.wall_s)
            print(f"{f'{n} worker(s)':<22}{res.cases_per_s:>9.2f}{res.cases_per_s / alone:>9.2f}x{100 * busy:>9.0f}%"
                  f"{s['shapes']:>8}"
                  f"{s['compiles']:>10}{loads:>13}{start:>17.1f}{s['prepare_s']:>11.1f}", flush=True)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
