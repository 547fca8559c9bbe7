"""Generate one C99 translation unit, its documented header and a JSON manifest from a model.

:func:`render` turns a model into file texts (pure: nothing is written); :func:`generate` writes them,
with the hand-written API (``c/vscmg_api.[ch]``, copied verbatim) beside them.

Files of ``generate(model, out_dir, name)``:

* ``<name>.c``        every function of :func:`vscmg.codegen.functions.generated_functions`
* ``<name>.h``        their prototypes, each argument's order, units and size, the work-array sizes,
                      the state layout, the binding for the C API (``<NAME>_MODEL``) and, given a
                      scenario, its initial state, commands, step and parameter vector
* ``<name>_manifest.json``  function names, inputs and outputs with sizes, instruction counts, work
                      sizes, the model hash, the casadi and vscmg versions
* ``vscmg_api.h``, ``vscmg_api.c``  the hand-written API (same for every model)

The single-precision variant (``float_=True``) declares ``casadi_real`` as float and, beyond CasADi's
own float output, writes every literal as a float constant and calls the float maths functions
(``sinf``, ``sqrtf``...), so that no double arithmetic is left (checked with -Wdouble-promotion).
"""

from __future__ import annotations

import json
import re
import shutil
import tempfile
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import casadi as cs
import numpy as np

import vscmg
from vscmg.model.build import Model
from vscmg.model.energy import ENERGY_COLUMNS, ENERGY_NAMES, N_ENERGY
from vscmg.model.layout import HUB_GROUPS, STATE_GROUPS, STATE_UNITS
from vscmg.model.params import ParamMode, Scenario, initial_command

from .functions import (C_DIR, INCREMENT, JACOBIAN, STATE_MEANING, Argument, Generated, generated_functions,
                        param_table, state_groups)

API_FILES = ("vscmg_api.h", "vscmg_api.c")
EXAMPLE_FILES = ("vscmg_example_util.h",)
"""Hand-written C written beside the API for the programs built on an output (examples, harness, bench)."""
API_FUNCTIONS = ("rk4_increment", "energy")
"""Generated functions the API calls: its work arrays are sized for the larger of the two."""

FORMAT_VERSION = 4
"""Bumped whenever the generated text changes for the same model (part of the build cache key)."""

FLOAT_MATH = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "log",
              "log10", "sqrt", "cbrt", "pow", "fabs", "fmin", "fmax", "floor", "ceil", "fmod", "erf",
              "expm1", "log1p", "hypot", "copysign")
_FLOAT_CALL = re.compile(r"\b(" + "|".join(FLOAT_MATH) + r")\(")
# CasADi's logical operations on reals, (c?x:0), (!c), (a&&b), (a||b): the float -> truth-value
# conversion spelt out (c != 0), the same meaning (NaN included), so that -Wfloat-conversion (clang)
# has nothing to report
_OPERAND = r"(a\d+|w\d+|w\[\d+\])"
_CONDITION = re.compile(r"\(" + _OPERAND + r"\?")
_NOT = re.compile(r"\(!\s*" + _OPERAND + r"\s*\)")
_LOGICAL = re.compile(r"\(" + _OPERAND + r"(&&|\|\|)" + _OPERAND + r"\)")
_LITERAL = re.compile(r"(?<![\w.])((?:\d+\.\d*|\.\d+)(?:[eE][-+]?\d+)?|\d+[eE][-+]?\d+)(?![\w.])")
_SZ = re.compile(r"#define (\w+)_SZ_(ARG|RES|IW|W) (\d+)")


@dataclass(frozen=True)
class Options:
    """What changes the generated text besides the model."""

    name: str = "vscmg"
    float_: bool = False
    jacobians: bool = True
    avoid_stack: bool = False  # CasADi's option: locals in the caller's work array w instead of the stack
    functions: tuple[str, ...] | None = None  # only these (and what the C API needs); None: all

    def as_dict(self) -> dict:
        return {"name": self.name, "precision": "float" if self.float_ else "double",
                "jacobians": self.jacobians, "avoid_stack": self.avoid_stack,
                "functions": list(self.functions) if self.functions is not None else None}


