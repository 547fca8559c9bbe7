"""Shared pieces of the sub-commands: bounded whole-number options and the one JSON writer."""

from __future__ import annotations

import argparse
import json
import math
import sys

from vscmg.model.files import finite


def whole_number(low: int, high: int, what: str = ""):
    """An argparse type: a whole number in [low, high], written ``1000`` or ``1e3``.

    Numbers outside the range are refused with the range in the message (argparse turns the message
    into one line and exit status 2), before any work starts.
    """

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            try:
                x = float(text)
            except ValueError:
                raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
            if not math.isfinite(x) or x != math.floor(x):
                raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
            value = int(x)
        if not low <= value <= high:
            why = f" ({what})" if what else ""
            raise argparse.ArgumentTypeError(f"must be between {low} and {high:.0e}{why}, got {text}"
                                             if high >= 10**6 else
                                             f"must be between {low} and {high}{why}, got {text}")
        return value

    parse.__name__ = "whole number"  # argparse names the type in its messages
    return parse


def print_json(obj, file=None) -> None:
    """One JSON object on one line, strictly JSON (non-finite numbers become null)."""
    file = file or sys.stdout
    file.write(json.dumps(finite(obj), allow_nan=False) + "\n")
    file.flush()


def print_outputs(args) -> None:
    """The summary's last lines: where ``--out`` and ``--plot`` were written (those given)."""
    if args.out:
        print(f"  trajectory: {args.out}")
    if args.plot:
        print(f"  plot: {args.plot}")


def print_final_state(summary: dict) -> None:
    """The summary's state lines: every hub and device group of the final state, full precision."""
    from vscmg.model.layout import DEVICE_GROUPS, HUB_GROUPS

    for k in HUB_GROUPS + DEVICE_GROUPS:
        print(f"  {k:<11} = " + ", ".join(f"{v:.15g}" for v in summary[k]))
