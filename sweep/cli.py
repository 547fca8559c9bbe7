"""``vscmg sweep SWEEP.toml --out RESULTS.parquet``: run a sweep or Monte Carlo on dask.distributed."""

from __future__ import annotations

import math
import re

MAX_WORKERS_PER_CORE = 8
DEFAULT_CONNECT_TIMEOUT = 5.0  # [s] a scheduler on a network answers in milliseconds


def register(sub) -> None:
    ap = sub.add_parser(
        "sweep",
        description="Run every case of a sweep file (docs/sweeps.md) as a task on dask.distributed: a "
                    "LocalCluster sized to this machine, or a running cluster (--scheduler). Rerunning "
                    "with the same --out resumes: cases already there are not run again.")
    ap.add_argument("sweep", help="sweep TOML file")
    ap.add_argument("--out", required=True, metavar="RESULTS", help="results table: .parquet or .csv")
    ap.add_argument("--scheduler", metavar="ADDRESS",
                    help="address of a running Dask scheduler (e.g. tcp://10.0.0.5:8786); default: a LocalCluster")
    ap.add_argument("--connect-timeout", type=float, default=DEFAULT_CONNECT_TIMEOUT, metavar="SECONDS",
                    help=f"give up on --scheduler after this long (default {DEFAULT_CONNECT_TIMEOUT:g} s)")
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
    from vscmg.model.validate import InputError
    from vscmg.model.files import check_plot

    from .engine import run_sweep, worker_count
    from .results import check_results_path
    from .spec import load_sweep, shape_of
    from .summary import plot_sweep, summary_text

    sweep = load_sweep(args.sweep)
    out = check_results_path(args.out)
    if args.scheduler is not None:
        check_scheduler_address(args.scheduler, args.sweep)
    if args.workers is not None and args.workers < 1:
        raise InputError(args.sweep, "--workers", f"must be >= 1, got {args.workers}")
    if args.workers is not None and args.workers > MAX_WORKERS_PER_CORE * worker_count():
        raise InputError(args.sweep, "--workers", f"{args.workers} worker processes on {worker_count()} cores: at "
                                                  f"most {MAX_WORKERS_PER_CORE} per core (each is a Python process)")
    if not (math.isfinite(args.connect_timeout) and args.connect_timeout > 0):
        raise InputError(args.sweep, "--connect-timeout", f"must be a positive number of seconds, got "
                                                          f"{args.connect_timeout}")
    plot = None
    if not args.no_plot:
        plot = args.plot or str(out.with_suffix(".png"))
        check_plot(plot)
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
    client = connect_scheduler(args.scheduler, args.connect_timeout, args.sweep) if args.scheduler is not None else None
    try:
        outcome = run_sweep(sweep, out, client=client, workers=args.workers, backend=args.backend,
                            progress=False if args.no_progress else None, retry_failed=args.retry_failed)
    finally:
        if client is not None:
            client.close()
    print(summary_text(sweep, outcome))
    print(f"results: {out}")
    if plot is not None and outcome.rows:
        plot_sweep(sweep, outcome.rows, plot)
        print(f"plot: {plot}")
    return 0


PORT_RE = re.compile(r":(\d+)\Z")


def check_scheduler_address(address: str, source: str) -> None:
    """Refuse an empty address (it would mean a LocalCluster, silently) and a TCP port outside 1-65535
    (no connection can be tried there: it is not "no answer"), before any work."""
    from vscmg.model.validate import InputError

    if not address.strip():
        raise InputError(source, "--scheduler", "is empty: give a running scheduler's address (e.g. "
                                                "tcp://HOST:8786), or leave --scheduler out for a LocalCluster")
    rest = address.split("://", 1)[-1]
    m = PORT_RE.search(rest)
    if m is not None and not 1 <= int(m.group(1)) <= 65535:
        raise InputError(source, "--scheduler", f"{address}: port {int(m.group(1))} is out of range (1-65535)")


def probe_scheduler(address: str, timeout: float) -> dict:
    """Ask ``address`` who it is (the scheduler's ``identity``), giving up after ``timeout`` seconds in all.

    distributed's own connect times out only the TCP connection: a port that accepts and never answers
    would hang, and another service's reply is read as a frame length (an allocation of exabytes).
    """
    import asyncio

    from distributed.comm import connect

    async def ask() -> dict:
        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        try:
            await asyncio.wait_for(comm.write({"op": "identity", "reply": True}), timeout)
            return await asyncio.wait_for(comm.read(), timeout)
        finally:
            comm.abort()

    return asyncio.run(asyncio.wait_for(ask(), timeout))


def connect_scheduler(address: str, timeout: float, source: str):
    """A Client of the scheduler at ``address``, or an :class:`InputError` saying in one line why not."""
    from distributed import Client

    from vscmg.model.validate import InputError

    def refuse(why: str) -> InputError:
        return InputError(source, "--scheduler", f"{address}: {why}")

    check_scheduler_address(address, source)
    try:
        ident = probe_scheduler(address, timeout)
    except ValueError as exc:  # not an address at all
        raise refuse(f"not a scheduler address ({exc}; expected e.g. tcp://HOST:8786)") from None
    except ConnectionRefusedError:
        raise refuse("connection refused (is the scheduler running, on this port?)") from None
    except TimeoutError:
        raise refuse(f"no answer within {timeout:g} s (--connect-timeout)") from None
    except OSError as exc:
        text = str(exc)
        if "Timed out" in text:
            raise refuse(f"no answer within {timeout:g} s (--connect-timeout)") from None
        raise refuse(f"cannot connect ({text.splitlines()[0] if text else type(exc).__name__})") from None
    except Exception:  # noqa: BLE001 - another service's reply, read as Dask frames, can fail any way
        raise refuse("something answers there, but not as a Dask scheduler") from None
    if not isinstance(ident, dict) or ident.get("type") != "Scheduler":
        kind = ident.get("type") if isinstance(ident, dict) else None
        raise refuse(f"answers as a Dask {kind}, not a scheduler" if kind else "not a Dask scheduler")
    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise refuse(f"cannot connect ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