def generate(model: Model, out_dir, name: str = "vscmg", float_: bool = False, *, jacobians: bool = True,
             avoid_stack: bool = False, functions=None, scenario: Scenario | None = None,
             check_space: Callable[[int], None] | None = None, mpc=None) -> dict:
    """Write ``<name>.c``, ``<name>.h``, ``<name>_manifest.json`` and the C API to ``out_dir``.

    ``functions`` (optional): generate only these quantities (e.g. ``["rk4_step", "xdot_jac"]``) and
    what the C API needs (``rk4_increment``, ``energy``). ``scenario`` (optional) adds its initial
    state, commands, step size and step count (and, for a vector build, its parameter vector) to the
    header, for the example program. ``check_space(bytes)`` (optional) is called with the size of all
    the files before any is written (to refuse what the disk cannot take). ``mpc`` (optional, a
    :class:`vscmg.codegen.mpc.MpcCode`): an onboard MPC's step and warm-up, written as their own unit
    ``<name>_mpc.[ch]`` with the C API ``vscmg_api_mpc.[ch]``. Returns the manifest.
    """
    only = tuple(functions) if functions is not None else None
    files = render(model, Options(name, float_, jacobians, avoid_stack, only), scenario, mpc=mpc)
    if check_space is not None:
        check_space(sum(len(text.encode()) for text in files.values()))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for fname, text in files.items():
        (out / fname).write_text(text)
    return json.loads(files[f"{name}_manifest.json"])


def render(model: Model, opts: Options, scenario: Scenario | None = None,
           extra: tuple[Generated, ...] = (), mpc=None) -> dict[str, str]:
    """File name -> text of everything :func:`generate` writes; ``extra``: more functions in the same
    unit (the FMU's target-attitude chain, codegen/fmu.py); ``mpc``: an MPC's unit beside it
    (:mod:`vscmg.codegen.mpc`)."""
    gen = generated_functions(model, opts.name, opts.jacobians, opts.functions)
    closed_loop = scenario is not None and scenario.control is not None
    if closed_loop:  # the scenario's FSW chain and one FSW period in the same unit (codegen/control.py)
        from .control import control_generated

        gen = gen + control_generated(model, scenario, opts.name, gen)
    gen = gen + list(extra)
    c_text, h_text = _casadi_text(gen, opts)
    work = work_sizes(h_text)
    c_text += _runner_c(model, opts, work)
    h_text = _before_extern_c_end(h_text, _runner_h(model, opts))
    scen = _scenario_constants(model, scenario) if scenario is not None else None
    manifest = _manifest(model, opts, gen, work, scen)
    files = {
        f"{opts.name}.c": c_text,
        f"{opts.name}.h": _header(model, opts, gen, work, h_text, scen),
        f"{opts.name}_manifest.json": json.dumps(manifest, indent=1) + "\n",
    }
    for f in API_FILES + EXAMPLE_FILES:
        files[f] = (C_DIR / f).read_text()
    if closed_loop:
        from .control import add_control_files

        add_control_files(files, model, scenario, opts, work, manifest, lambda v: _c_number(v, opts.float_))
    if mpc is not None:
        from .mpc import mpc_files

        mfiles, manifest["mpc"] = mpc_files(mpc, opts.name, model.layout.nx, lambda v: _c_number(v, opts.float_),
                                            to_single_precision if opts.float_ else None)
        files.update(mfiles)
    manifest["files"] = sorted(files)
    files[f"{opts.name}_manifest.json"] = json.dumps(manifest, indent=1) + "\n"
    return files


def _casadi_text(gen: list[Generated], opts: Options) -> tuple[str, str]:
    """CasADi's .c and .h for the functions (float variant post-processed)."""
    cg_opts = {"with_header": True, "casadi_real": "float" if opts.float_ else "double",
               "avoid_stack": opts.avoid_stack, "verbose": False}
    cg = cs.CodeGenerator(opts.name, cg_opts)
    for g in gen:
        cg.add(g.function)
    tmp = Path(tempfile.mkdtemp(prefix="vscmg-cg-"))
    try:
        cg.generate(str(tmp) + "/")
        c_text = (tmp / f"{opts.name}.c").read_text()
        h_text = (tmp / f"{opts.name}.h").read_text()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if opts.float_:
        c_text = to_single_precision(c_text)
    return c_text, h_text


