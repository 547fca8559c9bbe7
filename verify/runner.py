"""Run every check on the default models (or chosen subjects) and collect the results."""

from __future__ import annotations

import time

from vscmg.model.build import ModelOptions

from . import checks, reductions
from .result import CheckResult
from .subjects import Subject, default_subjects

POINTS = 1000  # the floor for randomised identities; every check uses it by default

CHECKS = ("reductions", "backsub", "massmatrix", "balance", "kane")


def run(subjects: list[Subject] | None = None, npts: int = POINTS, options: ModelOptions = ModelOptions(),
        only: tuple[str, ...] = CHECKS, progress=None) -> tuple[list[CheckResult], dict[str, float]]:
    """All checks on ``subjects`` (default: seed3 and random4). Returns (results, seconds per check)."""
    subjects = default_subjects() if subjects is None else subjects
    results: list[CheckResult] = []
    timing: dict[str, float] = {}
    funcs = {
        "reductions": lambda s: reductions.run(s, npts=npts, options=options, bal_options=options),
        "backsub": lambda s: checks.backsub(s, npts=npts, options=options),
        "massmatrix": lambda s: checks.mass_matrix(s, npts=npts, options=options),
        "balance": lambda s: checks.balance(s, npts=npts, options=options),
        "kane": lambda s: checks.kane_check(s, npts=npts, options=options),
    }
    for s in subjects:
        for name in only:
            if progress:
                progress(f"{s.name}: {name}")
            t = time.perf_counter()
            results += funcs[name](s)
            timing[f"{s.name}/{name}"] = time.perf_counter() - t
    return results, timing
