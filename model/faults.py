"""Deliberately wrong models for the verification's own tests: the fault hook and where it reaches.

``ModelOptions.mutate`` is a callable ``(name, expr) -> expr`` that returns the named term changed (a
sign flipped, a term dropped) and every other term unchanged; it is None in every real build. It
reaches the named terms of the forms written for verification, never the production equations of
:mod:`vscmg.model.eom`:

* "M" and "f" of the form built (:func:`vscmg.model.build.symbolic_expressions`);
* in the per-body form (:mod:`vscmg.model.per_body`): the rows "trans", "rot", "gim[i]", "whl[i]";
  each body's terms "<term>:<body>" (acc.euler, acc.centripetal, acc.coriolis, acc.vel, acc.gdd,
  acc.odd, hdot.Iprime, hdot.inertia, hdot.gyro); the gravity torques "gravity.gimbal[i]",
  "gravity.wheel[i]"; the simple-jitter terms "jitter.force[i]", "jitter.moment[i]", "jitter.torque[i]";
* in the back-substitution (:mod:`vscmg.model.backsub`): "bs.d_g[i]", "bs.d_O[i]", "bs.den[i]".

tests/test_verify_hooks.py checks that every name is reached and that the identity hook changes nothing.
"""

from __future__ import annotations

from typing import Callable

import casadi as cs

Mutate = Callable[[str, cs.SX], cs.SX]


def hook(mutate: Mutate | None, name: str, expr):
    """The named term, or what ``mutate(name, term)`` makes of it."""
    return expr if mutate is None else mutate(name, expr)