def to_single_precision(c_text: str) -> str:
    """Float literals, float maths calls and explicit truth tests in the code lines of a CasADi float
    build."""
    out = []
    for line in c_text.splitlines(keepends=True):
        s = line.lstrip()
        if s.startswith(("/*", "*", "#", "//")):
            out.append(line)
            continue
        line = _FLOAT_CALL.sub(lambda m: m.group(1) + "f(", line)
        line = _CONDITION.sub(lambda m: f"({m.group(1)}!=0?", line)
        line = _NOT.sub(lambda m: f"({m.group(1)}==0)", line)
        line = _LOGICAL.sub(lambda m: f"({m.group(1)}!=0{m.group(2)}{m.group(3)}!=0)", line)
        out.append(_LITERAL.sub(lambda m: m.group(1) + "f", line))
    return "".join(out)


RUNNER = "rk4_run"
"""The generated loop ``<name>_rk4_run``: blocks of RK4 steps with the state (and energy) logged."""


def _runner_signature(model: Model, opts: Options) -> str:
    p = "const casadi_real *p, " if model.param_mode is ParamMode.VECTOR else ""
    return (f"long {opts.name}_{RUNNER}(casadi_real *x, const casadi_real *u, {p}casadi_real dt, "
            "long n_samples, long log_every, casadi_real *X, casadi_real *E)")


def _runner_h(model: Model, opts: Options) -> str:
    return f"""
/* {opts.name}_{RUNNER}: n_samples blocks of log_every RK4 steps of dt seconds from x (updated in
 * place), commands u held; after each block the state is copied to X + k*NX and, when E is not NULL,
 * its energy figures to E + k*{N_ENERGY} (totOrbEnergy, totRotEnergy, totOrbAngMomPntN_N[3],
 * totRotAngMomPntC_N[3]). Each step adds {opts.name}_{INCREMENT} to x by plain addition, so the
 * states are those of {opts.name}_rk4_step. Returns the number of steps taken: n_samples*log_every, or
 * fewer when a step would make the state non-finite (NaN or inf; x is then the state before that
 * step and the samples after it are not written); -1 when a generated function fails. Work memory
 * is on the stack (the sizes of {opts.name}_{INCREMENT} and {opts.name}_energy). */
{_runner_signature(model, opts)};
"""


def _before_extern_c_end(h_text: str, text: str) -> str:
    """``text`` inserted in CasADi's header before its closing ``extern "C"`` block (or at the end)."""
    end = '#ifdef __cplusplus\n} /* extern "C" */'
    i = h_text.rfind(end)
    return h_text + text if i < 0 else h_text[:i] + text.lstrip("\n") + "\n" + h_text[i:]


def _runner_c(model: Model, opts: Options, work: dict) -> str:
    """The C of ``<name>_rk4_run`` (appended to CasADi's translation unit)."""
    name, nx = opts.name, model.layout.nx
    aw = _api_work(opts, work)
    vector = model.param_mode is ParamMode.VECTOR
    p_arg = "  arg[3] = p;\n" if vector else ""
    pe_arg = "  arg[1] = p;\n" if vector else ""
    energy_res = " ".join(f"res[{i}] = e + {ENERGY_COLUMNS[k].start};" for i, k in enumerate(ENERGY_NAMES))
    return f"""
/* ---- {name}_{RUNNER}: written by vscmg (see {name}.h) ---- */
CASADI_SYMBOL_EXPORT {_runner_signature(model, opts)} {{
  const casadi_real *arg[{aw["sz_arg"]}];
  casadi_real *res[{aw["sz_res"]}];
  casadi_int iw[{aw["sz_iw"]}];
  casadi_real w[{aw["sz_w"]}];
  casadi_real dx[{nx}];
  long k, j, done = 0;
  casadi_int i;
  for (k = 0; k < n_samples; ++k) {{
    for (j = 0; j < log_every; ++j) {{
      arg[0] = x; arg[1] = u; arg[2] = &dt;
{p_arg}      res[0] = dx;
      if ({name}_{INCREMENT}(arg, res, iw, w, 0) != 0) return -1;
      for (i = 0; i < {nx}; ++i) {{
        dx[i] += x[i];
        if (!isfinite(dx[i])) return done;
      }}
      for (i = 0; i < {nx}; ++i) x[i] = dx[i];
      ++done;
    }}
    for (i = 0; i < {nx}; ++i) X[k * {nx} + i] = x[i];
    if (E != 0) {{
      casadi_real *e = E + k * {N_ENERGY};
      arg[0] = x;
{pe_arg}      {energy_res}
      if ({name}_energy(arg, res, iw, w, 0) != 0) return -1;
    }}
  }}
  return done;
}}
"""


