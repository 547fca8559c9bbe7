"""The checks of every number read from an input file or given as a parameter, in one place.

Each function returns the value, converted, or raises :class:`InputError` naming the file (or the
object), the key and what is wrong, so that the command line prints one line and exits with status 2.
Used by the scenario reader (:mod:`vscmg.model.scenario`), the slew problem (:mod:`vscmg.ocp.problem`)
and the sweep file (:mod:`vscmg.sweep.spec`).

* :func:`number`: a finite real number (not a boolean; an integer too large for a double is named);
* :func:`integer`: a whole number (not a boolean, not 2.0), optionally within bounds;
* :func:`vector`: a (nested) array of finite numbers of a given shape (a 3-vector, a 3x3 matrix).
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

_REALS = (int, float, np.integer, np.floating)
_BOOLS = (bool, np.bool_)
MAX_STEPS = 10**10  # RK4 steps of one run: hours of computing at a few microseconds a step


def one_line(text) -> str:
    """``text`` with its control and line-separating characters escaped (a newline as ``\\n``), so that
    a file name or key holding one cannot break a one-line message."""
    text = str(text)
    if text.isprintable():
        return text
    out = []
    for ch in text:
        if ch.isprintable() or ch == " ":
            out.append(ch)
        else:
            out.append(repr(ch)[1:-1] if ch not in "'\"" else ch)
    return "".join(out)


class InputError(ValueError):
    """Bad input: ``file: key: problem`` (one line: control characters escaped in the message; the
    attributes ``source``, ``key`` and ``problem`` keep the text as given)."""

    def __init__(self, source: str, key: str, problem: str):
        self.source, self.key, self.problem = source, key, problem
        super().__init__(f"{one_line(source)}: {one_line(key)}: {one_line(problem)}")


def show(value, limit: int = 60) -> str:
    """``value`` as TOML text (true, not True), shortened: for messages."""
    text = repr(value).replace("True", "true").replace("False", "false")
    return text if len(text) <= limit else text[:limit - 3] + "..."


def wrong_type(function: str, arg: str, what: str, value, loader: str | None = None,
               hint: str | None = None) -> TypeError:
    """The TypeError of a public function given the wrong kind of argument: ``function: arg must be
    what, got ...``; a file name where a loaded object is expected adds "load it with ``loader``"."""
    got = "None" if value is None else f"{type(value).__name__} {show(value)}"
    msg = f"{function}: {arg} must be {what}, got {got}"
    if loader is not None and isinstance(value, (str, os.PathLike)):
        msg += f": that is a file name; load it with {loader}"
    elif hint is not None:
        msg += f": {hint}"
    return TypeError(msg)


def is_real(value) -> bool:
    """Whether ``value`` is a real number (an int or float, numpy's too), not a boolean."""
    return isinstance(value, _REALS) and not isinstance(value, _BOOLS)


def number(source: str, key: str, value, positive: bool = False, nonnegative: bool = False) -> float:
    """``value`` as a float: a finite real number (``positive``: > 0; ``nonnegative``: >= 0)."""
    if not is_real(value):
        raise InputError(source, key, f"expected a finite number, got {show(value)}")
    try:
        x = float(value)
    except OverflowError:  # a TOML integer beyond the range of a double
        raise InputError(source, key, f"{show(value)} is too large for a number") from None
    if not math.isfinite(x):
        raise InputError(source, key, f"expected a finite number, got {show(value)}")
    if positive and not x > 0:
        raise InputError(source, key, f"must be positive, got {x:g}")
    if nonnegative and x < 0:
        raise InputError(source, key, f"must not be negative, got {x:g}")
    return x


def integer(source: str, key: str, value, minimum: int | None = None, maximum: int | None = None) -> int:
    """``value`` as an int: a whole number (``2.0`` is refused: a count is written as one), within
    [minimum, maximum] where given."""
    if minimum == 1 and maximum is None:
        what = "a positive integer"
    elif minimum == 0 and maximum is None:
        what = "a non-negative integer"
    elif minimum is not None and maximum is not None and maximum == minimum + 1:
        what = f"{minimum} or {maximum}"
    elif minimum is not None and maximum is not None:
        what = f"a whole number between {minimum} and {maximum}"
    elif minimum is not None:
        what = f"a whole number >= {minimum}"
    else:
        what = "a whole number"
    if isinstance(value, _BOOLS) or not isinstance(value, (int, np.integer)):
        raise InputError(source, key, f"expected {what}, got {show(value)}")
    v = int(value)
    if (minimum is not None and v < minimum) or (maximum is not None and v > maximum):
        raise InputError(source, key, f"expected {what}, got {v}")
    return v


def member(source: str, key: str, enum_cls, value, what: str | None = None):
    """``value`` as a member of ``enum_cls`` (given as the member or its value), else an InputError:
    ``unknown <what> 'x' (expected one of 'a', 'b')`` (``what`` defaults to the key's last part)."""
    try:
        return enum_cls(value)
    except ValueError:
        known = ", ".join(repr(m.value) for m in enum_cls)
        what = what or key.rsplit(".", 1)[-1]
        raise InputError(source, key, f"unknown {what} {show(value)} (expected one of {known})") from None


def _leaves(value):
    """The scalars of a (nested) array; a non-array is its own leaf."""
    if isinstance(value, (list, tuple)):
        for v in value:
            yield from _leaves(v)
    else:
        yield value


def vector(source: str, key: str, value, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float array of ``shape``: finite real numbers only (no booleans)."""
    what = {(3,): "a 3-vector", (3, 3): "a 3x3 matrix"}.get(shape, f"an array of shape {list(shape)}")
    if any(not is_real(v) for v in _leaves(value)):
        raise InputError(source, key, f"expected {what} of numbers, got {show(value)}")
    try:
        arr = np.array(value, dtype=float)
    except OverflowError:  # a TOML integer beyond the range of a double
        raise InputError(source, key, f"{show(value)} holds a number too large for a double") from None
    except (TypeError, ValueError):  # ragged
        raise InputError(source, key, f"expected {what} of numbers, got {show(value)}") from None
    if arr.shape != shape:
        raise InputError(source, key, f"expected {what}, got shape {list(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise InputError(source, key, f"expected {what} of finite numbers, got {show(value)}")
    return arr


class Reader:
    """Typed access to one TOML table with file/key context for errors."""

    def __init__(self, source: str, prefix: str, table: Any):
        self.source, self.prefix = source, prefix
        if not isinstance(table, dict):
            raise InputError(source, prefix, "must be a table")
        self.table = table

    def err(self, key: str, problem: str) -> InputError:
        return InputError(self.source, self.full_key(key), problem)

    def check_keys(self, required: dict[str, str], optional: dict[str, str]) -> None:
        for k in self.table:
            if k not in required and k not in optional:
                raise self.err(k, "unknown key")
        for k in required:
            if k not in self.table:
                raise self.err(k, "missing")

    def get(self, key: str, kind: str, positive: bool = False, nonnegative: bool = False):
        """``key`` as ``kind`` ("str", "scalar", "vec3", "mat3"); a scalar can be required
        ``positive`` (> 0) or ``nonnegative`` (>= 0), as in :func:`number`."""
        value = self.table[key]
        if kind == "str":
            if not isinstance(value, str):
                raise self.err(key, f"expected a string, got {value!r}")
            return value
        if kind == "scalar":
            return number(self.source, self.full_key(key), value, positive=positive, nonnegative=nonnegative)
        shape = (3,) if kind == "vec3" else (3, 3)
        arr = self._array(key, value, shape)
        return tuple(arr.tolist()) if kind == "vec3" else tuple(tuple(r) for r in arr.tolist())

    def _array(self, key: str, value, shape: tuple[int, ...]) -> np.ndarray:
        return vector(self.source, self.full_key(key), value, shape)

    def full_key(self, key: str) -> str:
        return f"{self.prefix}.{key}" if key else self.prefix
