"""``vscmg verify``: the symbolic verification (docs/verification.md), a table or JSON, exit 1 on failure."""

from __future__ import annotations

import sys
import time

from vscmg.cli.args import whole_number

from .result import table, to_json
from .runner import POINTS, run
from .subjects import default_subjects


MAX_DEVICES = 12


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "verify",
        description="Check the symbolic model: balanced-limit reductions of the fully coupled equations, "
                    "back-substitution against the mass-matrix solve, M symmetric positive definite, power "
                    "and momentum balance, and an independent derivation by Kane's method. Runs on the "
                    "seed's three-device spacecraft and on a random spacecraft with N devices. "
                    "Exit status 1 if any check fails.")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--devices", type=whole_number(1, MAX_DEVICES, "the symbolic checks grow fast with N"),
                   default=4, metavar="N",
                   help=f"number of devices of the random spacecraft (default 4, at most {MAX_DEVICES})")
    p.add_argument("--no-details", action="store_true", help="table only, without the findings per check")
    p.set_defaults(func=main)


def main(args) -> int:
    if args.devices < 1:
        print("vscmg verify: error: --devices must be at least 1", file=sys.stderr)
        return 2
    subjects = default_subjects(args.devices)
    progress = None if args.json or not sys.stderr.isatty() else \
        (lambda msg: print(f"  {msg} ...", file=sys.stderr, flush=True))
    t0 = time.perf_counter()
    results, timing = run(subjects, npts=POINTS, progress=progress)
    wall = time.perf_counter() - t0
    if args.json:
        print(to_json(results, {"subjects": [s.name for s in subjects], "points": POINTS,
                                "wall_s": wall, "seconds": timing}))
    else:
        print(table(results, details=not args.no_details))
        print(f"subjects: {', '.join(s.name for s in subjects)}; {POINTS} random points per check; "
              f"{wall:.1f} s")
    return 0 if all(r.passed for r in results) else 1