def work_sizes(h_text: str) -> dict[str, dict[str, int]]:
    """Work-array sizes of each generated function, as the generated code declares them."""
    sizes: dict[str, dict[str, int]] = {}
    for fn, kind, val in _SZ.findall(h_text):
        sizes.setdefault(fn, {})[f"sz_{kind.lower()}"] = int(val)
    return sizes


def _api_work(opts: Options, work: dict) -> dict[str, int]:
    """Work of one API call (max over the functions it calls), each at least 1 (C has no empty arrays)."""
    fns = [work[f"{opts.name}_{q}"] for q in API_FUNCTIONS]
    return {k: max(1, *(w[k] for w in fns)) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}


def _scenario_constants(model: Model, scenario: Scenario) -> dict:
    from vscmg.model.build import model_initial_state

    sc = scenario.spacecraft
    if sc.shape != model.shape:
        raise ValueError(f"scenario {scenario.source} has shape {sc.shape.key}, the model {model.shape.key}")
    return {"source": scenario.source, "x0": model_initial_state(model, sc).tolist(),
            "u": initial_command(sc).tolist(), "dt": scenario.integrator.dt,
            "steps": scenario.integrator.steps}


def _arg_dict(a: Argument) -> dict:
    return {"name": a.name, "rows": a.rows, "cols": a.cols, "units": a.units}


def _manifest(model: Model, opts: Options, gen: list[Generated], work: dict, scen: dict | None) -> dict:
    lay = model.layout
    m = {
        "name": opts.name,
        "runner": f"{opts.name}_{RUNNER}",
        "model_hash": model.hash,
        "vscmg_version": vscmg.__version__,
        "casadi_version": cs.__version__,
        "format_version": FORMAT_VERSION,
        "options": opts.as_dict(),
        "param_mode": model.param_mode.value,
        "shape": {"modes": [md.value for md in model.shape.modes], "gravity": model.shape.gravity},
        "sizes": {"nx": lay.nx, "nu": lay.nu, "nq": lay.nq, "np": len(param_table(model)),
                  "n_devices": lay.n, "n_theta": lay.n_theta},
        "state": lay.state_names(),
        "controls": lay.control_names(),
        "accelerations": lay.accel_names(),
        "parameters": [n for n, _ in param_table(model)],
        "functions": [
            {"name": g.c_name, "quantity": g.quantity, "summary": g.summary,
             "inputs": [_arg_dict(a) for a in g.inputs], "outputs": [_arg_dict(a) for a in g.outputs],
             "instructions": g.instructions, "calls": list(g.calls), "work": work[g.c_name]}
            for g in gen
        ],
        "api_work": _api_work(opts, work),
    }
    if scen is not None:
        m["scenario"] = scen
    return m


# --------------------------------------------------------------------------------------------------
# The header

def _c_number(v: float, float_: bool) -> str:
    if float_:
        return str(np.float32(v)) + "f"  # the shortest text that rounds to the same float
    return repr(float(v))


def _initializer(values, float_: bool) -> str:
    vals = [_c_number(v, float_) for v in values]
    lines, line = [], []
    for v in vals:
        line.append(v)
        if len(line) == 4:
            lines.append(", ".join(line))
            line = []
    if line:
        lines.append(", ".join(line))
    return "{ \\\n    " + ", \\\n    ".join(lines) + " }"


