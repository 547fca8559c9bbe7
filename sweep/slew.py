"""Slew cases: one solve of :mod:`vscmg.ocp` per case, through its public API.

Slew cases use the OCP's shared variant (``MultipleShooting(param_mode=ParamMode.VECTOR)``): the interval
functions are built from the parameter-vector model and the spacecraft's numbers are an NLP parameter,
so one NLP and one compiled library serve every case of the same problem shape (spacecraft shape,
intervals, RK4 steps per interval, node constraints), whatever its numbers (``pyramid.skew_deg``, any
``hub.`` or ``vscmg[i].`` key), target, limits or duration.

The client (:func:`prepare`) builds and compiles each problem shape's libraries once, portable (no
``-march=native``), and ships them to the workers like the simulation models (:mod:`.modelcache`); a
worker keeps one :class:`vscmg.ocp.MultipleShooting` per backend, whose first case of a shape finds
the shipped library in the worker's cache (it compiles nothing) and builds the NLP once; every later
case of that shape only sets the parameter value. Single-threaded per worker: the sweep's parallelism
is the workers.

Figures (``slew``): ``slew.status`` (IPOPT's), ``slew.success`` (1 or 0), ``slew.objective``,
``slew.iterations``, ``slew.final_attitude_error`` [rad], ``slew.max_violation`` and its kind,
``slew.manipulability_min``, ``slew.singular_time`` [s] (below det(A A^T) = 1e-3, on the fine step), ``slew.starts`` and
``slew.starts_reached_best`` (the problem's ``slew.starts`` multi-start; 1 start by default), and, as timing (not compared between runs), ``slew.solve_s``,
``slew.construction_s``, ``slew.compile_s``. A solve that does not converge is a failed case: its
row has ``status = "error"``, the error names IPOPT's status, and the figures of the last iterate are
kept.
"""

from __future__ import annotations

from vscmg.codegen import Backend

TIMING = ("slew.solve_s", "slew.construction_s", "slew.compile_s")


def spacecraft_of(tables: dict, source: str):
    from vscmg.model.scenario import parse_spacecraft

    return parse_spacecraft(source, tables, {"hub", "vscmg", "gravity", "slew"}, kind="slew")


class SlewFailed(Exception):
    """A slew that IPOPT did not solve (its figures ride along)."""

    def __init__(self, status: str, figures: dict):
        super().__init__(f"slew not solved: IPOPT {status}")
        self.figures = figures


OPT = "-O2"
NATIVE = False  # the libraries are shipped to the workers, which may run on other machines


def new_method(backend: Backend, cache_dir=None):
    """The sweep's slew method: the shared (parameter-vector) NLP, single-threaded, portable code."""
    from vscmg.model.params import ParamMode
    from vscmg.ocp import MultipleShooting

    return MultipleShooting(backend, opt=OPT, cache_dir=cache_dir, threads=1, param_mode=ParamMode.VECTOR,
                            native=NATIVE)


def _method(store, backend: Backend):
    return store.slew_method(backend, new_method)


def prepare(problems, backend: Backend, cache_dir=None) -> tuple[dict, dict]:
    """The client's one build (and compile) per problem shape of ``problems``.

    Returns (specs to ship: key -> :class:`~.modelcache.ModelSpec` holding the compiled libraries'
    files, stats: ``shapes``, ``compile_calls``, ``compiles``). On the CasADi VM nothing is compiled
    or shipped.
    """
    from vscmg.codegen.cache import entry_files
    from vscmg.ocp import shape_key

    from .modelcache import ModelSpec

    method = new_method(backend, cache_dir)
    specs: dict = {}
    seen: set = set()
    calls = 0
    for problem in problems:
        key = shape_key(problem, method.backend, method.param_mode)
        if key in seen:
            continue
        seen.add(key)
        if method.backend is not Backend.COMPILED:
            continue
        calls += 1
        tr, _ = method.transcribe(problem)
        files = {}
        for folder in tr.libraries:
            files.update(entry_files(folder, "ocp/"))
        name = "slew:" + "+".join(folder.name for folder in tr.libraries)
        specs[name] = ModelSpec(name, Backend.COMPILED, name, files)
    return specs, {"shapes": len(seen), "compile_calls": calls, "compiles": method.compiles}


def slew_figures(task, store) -> dict:
    from vscmg.ocp import problem_from_dict

    problem = problem_from_dict(task.data, task.source)
    method = _method(store, task.backend)
    with store.solve_lock:  # one solve at a time per store (IPOPT instances are shared per NLP)
        sol = method.solve(problem, progress=False, workers=1)  # a multi-start runs its starts in turn: the workers are the parallelism
    from vscmg.ocp.replay import fine_plan

    # the singularity figures from the optimum on the replay's fine step (the nodes miss the dips between them)
    fine = fine_plan(sol.problem, sol) if sol.success else None
    s = sol.summary(flown=fine)
    out = {
        "slew.status": s["status"], "slew.success": 1.0 if s["success"] else 0.0,
        "slew.objective": float(s["objective"]), "slew.iterations": float(s["iterations"]),
        "slew.final_attitude_error": float(s["final_attitude_error"]),
        "slew.max_violation": float(s["max_violation"]), "slew.max_violation_kind": s["max_violation_kind"],
        "slew.manipulability_min": float(s["manipulability_min"]),
        "slew.singular_time": float(s["singularity"]["time_below"]),
        "slew.rk4_error": float(fine.rk4["value"]) if fine is not None else float("nan"),
        "slew.starts": float(max(len(s["starts"]), 1)), "slew.starts_reached_best": float(s["starts_reached_best"]),
        "slew.solve_s": float(s["solve_s"]), "slew.construction_s": float(s["construction_s"]),
        "slew.compile_s": float(s["compile_s"]),
    }
    if not s["success"]:
        raise SlewFailed(s["status"], out)
    return out
