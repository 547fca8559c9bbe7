"""Slew cases: one solve of :mod:`vscmg.ocp` per case, through its public API.

Each worker process keeps one :class:`vscmg.ocp.MultipleShooting` per backend, so an NLP is built once
per problem shape in that process and reused by every later case of that shape (a new target, new
limits or a new duration rebuild nothing). The OCP keys its NLP on the spacecraft itself (its numbers
are constants of the interval functions), so cases that change the spacecraft (``pyramid.skew_deg``,
any ``hub.`` or ``vscmg[i].`` key) each build their own NLP; its compiled code is cached on disk
($VSCMG_CACHE_DIR) and found there by later runs. Single-threaded per worker: the sweep's parallelism
is the workers.

Figures (``slew``): ``slew.status`` (IPOPT's), ``slew.success`` (1 or 0), ``slew.objective``,
``slew.iterations``, ``slew.final_attitude_error`` [rad], ``slew.max_violation`` and its kind,
``slew.manipulability_min``, and, as timing (not compared between runs), ``slew.solve_s``,
``slew.construction_s``, ``slew.compile_s``. A solve that does not converge is a failed case: its
row has ``status = "error"``, the error names IPOPT's status, and the figures of the last iterate are
kept.
"""

from __future__ import annotations

import threading

TIMING = ("slew.solve_s", "slew.construction_s", "slew.compile_s")

_lock = threading.Lock()


def spacecraft_of(tables: dict, source: str):
    from vscmg.model.scenario import parse_spacecraft

    return parse_spacecraft(source, tables, {"hub", "vscmg", "gravity", "slew"})


class SlewFailed(Exception):
    """A slew that IPOPT did not solve (its figures ride along)."""

    def __init__(self, status: str, figures: dict):
        super().__init__(f"slew not solved: IPOPT {status}")
        self.figures = figures


def _method(store, backend: str):
    from vscmg.ocp import MultipleShooting
    from vscmg.sim.run import Backend

    with _lock:
        key = ("slew", backend)
        if key not in store._ocp:
            store._ocp[key] = MultipleShooting(Backend.COMPILED if backend == "compiled" else Backend.CASADI,
                                               threads=1)
        return store._ocp[key]


def slew_figures(task, store) -> dict:
    from vscmg.ocp import problem_from_dict

    problem = problem_from_dict(task.data, task.source)
    method = _method(store, task.backend)
    with _lock:  # one solve at a time per process (IPOPT instances are shared per NLP)
        sol = method.solve(problem, progress=False)
    s = sol.summary()
    out = {
        "slew.status": s["status"], "slew.success": 1.0 if s["success"] else 0.0,
        "slew.objective": float(s["objective"]), "slew.iterations": float(s["iterations"]),
        "slew.final_attitude_error": float(s["final_attitude_error"]),
        "slew.max_violation": float(s["max_violation"]), "slew.max_violation_kind": s["max_violation_kind"],
        "slew.manipulability_min": float(s["manipulability_min"]),
        "slew.solve_s": float(s["solve_s"]), "slew.construction_s": float(s["construction_s"]),
        "slew.compile_s": float(s["compile_s"]),
    }
    if not s["success"]:
        raise SlewFailed(s["status"], out)
    return out