def _table(rows: list[tuple[str, ...]], indent: str = " *   ", width: int = 110) -> list[str]:
    """Aligned columns; the last column wraps at ``width`` characters."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]) - 1)]
    out = []
    for r in rows:
        head = indent + "  ".join(c.ljust(w) for c, w in zip(r[:-1], widths)) + "  "
        pad = " *" + " " * (len(head) - 2)
        out += [ln.rstrip() for ln in textwrap.wrap(r[-1], width=max(len(head) + 40, width),
                                                     initial_indent=head, subsequent_indent=pad,
                                                     break_on_hyphens=False)
                or [head.rstrip()]]
    return out


def _index_text(s: slice) -> str:
    return f"{s.start}" if s.stop - s.start == 1 else f"{s.start}..{s.stop - 1}"


def _doc_comment(model: Model, opts: Options, gen: list[Generated], work: dict) -> str:
    lay = model.layout
    name, NAME = opts.name, opts.name.upper()
    vector = model.param_mode is ParamMode.VECTOR
    modes = ", ".join(f"{i}: {m.value}" for i, m in enumerate(model.shape.modes))
    L = [
        f"/* {name}.h: embeddable C of a spacecraft with variable-speed CMGs.",
        f" * Generated by vscmg {vscmg.__version__} with CasADi {cs.__version__}; model hash {model.hash}.",
        " * Do not edit: regenerate with `vscmg codegen`.",
        " *",
        f" * Devices: {lay.n} ({modes}); gravity: {'point mass at C' if model.shape.gravity else 'none'}.",
        " * Parameters: " + (f"passed as the vector p [{NAME}_NP], the last input of every function."
                             if vector else "baked in (the numbers of one spacecraft are constants in the code)."),
        f" * Precision: {'float' if opts.float_ else 'double'} (casadi_real); integers: casadi_int (long long int).",
        " * Units: SI, angles in rad, rates in rad/s. Matrices: dense, column-major (entry (i,j) at i + rows*j).",
        " *",
        " * CALLING CONVENTION (CasADi's, the same for every function F below)",
        " *   int F(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);",
        " *   arg[i] points to input i, res[j] to output j, in the order listed; returns 0 on success.",
        " *   A NULL arg[i] reads as zeros; a NULL res[j] skips output j. arg must have at least F_SZ_ARG",
        " *   entries and res F_SZ_RES (entries past the inputs/outputs are scratch); iw and w at least",
        " *   F_SZ_IW and F_SZ_W elements (NULL when 0); mem: pass 0. Inputs and outputs must not overlap.",
        " *   No function allocates memory, keeps state between calls or writes global or static data:",
        " *   all are reentrant. Locals live on the stack"
        + (" (avoid_stack build: in w instead)." if opts.avoid_stack else " (see the manifest for measured use)."),
        " *",
        f" * STATE x [{NAME}_NX = {lay.nx}]",
    ]
    L += _table([(_index_text(s), k, STATE_UNITS[k], STATE_MEANING[k]) for k, s in state_groups(lay)])
    L += [" *", f" * CONTROLS u [{NAME}_NU = {lay.nu}], N m"]
    L += _table([(_index_text(lay.u_g), "u_g", "gimbal torque, per device"),
                 (_index_text(lay.u_s), "u_s", "wheel torque, per device")])
    L += [" *", f" * ACCELERATIONS a [{NAME}_NQ = {lay.nq}] (the order of the rows and columns of M, f and a)"]
    L += _table([(_index_text(lay.rDDot), "rDDot_BN_B", "m/s^2", "inertial acceleration of B, in B"),
                 (_index_text(lay.omegaDot), "omegaDot_BN_B", "rad/s^2", "angular acceleration of B, in B"),
                 (_index_text(lay.gammaDDot), "gammaDDot", "rad/s^2", "gimbal acceleration, per device"),
                 (_index_text(lay.OmegaDot), "OmegaDot", "rad/s^2", "wheel acceleration, per device")])
    if vector:
        L += [" *", f" * PARAMETERS p [{NAME}_NP = {len(param_table(model))}] (vscmg.model.params.param_names)"]
        L += _table([(str(i), pname, unit or "-") for i, (pname, unit) in enumerate(param_table(model))]
                    if param_table(model) else [("", "", "")])
    L += [" *", " * FUNCTIONS (SX instructions: operations of one call; work sizes: F_SZ_ARG/RES/IW/W below)"]
    for g in gen:
        w = work[g.c_name]
        L += [" *", f" * {g.c_name}: {g.summary}.",
              f" *   {g.instructions} instructions; SZ_ARG {w['sz_arg']}, SZ_RES {w['sz_res']}, "
              f"SZ_IW {w['sz_iw']}, SZ_W {w['sz_w']}."]
        rows = [(f"arg[{i}]", a.name, a.shape_text(), a.units, a.meaning) for i, a in enumerate(g.inputs)]
        rows += [(f"res[{j}]", a.name, a.shape_text(), a.units, a.meaning) for j, a in enumerate(g.outputs)]
        L += _table([r[:3] + (f"[{r[3]}] {r[4]}" if r[3] else r[4],) for r in rows], " *     ")
    if any(g.quantity == JACOBIAN for g in gen):
        L += [" *", f" * {name}_{JACOBIAN} is built by CasADi's algorithmic differentiation of {name}_xdot; "
              "its outputs are", " * written dense (structural zeros included)."]
    L += [" *", " * The hand-written API (vscmg_api.h) runs these functions one step per call: bind it with",
          f" *   const vscmg_api_model model = {NAME}_MODEL;   and size its work with {NAME}_WORK_*.", " */"]
    return "\n".join(L) + "\n"


def _constants(model: Model, opts: Options, work: dict, scen: dict | None) -> str:
    lay = model.layout
    name, NAME = opts.name, opts.name.upper()
    npar = len(param_table(model))
    aw = _api_work(opts, work)
    offsets = {k: getattr(lay, k).start for k in STATE_GROUPS}  # <NAME>_X_<group>: offset in x (theta's is nx when absent)
    L = ["", f"/* ---- {name}: sizes, state layout and the binding of the C API (vscmg_api.h) ---- */",
         f"#define {NAME}_NX {lay.nx}", f"#define {NAME}_NU {lay.nu}", f"#define {NAME}_NQ {lay.nq}",
         f"#define {NAME}_NP {npar}  /* 0: parameters baked in */",
         f"#define {NAME}_N_DEVICES {lay.n}", f"#define {NAME}_N_THETA {lay.n_theta}",
         f"#define {NAME}_FLOAT {1 if opts.float_ else 0}  /* 1: casadi_real is float */",
         "/* offset in x of each state group (groups are contiguous, see STATE above) */"]
    L += [f"#define {NAME}_X_{k} {v}" for k, v in offsets.items()]
    L += [f"/* work arrays of one vscmg_api call (max over {', '.join(name + '_' + q for q in API_FUNCTIONS)}),"
          " at least 1 */"]
    L += [f"#define {NAME}_WORK_{k[3:].upper()} {v}" for k, v in aw.items()]
    L += ["/* initialiser of a vscmg_api_model (vscmg_api.h) for this code */",
          f"#define {NAME}_MODEL {{ \\",
          f"    .name = \"{name}\", .nx = {NAME}_NX, .nu = {NAME}_NU, .np = {NAME}_NP, \\",
          f"    .n_devices = {NAME}_N_DEVICES, .n_theta = {NAME}_N_THETA, .is_float = {NAME}_FLOAT, \\",
          "    .x = { " + ", ".join(f".{k} = {NAME}_X_{k}" for k in HUB_GROUPS) + ", \\",
          "           " + ", ".join(f".{k} = {NAME}_X_{k}" for k in STATE_GROUPS[len(HUB_GROUPS):]) + " }, \\",
          f"    .sz_arg = {NAME}_WORK_ARG, .sz_res = {NAME}_WORK_RES, .sz_iw = {NAME}_WORK_IW, \\",
          f"    .sz_w = {NAME}_WORK_W, .rk4_increment = {name}_rk4_increment, .energy = {name}_energy }}"]
    if scen is not None:
        L += ["", f"/* ---- the scenario {scen['source']}: initial state (model_initial_state), commands, step ---- */",
              f"#define {NAME}_SCENARIO_X0 {_initializer(scen['x0'], opts.float_)}",
              f"#define {NAME}_SCENARIO_U {_initializer(scen['u'], opts.float_)}",
              f"#define {NAME}_SCENARIO_DT {_c_number(scen['dt'], opts.float_)}",
              f"#define {NAME}_SCENARIO_STEPS {scen['steps']}L"]
        if npar:
            L.append(f"#define {NAME}_SCENARIO_P {_initializer(model.p, opts.float_)}")
    return "\n".join(L) + "\n"


def _header(model: Model, opts: Options, gen: list[Generated], work: dict, h_text: str,
            scen: dict | None) -> str:
    guard = f"{opts.name.upper()}_H_INCLUDED"
    return (_doc_comment(model, opts, gen, work) + f"#ifndef {guard}\n#define {guard}\n\n" + h_text
            + _constants(model, opts, work, scen) + f"\n#endif /* {guard} */\n")
