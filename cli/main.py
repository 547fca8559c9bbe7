"""The ``vscmg`` command line: one sub-command per consumer.

Each sub-command lives beside what it drives and registers itself here through a
``register(subparsers)`` function that adds its parser and sets ``func(args) -> int``.
Bad input (:class:`vscmg.model.scenario.InputError`) becomes one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from vscmg import __version__
from vscmg.model.scenario import InputError

# (module, what it adds); a module that is not there yet is skipped
SUBCOMMAND_MODULES = (
    "vscmg.cli.simulate",
    "vscmg.codegen.cli",
    "vscmg.ocp.cli",
    "vscmg.verify.cli",
    "vscmg.sweep.cli",
)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="vscmg", description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version", version=f"vscmg {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        mod.register(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"vscmg {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"vscmg {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
