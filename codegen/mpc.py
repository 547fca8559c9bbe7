"""The onboard MPC's part of the generated C: a scenario's MPC step and warm-up in their own unit.

For a scenario with an ``[mpc]`` table, ``vscmg codegen`` writes beside the model's C

* ``<name>_mpc.c``: CasADi's C99 of the two Functions the caller gives (:class:`MpcCode`):
  ``<name>_mpc_warm_up`` (x) -> (X_plan, U_plan, Y_plan) and ``<name>_mpc_step`` (x, X, U, k, Y) -> (u,
  X_next, U_next, status, mu, infeasibility, cost, X_plan, U_plan, qp_iterations, Y_next, Y_plan), and the
  table ``<name>_mpc_state_index`` (where each prediction state sits in the model's state);
* ``<name>_mpc.h``: their prototypes, the prediction state's layout, the sizes, the work arrays of
  one call (``<NAME>_MPC_WORK_*``, the larger of the two functions', fixed when the C is generated)
  and the binding of the C API (``<NAME>_MPC``);
* the hand-written ``vscmg_api_mpc.[ch]`` (``vscmg_api_mpc_init``, ``vscmg_api_mpc_init_plan``,
  ``vscmg_api_mpc_step``);
* when the scenario's first plan is made on the ground (``[mpc] warm_start`` "slew" or a file:
  :class:`MpcPlan`), that plan as constant arrays in ``<name>_mpc.c`` (``<name>_mpc_plan_X``, ``_U`` and,
  with the exact Hessian's multipliers, ``_Y``), their sizes and ``<NAME>_MPC_INIT_GROUND_PLAN(mem)`` in
  the header. Without one (the warm-up) nothing of it is written: the files are those of an MPC that
  has no plan.

Like the model's C: no heap, no writable static data, no I/O, reentrant (CasADi's code keeps
everything in the caller's work arrays; the tests check the objects' symbols).

This module knows nothing of how the MPC is built: the command line builds its Functions
(``vscmg.mpc``) and hands them here (docs/architecture.md: codegen is below the MPC).
"""

from __future__ import annotations

import hashlib
import re
import shutil
import tempfile
import textwrap
from dataclasses import dataclass
from pathlib import Path

import casadi as cs
import numpy as np

from .functions import C_DIR

MPC_API_FILES = ("vscmg_api_mpc.h", "vscmg_api_mpc.c")
STEP_INPUTS = ("x", "X", "U", "k", "Y")
STEP_OUTPUTS = ("u", "X_next", "U_next", "status", "mu", "infeasibility", "cost", "X_plan", "U_plan", "qp_iterations",
                "Y_next", "Y_plan")
WARM_UP_INPUTS = ("x",)
WARM_UP_OUTPUTS = ("X_plan", "U_plan", "Y_plan")
SUFFIX = "mpc"
"""The MPC's unit is ``<name>_mpc.[ch]``, its functions ``<name>_mpc_step`` and ``<name>_mpc_warm_up``."""

_SZ = re.compile(r"#define (\w+)_SZ_(ARG|RES|IW|W) (\d+)")
FLOAT_MAX = 3.4028234663852886e38
_LITERAL_F = re.compile(r"(?<![\w.])((?:\d+\.\d*|\.\d+)(?:[eE][-+]?\d+)?|\d+[eE][-+]?\d+)f(?![\w.])")


@dataclass(frozen=True, eq=False)
class MpcPlan:
    """A first plan made on the ground, for the generated C to carry: X (nx x (N + 1)) the states at the
    nodes in the prediction state's layout, U (nu x N) the torques of the intervals, Y (ny x (N + 1)) the
    multipliers (zero from the ground; no rows with Gauss-Newton); where it came from (``"slew"`` or the
    file's name) and its torque cost [N^2 m^2 s]."""

    X: np.ndarray
    U: np.ndarray
    Y: np.ndarray
    source: str
    cost: float

    def digest(self) -> str:
        """SHA-256 of the plan's numbers (X, U, Y as IEEE doubles, column-major) and shapes."""
        h = hashlib.sha256()
        for a in (self.X, self.U, self.Y):
            a = np.asarray(a, dtype="<f8")
            h.update(repr(a.shape).encode())
            h.update(a.ravel(order="F").tobytes())
        return h.hexdigest()


