"""Continuation in the duration: a curve of optima (torque cost against duration) solved from
neighbouring solutions, not from scratch.

A rest-to-rest slew stretched in time by r = T_old / T_new keeps its path: the rates scale by r, the
torques by r^2 (the gyroscopic terms scale the same way to first order). :func:`stretched` makes that
guess; :func:`duration_continuation` walks a list of durations outwards from a solved one, each
solve starting from its neighbour stretched to the new duration, on the one NLP (the duration is an
NLP parameter).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .guess import Trajectory
from .problem import SlewProblem
from .solution import SlewSolution


def stretched(solution: SlewSolution, duration: float) -> Trajectory:
    """``solution`` slowed down (or sped up) to ``duration``: rates times r, torques times r^2."""
    r = solution.duration / float(duration)
    lay = solution.layout
    x = solution.x.copy()
    x[:, lay.omega_BN_B] *= r
    x[:, lay.gammaDot] *= r
    return Trajectory(x, solution.u * r * r)


def duration_continuation(method, problem: SlewProblem, durations: Sequence[float],
                          start: SlewSolution) -> list[SlewSolution]:
    """Optima of ``problem`` at every one of ``durations`` (fixed time), by continuation from ``start``
    (a solution of the same problem at some duration): the durations below the start's are solved in
    decreasing order, those above in increasing order, each from its neighbour's solution stretched.
    Returned in the order of ``durations``. An unsolved step hands on the last solved neighbour."""
    base = problem.fixed(start.duration) if problem.free_duration else problem
    order = np.argsort(durations)
    T = np.asarray(durations, dtype=float)[order]
    out: dict[int, SlewSolution] = {}
    for side in (T < start.duration, T >= start.duration):
        idx = [i for i, s in zip(order, side) if s]
        if not side.any():
            continue
        if T[side][0] < start.duration:
            idx = idx[::-1]  # walk down from the start
        prev = start
        for i in idx:
            d = float(durations[i])
            sol = method.solve(base.replace(duration=d), guess=stretched(prev, d), starts=1, progress=False)
            out[i] = sol
            if sol.success:
                prev = sol
    return [out[i] for i in range(len(durations))]
