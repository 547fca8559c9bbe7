"""Helpers shared by the tests of vscmg.verify: deliberately wrong models through ModelOptions.mutate."""

from __future__ import annotations

import casadi as cs

from vscmg.model.build import ModelForm, ModelOptions


def hooked(mutate) -> ModelOptions:
    """The per-body form (every term named) with the test-only hook ``mutate``."""
    return ModelOptions(form=ModelForm.PER_BODY, mutate=mutate)


def flip(name: str) -> ModelOptions:
    """A model with the sign of the named term flipped (names: vscmg.model.faults)."""
    return hooked(lambda n, e: -e if n == name else e)


def drop(name: str) -> ModelOptions:
    """A model with the named term dropped."""
    return hooked(lambda n, e: 0 * e if n == name else e)


def scale(name: str, k: float) -> ModelOptions:
    return hooked(lambda n, e: k * e if n == name else e)


def negate_entry(matrix_name: str, i: int, j: int) -> ModelOptions:
    """M or f with one entry's sign flipped (keeps M symmetric when i == j)."""
    def mutate(n, e):
        if n != matrix_name:
            return e
        e = cs.SX(e)
        e[i, j] = -e[i, j]
        return e
    return hooked(mutate)


def by_check(results, prefix: str):
    """The results whose check name starts with ``prefix``."""
    out = [r for r in results if r.check.startswith(prefix)]
    assert out, f"no check named {prefix}..."
    return out