@dataclass(frozen=True)
class MpcCode:
    """What the generated C of an MPC needs: its two Functions and how its state relates to the model's.

    ``step`` and ``warm_up`` have the inputs and outputs :data:`STEP_INPUTS`/:data:`STEP_OUTPUTS`,
    :data:`WARM_UP_INPUTS`/:data:`WARM_UP_OUTPUTS` and the names ``<name>_mpc_step`` and
    ``<name>_mpc_warm_up`` of the generated code's ``<name>``."""

    step: cs.Function
    warm_up: cs.Function
    state_index: tuple[int, ...]  # index in the model's state of each prediction state
    groups: tuple[tuple[str, tuple[int, ...]], ...]  # (state group, its positions in the prediction state)
    period: float  # [s] the sampling period (= the prediction's interval length)
    steps_per_period: int  # RK4 steps of the scenario's dt per period
    form: str  # "receding" or "shrinking"
    summary: str  # one line: what the MPC does (the header's and the manifest's)
    bounds: tuple[tuple[str, float], ...] = ()  # (name, value) of the bounds it keeps, for the header
    sigma_RN: tuple[float, float, float] | None = None  # the target attitude (MRP), for the programs' error
    plan: MpcPlan | None = None  # the first plan made on the ground ([mpc] warm_start), carried by the C

    @property
    def nx(self) -> int:
        return self.step.size1_in(0)

    @property
    def nu(self) -> int:
        return self.step.size1_in(2)

    @property
    def N(self) -> int:
        return self.step.size2_in(2)

    @property
    def ny(self) -> int:
        """Rows of the plan's multipliers Y (0 with the Gauss-Newton Hessian)."""
        return self.step.size1_in(4)

    @property
    def mem(self) -> int:
        """Reals of a vscmg_api_mpc_memory's plan: (X, U, Y) and their scratch copies."""
        return 2 * (self.nx * (self.N + 1) + self.nu * self.N + self.ny * (self.N + 1))


