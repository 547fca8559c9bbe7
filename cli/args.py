"""Shared pieces of the sub-commands: bounded whole-number options and the one JSON writer."""

from __future__ import annotations

import argparse
import json
import math
import numbers
import sys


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


def finite(obj):
    """``obj`` with every NaN or infinity replaced by None (JSON null): JSON has no NaN. numpy scalars
    become plain numbers, tuples lists."""
    if isinstance(obj, numbers.Integral) and not isinstance(obj, bool):
        return int(obj)
    if isinstance(obj, numbers.Real) and not isinstance(obj, bool):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    return obj


def print_json(obj, file=None) -> None:
    """One JSON object on one line, strictly JSON (non-finite numbers become null)."""
    file = file or sys.stdout
    file.write(json.dumps(finite(obj), allow_nan=False) + "\n")
    file.flush()
