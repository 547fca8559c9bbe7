"""``vscmg sweep SWEEP.toml --out RESULTS.parquet``: run a sweep or Monte Carlo on dask.distributed."""

from __future__ import annotations


def register(sub) -> None:
    ap = sub.add_parser(
        "sweep", help="run a sweep or Monte Carlo of scenarios or slews on dask.distributed",
        description="Run every case of a sweep file (docs/sweeps.md) as a task on dask.distributed: a "
                    "LocalCluster sized to this machine, or a running cluster (--scheduler). Rerunning "
                    "with the same --out resumes: cases already there are not run again.")
    ap.add_argument("sweep", help="sweep TOML file")
    ap.add_argument("--out", required=True, metavar="RESULTS", help="results table: .parquet or .csv")
    ap.add_argument("--scheduler", metavar="ADDRESS",
                    help="address of a running Dask scheduler (e.g. tcp://10.0.0.5:8786); default: a LocalCluster")
    ap.add_argument("--workers", type=int, metavar="N",
                    help="LocalCluster worker processes (default: one per core); ignored with --scheduler")
    ap.add_argument("--backend", choices=["auto", "compiled", "casadi"], default="auto",
                    help="compiled C (default when a compiler is found) or the CasADi VM")
    ap.add_argument("--plot", metavar="FILE.png", help="summary plot (default: RESULTS with .png)")
    ap.add_argument("--no-plot", action="store_true", help="do not draw the summary plot")
    ap.add_argument("--retry-failed", action="store_true", help="on resume, also rerun the cases that failed")
    ap.add_argument("--dry-run", action="store_true", help="list the cases and model shapes; run nothing")
    ap.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    ap.set_defaults(func=run)


def run(args) -> int:
    from vscmg.model.scenario import InputError
    from vscmg.sim.output import check_output_path

    from .engine import run_sweep
    from .results import check_results_path
    from .spec import load_sweep, shape_of
    from .summary import plot_sweep, summary_text

    sweep = load_sweep(args.sweep)
    out = check_results_path(args.out)
    if args.workers is not None and args.workers < 1:
        raise InputError(args.sweep, "--workers", f"must be >= 1, got {args.workers}")
    plot = None
    if not args.no_plot:
        plot = args.plot or str(out.with_suffix(".png"))
        check_output_path(plot, "--plot", (".png", ".pdf", ".svg"))
    if not args.dry_run:
        try:
            import distributed  # noqa: F401
        except ImportError:
            import sys

            print("vscmg sweep: error: sweeps run on dask.distributed, which is not installed: "
                  'pip install -e ".[sweep]"', file=sys.stderr)
            return 1
    if args.dry_run:
        cases = sweep.cases()
        shapes = {}
        for c in cases:
            d, r = sweep.case_tables(c.values)
            for t in (d, r):
                s = shape_of(t) if t is not None else None
                if s is not None:
                    shapes[s.key] = shapes.get(s.key, 0) + 1
        print(f"{sweep.source}: {len(cases)} cases ({sweep.kind}), keys: {', '.join(k.text for k in sweep.keys)}")
        for k, n in shapes.items():
            print(f"  model shape {k}: {n} runs")
        return 0
    outcome = run_sweep(sweep, out, scheduler=args.scheduler, workers=args.workers, backend=args.backend,
                        progress=False if args.no_progress else None, retry_failed=args.retry_failed)
    print(summary_text(sweep, outcome))
    print(f"results: {out}")
    if plot is not None and outcome.rows:
        plot_sweep(sweep, outcome.rows, plot)
        print(f"plot: {plot}")
    return 0