def check_code(code: MpcCode, name: str, model_nx: int) -> None:
    """ValueError unless ``code`` is the MPC of a generated unit named ``name`` over a model state of
    ``model_nx`` entries."""
    for fn, kind, ins, outs in ((code.step, "step", STEP_INPUTS, STEP_OUTPUTS),
                                (code.warm_up, "warm_up", WARM_UP_INPUTS, WARM_UP_OUTPUTS)):
        want = f"{name}_{SUFFIX}_{kind}"
        if fn.name() != want:
            raise ValueError(f"the MPC's {kind} Function is named {fn.name()!r}; the generated code needs {want!r}")
        if tuple(fn.name_in()) != ins or tuple(fn.name_out()) != outs:
            raise ValueError(f"{want}: inputs {fn.name_in()} and outputs {fn.name_out()}, expected {ins} -> {outs}")
    nx, nu, N = code.nx, code.nu, code.N
    shapes = {"step x": (code.step.sparsity_in(0).shape, (nx, 1)),
              "step X": (code.step.sparsity_in(1).shape, (nx, N + 1)),
              "step u": (code.step.sparsity_out(0).shape, (nu, 1)),
              "warm_up x": (code.warm_up.sparsity_in(0).shape, (nx, 1)),
              "warm_up X_plan": (code.warm_up.sparsity_out(0).shape, (nx, N + 1)),
              "warm_up U_plan": (code.warm_up.sparsity_out(1).shape, (nu, N)),
              "step Y": (code.step.sparsity_in(4).shape, (code.ny, N + 1)),
              "warm_up Y_plan": (code.warm_up.sparsity_out(2).shape, (code.ny, N + 1))}
    for what, (got, want) in shapes.items():
        if tuple(got) != want:
            raise ValueError(f"the MPC's {what} is {got[0]}x{got[1]}, expected {want[0]}x{want[1]}")
    if len(code.state_index) != nx or not all(0 <= i < model_nx for i in code.state_index):
        raise ValueError(f"the MPC's state_index must give {nx} indices into the model's state of {model_nx}")
    covered = sorted(p for _, ps in code.groups for p in ps)
    if covered != list(range(nx)):
        raise ValueError("the MPC's groups must cover its prediction state once")
    if code.plan is not None:
        for what, a, want in (("X", code.plan.X, (nx, N + 1)), ("U", code.plan.U, (nu, N)),
                              ("Y", code.plan.Y, (code.ny, N + 1))):
            a = np.asarray(a, dtype=float)
            if a.shape != want:
                raise ValueError(f"the ground plan's {what} is {'x'.join(map(str, a.shape))}, "
                                 f"expected {want[0]}x{want[1]}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"the ground plan's {what} holds a NaN or an infinity")


def _casadi_text(code: MpcCode, unit: str, float_: bool) -> tuple[str, str]:
    cg = cs.CodeGenerator(unit, {"with_header": True, "casadi_real": "float" if float_ else "double",
                                 "verbose": False})
    cg.add(code.warm_up)
    cg.add(code.step)
    tmp = Path(tempfile.mkdtemp(prefix="vscmg-cg-mpc-"))
    try:
        cg.generate(str(tmp) + "/")
        return (tmp / f"{unit}.c").read_text(), (tmp / f"{unit}.h").read_text()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def beyond_float(c_text: str) -> str:
    """Float literals of a single-precision build that no float holds (the QP's 1e300 "no step
    limit") as HUGE_VALF: the value the conversion gives them (infinity), without the compiler's
    out-of-range warning."""
    def repl(m: re.Match) -> str:
        return "HUGE_VALF" if abs(float(m.group(1))) > FLOAT_MAX else m.group(0)

    out = []
    for line in c_text.splitlines(keepends=True):
        s = line.lstrip()
        out.append(line if s.startswith(("/*", "*", "#", "//")) else _LITERAL_F.sub(repl, line))
    return "".join(out)


def mpc_work(h_text: str, name: str) -> dict[str, int]:
    """Work of one API call: the larger of the step's and the warm-up's (each at least 1)."""
    sizes: dict[str, dict[str, int]] = {}
    for fn, kind, val in _SZ.findall(h_text):
        sizes.setdefault(fn, {})[f"sz_{kind.lower()}"] = int(val)
    fns = [sizes[f"{name}_{SUFFIX}_{k}"] for k in ("step", "warm_up")]
    return {k: max(1, *(w[k] for w in fns)) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}


def _index_text(ps: tuple[int, ...]) -> str:
    return str(ps[0]) if len(ps) == 1 else f"{ps[0]}..{ps[-1]}"


UNITS = {"sigma_BN": "-", "omega_BN_B": "rad/s", "gamma": "rad", "gammaDot": "rad/s", "Omega": "rad/s",
         "r_BN_N": "m", "v_BN_N": "m/s", "theta": "rad"}


def _doc(code: MpcCode, name: str, work: dict, float_: bool) -> str:
    NAME = name.upper()
    nx, nu, N = code.nx, code.nu, code.N
    L = [f"/* {name}_{SUFFIX}.h: the onboard MPC of the scenario, generated as C99 by CasADi {cs.__version__}.",
         " * Do not edit: regenerate with `vscmg codegen`. Use it through vscmg_api_mpc.h.",
         " *",
         *textwrap.wrap(code.summary, 108, initial_indent=" * ", subsequent_indent=" * "),
         f" * Form: {code.form}; horizon {N} intervals of {code.period:g} s; one call every {code.period:g} s "
         f"({code.steps_per_period} RK4 steps of the scenario).",
         f" * Precision: {'float' if float_ else 'double'} (casadi_real). No function allocates memory, keeps "
         "state between calls",
         " * or writes global or static data (reentrant); CasADi's calling convention (see the model's header).",
         " *",
         f" * PREDICTION STATE x [{NAME}_MPC_NX = {nx}] (the model's state without what the MPC does not predict;",
         f" *   x[i] = model state [{name}_mpc_state_index[i]], vscmg_api_mpc_sample)"]
    for g, ps in code.groups:
        L.append(f" *   {_index_text(ps):8s} {g:11s} {UNITS.get(g, ''):6s} model state "
                 f"{_index_text(tuple(code.state_index[p] for p in ps))}")
    L += [" *", f" * TORQUES u [{NAME}_MPC_NU = {nu}], N m: u_g (gimbal, per device), u_s (wheel, per device), the "
          "model's u",
          " *",
          f" * PLAN (X, U, Y): X [{nx}x{N + 1}] the states at the nodes, U [{nu}x{N}] the torques of the intervals, "
          f"Y [{code.ny}x{N + 1}]",
          " *   the multipliers (the exact Hessian's; no rows with Gauss-Newton), column-major",
          " *",
          f" * {name}_mpc_warm_up: (x) -> (X_plan, U_plan, Y_plan): the first call's plan",
          f" * {name}_mpc_step: (x, X, U, k, Y) -> (u [{nu}], X_next, U_next (the new plan shifted by one interval:",
          " *   the next call's warm start), status (0 converged, 1 QP iteration cap, 2 fallback: u and the plan",
          " *   are the previous plan's), mu, infeasibility, cost, X_plan, U_plan (the new plan unshifted),",
          " *   qp_iterations (the QP iterations the call took), Y_next, Y_plan (the multipliers, shifted and not);",
          " *   k: the call's index (0 first)"]
    if code.bounds:
        L += [" *", " * BOUNDS kept: " + ", ".join(f"{k} = {v:g}" for k, v in code.bounds)]
    if code.plan is not None:
        p = code.plan
        L += [" *", f" * GROUND PLAN ([mpc] warm_start: {p.source}; torque cost {p.cost:.6g} N^2 m^2 s): the first "
              "call's plan made",
              f" *   before the flight: {name}_mpc_plan_X [{NAME}_MPC_PLAN_X_SIZE], {name}_mpc_plan_U "
              f"[{NAME}_MPC_PLAN_U_SIZE]" + ("," if code.ny else ""),
              *([f" *   {name}_mpc_plan_Y [{NAME}_MPC_PLAN_Y_SIZE] (zero: the ground slew's multipliers are not "
                 "the MPC's)"] if code.ny else []),
              " *   in the plan's layout above" + ("" if code.ny else " (no multipliers with Gauss-Newton)")
              + f"; {NAME}_MPC_HAS_PLAN is defined.",
              f" *   {NAME}_MPC_INIT_GROUND_PLAN(mem) starts a memory from it (vscmg_api_mpc_init_plan) in place",
              " *   of the warm-up (vscmg_api_mpc_init)."]
    L += [" *", f" * WORK of one call (the larger function's): SZ_ARG {work['sz_arg']}, SZ_RES {work['sz_res']}, "
          f"SZ_IW {work['sz_iw']}, SZ_W {work['sz_w']}", " */"]
    return "\n".join(L) + "\n"


def _constants(code: MpcCode, name: str, work: dict, c_number) -> str:
    NAME = name.upper()
    L = ["", f"/* ---- {name}: the MPC's sizes, state layout and the binding of vscmg_api_mpc.h ---- */",
         f"#define {NAME}_MPC_NX {code.nx}", f"#define {NAME}_MPC_NU {code.nu}", f"#define {NAME}_MPC_N {code.N}",
         f"#define {NAME}_MPC_NY {code.ny}",
         f"#define {NAME}_MPC_MODEL_NX {max(code.state_index) + 1 if code.state_index else 0}"
         "  /* at least; the binding takes the model's NX */",
         f"#define {NAME}_MPC_PERIOD {c_number(code.period)}",
         f"#define {NAME}_MPC_STEPS_PER_PERIOD {code.steps_per_period}",
         f"#define {NAME}_MPC_SHRINKING {1 if code.form == 'shrinking' else 0}",
         *([f"#define {NAME}_MPC_SIGMA_RN {{ {', '.join(c_number(v) for v in code.sigma_RN)} }}"
            "  /* target attitude, MRP of R relative to N */"] if code.sigma_RN is not None else []),
         "/* offset and length in x of each group of the prediction state */"]
    for g, ps in code.groups:
        L += [f"#define {NAME}_MPC_X_{g} {ps[0]}", f"#define {NAME}_MPC_N_{g} {len(ps)}"]
    L += [f"#define {NAME}_MPC_MEM {code.mem}  /* reals of a vscmg_api_mpc_memory's plan */",
          "/* work arrays of one vscmg_api_mpc call, at least 1 */"]
    L += [f"#define {NAME}_MPC_WORK_{k[3:].upper()} {v}" for k, v in work.items()]
    objects = [f"extern const int {name}_mpc_state_index[{code.nx}];"]
    if code.plan is not None:
        objects += _plan_constants(code, name)
    L += c_linkage(objects)
    L += [f"#define {NAME}_MPC {{ \\",
          f"    .name = \"{name}\", .step = {name}_mpc_step, .warm_up = {name}_mpc_warm_up, \\",
          f"    .nx = {NAME}_MPC_NX, .nu = {NAME}_MPC_NU, .N = {NAME}_MPC_N, .ny = {NAME}_MPC_NY, \\",
          f"    .model_nx = {NAME}_NX, \\",
          f"    .state_index = {name}_mpc_state_index, .period = {NAME}_MPC_PERIOD, \\",
          f"    .steps_per_period = {NAME}_MPC_STEPS_PER_PERIOD, .mem = {NAME}_MPC_MEM, \\",
          f"    .sz_arg = {NAME}_MPC_WORK_ARG, .sz_res = {NAME}_MPC_WORK_RES, .sz_iw = {NAME}_MPC_WORK_IW, \\",
          f"    .sz_w = {NAME}_MPC_WORK_W }}"]
    return "\n".join(L) + "\n"


EXTERN_C_BEGIN = ("#ifdef __cplusplus", 'extern "C" {', "#endif")
EXTERN_C_END = ("#ifdef __cplusplus", '} /* extern "C" */', "#endif")


def c_linkage(lines: list[str]) -> list[str]:
    """Header lines declaring objects of the C unit, given C linkage under C++ (a C compiler sees only
    the guard lines more): without it a C++ compiler of the MSVC ABI names them as C++ objects, which
    the C objects do not define (docs/embedding.md, "From C++")."""
    return [*EXTERN_C_BEGIN, *lines, *EXTERN_C_END]


def _plan_constants(code: MpcCode, name: str) -> list[str]:
    NAME, nY = name.upper(), code.ny * (code.N + 1)
    y = f"{name}_mpc_plan_Y" if nY else "NULL"
    return [f"/* the first call's plan made on the ground ([mpc] warm_start): {name}_mpc_plan_X, _U"
            + (", _Y" if nY else "") + ", column-major */",
            f"#define {NAME}_MPC_HAS_PLAN 1",
            f"#define {NAME}_MPC_PLAN_X_SIZE {code.nx * (code.N + 1)}  /* {NAME}_MPC_NX x ({NAME}_MPC_N + 1) */",
            f"#define {NAME}_MPC_PLAN_U_SIZE {code.nu * code.N}  /* {NAME}_MPC_NU x {NAME}_MPC_N */",
            f"#define {NAME}_MPC_PLAN_Y_SIZE {nY}  /* {NAME}_MPC_NY x ({NAME}_MPC_N + 1)"
            + ("" if nY else ": no multipliers, no array") + " */",
            f"extern const casadi_real {name}_mpc_plan_X[{NAME}_MPC_PLAN_X_SIZE];",
            f"extern const casadi_real {name}_mpc_plan_U[{NAME}_MPC_PLAN_U_SIZE];",
            *([f"extern const casadi_real {name}_mpc_plan_Y[{NAME}_MPC_PLAN_Y_SIZE];"] if nY else []),
            "/* start a vscmg_api_mpc_memory from it instead of the warm-up (with vscmg_api_mpc.h): */",
            f"#define {NAME}_MPC_INIT_GROUND_PLAN(mem) \\",
            f"    vscmg_api_mpc_init_plan((mem), {name}_mpc_plan_X, {name}_mpc_plan_U, {y})"]


def _plan_arrays(code: MpcCode, name: str, c_number) -> str:
    p, unit = code.plan, f"{name}_{SUFFIX}"
    L = [f"\n/* ---- written by vscmg: the first call's plan made on the ground ({unit}.h; [mpc] warm_start: "
         f"{p.source}) ---- */"]
    for what, a in (("X", p.X), ("U", p.U), ("Y", p.Y)):
        vals = [c_number(float(v)) for v in np.asarray(a, dtype=float).ravel(order="F")]
        if not vals:
            continue
        L.append(f"CASADI_SYMBOL_EXPORT const casadi_real {name}_mpc_plan_{what}[{len(vals)}] = {{")
        L += ["    " + ", ".join(vals[i:i + 4]) + ("," if i + 4 < len(vals) else "") for i in range(0, len(vals), 4)]
        L.append("};")
    return "\n".join(L) + "\n"


def mpc_files(code: MpcCode, name: str, model_nx: int, c_number, to_float=None) -> tuple[dict[str, str], dict]:
    """File name -> text of the MPC's unit and API, and the manifest's ``mpc`` entry. ``to_float``: the
    single-precision build's post-processing of CasADi's C (generate.to_single_precision), None for double."""
    check_code(code, name, model_nx)
    unit = f"{name}_{SUFFIX}"
    float_ = to_float is not None
    c_text, h_text = _casadi_text(code, unit, float_)
    if float_:
        c_text = beyond_float(to_float(c_text))
    work = mpc_work(h_text, name)
    table = ", ".join(str(i) for i in code.state_index)
    c_text += (f"\n/* ---- written by vscmg: index in the model's state of each prediction state ({unit}.h) ---- */\n"
               f"CASADI_SYMBOL_EXPORT const int {name}_mpc_state_index[{code.nx}] = {{ {table} }};\n")
    if code.plan is not None:
        c_text += _plan_arrays(code, name, c_number)
    guard = f"{unit.upper()}_H_INCLUDED"
    header = (_doc(code, name, work, float_) + f"#ifndef {guard}\n#define {guard}\n\n#include \"{name}.h\"\n\n"
              + h_text + _constants(code, name, work, c_number) + f"\n#endif /* {guard} */\n")
    files = {f"{unit}.c": c_text, f"{unit}.h": header}
    for f in MPC_API_FILES:
        files[f] = (C_DIR / f).read_text()
    entry = {"form": code.form, "summary": code.summary, "period": code.period,
             "steps_per_period": code.steps_per_period, "sizes": {"nx": code.nx, "nu": code.nu, "N": code.N},
             "state_index": list(code.state_index), "ny": code.ny, "groups": {g: list(ps) for g, ps in code.groups},
             "functions": [f"{unit}_warm_up", f"{unit}_step"], "work": work, "mem": code.mem,
             "files": [f"{unit}.c", f"{unit}.h", *MPC_API_FILES], "bounds": dict(code.bounds)}
    if code.plan is not None:
        entry["plan"] = {"from": code.plan.source, "cost": code.plan.cost, "sha256": code.plan.digest(),
                         "arrays": [f"{unit}_plan_{k}" for k in ("X", "U", "Y") if k != "Y" or code.ny]}
    return files, entry
