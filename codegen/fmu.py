"""An FMI 2.0 Functional Mock-up Unit (Model Exchange and Co-Simulation) of a scenario's generated C.

:func:`build_fmu` writes ``OUT.fmu``, a zip holding

* ``modelDescription.xml``: every variable (states named as in docs/notation.md with FMI's 1-based
  element convention, ``sigma_BN[1]``, their derivatives ``der(sigma_BN[1])``, the commanded torques
  as inputs, the energy and momentum figures, the gimbal frame and the manipulability as outputs, the
  RK4 step ``dt`` and, for a ``--params vector`` build, the parameter vector as fixed parameters),
  with units (:data:`vscmg.model.layout.STATE_UNITS`, :data:`vscmg.model.params.PARAM_UNITS`) and
  descriptions;
* ``binaries/linux64/<name>.so``: compiled for this host (through :func:`vscmg.codegen.build.run_compiler`,
  kept in the one build cache, ``<cache>/fmu/``);
* ``sources/``: the generated ``<name>.[ch]`` (:func:`vscmg.codegen.generate.render`, the same C as
  ``vscmg codegen``), ``vscmg_fmu_model.h`` (what binds the wrapper to the model), the hand-written
  wrapper ``vscmg_fmi2.c`` and the standard FMI 2.0 headers, so that other platforms can build it.

A closed-loop scenario (a ``[control]`` table) gives a Co-Simulation-only FMU that flies the FSW chain
inside at its period, with the target attitude ``sigma_RN`` as input and the chain's commands and
what it computed as outputs. docs/fmu.md describes the variables, the calls and the limits.
"""

from __future__ import annotations

import hashlib
import os
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

import vscmg
from vscmg.model.build import GIMBAL_NAMES, Model, build_model, model_initial_state
from vscmg.model.energy import ENERGY_COLUMNS, ENERGY_NAMES, N_ENERGY
from vscmg.model.files import atomic_write, check_writable
from vscmg.model.layout import STATE_UNITS
from vscmg.model.params import ParamMode, Scenario, initial_command, pack, param_names
from vscmg.model.validate import InputError, member, wrong_type

from .build import WARNINGS, accepts, compiler_version, require_compiler, run_compiler
from .cache import cache_root, cached, key_of
from .functions import ARGUMENT_DOCS, C_DIR, STATE_MEANING, check_name, param_unit, state_groups
from .generate import RUNNER, Options, render, work_sizes

FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
"""The Modelica Association's FMI 2.0 headers (2-clause BSD), shipped verbatim in c/fmi2/."""
WRAPPER = "vscmg_fmi2.c"
BINDING = "vscmg_fmu_model.h"
PLATFORM = "linux64"
FMU_FORMAT = 2
"""Bumped whenever the FMU's layout or wrapper changes for the same model (part of the cache key)."""
NAME_CHARS = 64
"""Characters of an instance name the FMU keeps (for its messages)."""

BASE_UNITS = {"kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "rad": {"rad": 1},
              "N": {"kg": 1, "m": 1, "s": -2}, "J": {"kg": 1, "m": 2, "s": -2}}
"""SI base units of the unit symbols vscmg writes (FMI's BaseUnit exponents)."""


def base_unit(unit: str) -> dict[str, int]:
    """The SI base-unit exponents of a unit as vscmg writes it (``kg m^2/s``, ``N m``, ``rad/s^2``)."""
    num, _, den = unit.partition("/")
    out: dict[str, int] = {}
    for part, sign in ((num, 1), (den, -1)):
        for tok in part.split():
            sym, _, exp = tok.partition("^")
            if sym not in BASE_UNITS:
                raise ValueError(f"unit {unit!r}: unknown symbol {sym!r}")
            for b, e in BASE_UNITS[sym].items():
                out[b] = out.get(b, 0) + sign * e * int(exp or 1)
    return {b: e for b, e in out.items() if e}


def fmi_name(name: str) -> str:
    """vscmg's 0-based element names (``sigma_BN[0]``, ``vscmg[0].rGB_B[1]``) in FMI's 1-based convention."""
    return re.sub(r"\[(\d+)\]", lambda m: f"[{int(m.group(1)) + 1}]", name)


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    causality: str  # local, input, output, parameter
    variability: str  # continuous, fixed, tunable
    description: str
    unit: str = ""
    start: float | None = None
    initial: str | None = None  # exact, calculated (None: FMI's default)
    derivative: int | None = None  # 1-based index of the state this is the derivative of


@dataclass(frozen=True)
class Layout:
    """Value references of one FMU (the wrapper's r[] array, vscmg_fmu_model.h) and its variables."""

    offsets: dict[str, int]
    size: int
    variables: tuple[Variable, ...]
    start: np.ndarray  # r[] at instantiation
    n_fsw: int = 0


GIMBAL_AXES = {"gsHat_B": "spin axis at the gimbal angle, in B",
               "gtHat_B": "transverse axis (the direction of the gimbal-rate torque), in B",
               "ggHat_B": "gimbal axis, in B"}
FSW_OUTPUTS = ("sigma_BR", "torqueRequestBody", "gimbalRates", "wheelAccels", "delta", "W_s")
"""What the closed-loop FMU reports of each FSW call besides the commands, in its r[] order."""


def variable_layout(model: Model, scenario: Scenario) -> Layout:
    lay = model.layout
    n, nx, nu = lay.n, lay.nx, lay.nu
    closed = scenario.control is not None
    vector = model.param_mode is ParamMode.VECTOR
    pnames = param_names(model.shape) if vector else []
    off = {"X": 0, "XDOT": nx, "U": 2 * nx, "E": 2 * nx + nu}
    off["G"] = off["E"] + N_ENERGY
    off["DT"] = off["G"] + 9 * n + 1
    off["P"] = off["DT"] + 1
    off["TARGET"] = off["P"] + len(pnames)
    off["FSW"] = off["TARGET"] + 3
    n_fsw = 9 + 3 * n if closed else 0
    size = off["FSW"] + n_fsw
    start = np.zeros(size)
    x0 = model_initial_state(model, scenario.spacecraft)
    start[:nx] = x0
    start[off["U"]:off["U"] + nu] = initial_command(scenario.spacecraft)
    start[off["DT"]] = scenario.integrator.dt
    start[off["P"]:off["P"] + len(pnames)] = model.p if vector else []
    if closed:
        start[off["TARGET"]:off["TARGET"] + 3] = scenario.control.sigma_RN
        start[off["U"]:off["U"] + nu] = 0.0

    V: list[Variable] = []
    names = lay.state_names()
    group_of = {}
    for g, sl in state_groups(lay):
        for k in range(sl.start, sl.stop):
            group_of[k] = g
    for k, nm in enumerate(names):
        g = group_of[k]
        V.append(Variable(fmi_name(nm), k, "local", "continuous", _element(STATE_MEANING[g], g, nm),
                          STATE_UNITS[g], float(x0[k]), "exact"))
    for k, nm in enumerate(names):
        g = group_of[k]
        unit = _per_second(STATE_UNITS[g])
        V.append(Variable(f"der({fmi_name(nm)})", nx + k, "local", "continuous",
                          f"time derivative of {fmi_name(nm)}", unit, None, None, k + 1))
    u_names = lay.control_names()
    for k, nm in enumerate(u_names):
        kind = "gimbal" if nm.startswith("u_g") else "wheel"
        dev = int(nm[nm.index("[") + 1:-1]) + 1
        if closed:
            V.append(Variable(fmi_name(nm), off["U"] + k, "output", "continuous",
                              f"the FSW chain's commanded {kind} torque, device {dev} (held between its calls)", "N m"))
        else:
            V.append(Variable(fmi_name(nm), off["U"] + k, "input", "continuous",
                              f"commanded {kind} torque, device {dev} (conditioned as Basilisk's effector does)",
                              "N m", float(start[off["U"] + k])))
    e = off["E"]
    for nm in ENERGY_NAMES:
        units, meaning = ARGUMENT_DOCS[nm]
        cols = ENERGY_COLUMNS[nm]
        for j in range(cols.stop - cols.start):
            V.append(Variable(f"{nm}[{j + 1}]" if cols.stop - cols.start > 1 else nm, e + cols.start + j, "output",
                              "continuous", meaning, units))
    g = off["G"]
    for nm in GIMBAL_NAMES[:3]:
        units, axis = ARGUMENT_DOCS[nm][0], GIMBAL_AXES[nm]
        for i in range(n):
            for j in range(3):
                V.append(Variable(f"vscmg[{i + 1}].frame.{nm}[{j + 1}]", g, "output", "continuous",
                                  f"device {i + 1}: {axis}", units))
                g += 1
    V.append(Variable("manipulability", g, "output", "continuous", ARGUMENT_DOCS["manipulability"][1]))
    if not closed:
        V.append(Variable("dt", off["DT"], "parameter", "fixed",
                          "RK4 step of a Co-Simulation step (the scenario's); a communication step is a whole "
                          "number of them", "s", float(scenario.integrator.dt), "exact"))
    for k, pn in enumerate(pnames):
        V.append(Variable(fmi_name(pn), off["P"] + k, "parameter", "fixed",
                          f"spacecraft parameter {fmi_name(pn)} (docs/notation.md)",
                          param_unit(pn).replace(" (row-major)", ""), float(model.p[k]), "exact"))
    if closed:
        for j in range(3):
            V.append(Variable(f"sigma_RN[{j + 1}]", off["TARGET"] + j, "input", "continuous",
                              "target attitude: MRP of R relative to N (a fixed inertial target)", "-",
                              float(scenario.control.sigma_RN[j])))
        f = off["FSW"]
        from .control import DOCS

        for nm in FSW_OUTPUTS:
            units, meaning = DOCS[nm]
            size_ = {"sigma_BR": 3, "torqueRequestBody": 3, "delta": 1}.get(nm, n)
            for j in range(size_):
                V.append(Variable(nm if size_ == 1 else f"{nm}[{j + 1}]", f, "output", "continuous",
                                  f"the FSW chain's last call: {meaning}", units))
                f += 1
    return Layout(off, size, tuple(V), start, n_fsw)


def _element(meaning: str, group: str, name: str) -> str:
    idx = int(name[name.index("[") + 1:-1])
    if group in ("r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B"):
        return f"{meaning}, component {idx + 1}"
    if group == "theta":  # one per jitter-mode device, named by the device's index
        return f"wheel angle, device {idx + 1} (a jitter-mode device)"
    return meaning.replace("per device", f"device {idx + 1}")


def _per_second(unit: str) -> str:
    return {"m": "m/s", "m/s": "m/s^2", "-": "1/s", "rad": "rad/s", "rad/s": "rad/s^2"}[unit]


def _unit_attr(unit: str) -> str:
    return "" if unit in ("", "-", "1/s") else f" unit={quoteattr(unit)}"


def model_description(model: Model, scenario: Scenario, name: str, guid: str, layout: Layout,
                      sources: list[str]) -> str:
    closed = scenario.control is not None
    units = sorted({v.unit for v in layout.variables if _unit_attr(v.unit)})
    L = ['<?xml version="1.0" encoding="UTF-8"?>',
         f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(name)} guid="{guid}"',
         f'  description={quoteattr(_description(model, scenario))}',
         f'  generationTool="vscmg {vscmg.__version__}" variableNamingConvention="structured"',
         f'  numberOfEventIndicators="{0 if closed else 1}">']
    files = "".join(f'<File name="{f}"/>' for f in sources)
    if not closed:
        L.append(f'  <ModelExchange modelIdentifier="{name}" canGetAndSetFMUstate="false" '
                 'canSerializeFMUstate="false" providesDirectionalDerivative="false" '
                 'canNotUseMemoryManagementFunctions="false" completedIntegratorStepNotNeeded="false">')
        L.append(f'    <SourceFiles>{files}</SourceFiles>')
        L.append('  </ModelExchange>')
    L.append(f'  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true" '
             'canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" '
             'canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false" '
             'canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false">')
    L.append(f'    <SourceFiles>{files}</SourceFiles>')
    L.append('  </CoSimulation>')
    L.append('  <UnitDefinitions>')
    for u in units:
        exps = " ".join(f'{b}="{e}"' for b, e in base_unit(u).items())
        L.append(f'    <Unit name={quoteattr(u)}><BaseUnit {exps}/></Unit>')
    L.append('  </UnitDefinitions>')
    L.append('  <LogCategories>')
    L.append('    <Category name="logStatusError" description="every call that returns fmi2Error says why"/>')
    L.append('    <Category name="logAll" description="debug messages (fmi2SetDebugLogging)"/>')
    L.append('  </LogCategories>')
    steps = scenario.integrator.steps
    L.append(f'  <DefaultExperiment startTime="0" stopTime="{_num(steps * scenario.integrator.dt)}" '
             f'stepSize="{_num(scenario.integrator.dt)}"/>')
    L.append('  <ModelVariables>')
    for v in layout.variables:
        attrs = f'name={quoteattr(v.name)} valueReference="{v.vr}" description={quoteattr(v.description)}'
        attrs += f' causality="{v.causality}" variability="{v.variability}"'
        if v.initial is not None:
            attrs += f' initial="{v.initial}"'
        real = _unit_attr(v.unit)
        if v.start is not None:
            real += f' start="{_num(v.start)}"'
        if v.derivative is not None:
            real += f' derivative="{v.derivative}"'
        L.append(f'    <ScalarVariable {attrs}><Real{real}/></ScalarVariable>')
    L.append('  </ModelVariables>')
    index = {v.vr: k + 1 for k, v in enumerate(layout.variables)}
    outputs = [index[v.vr] for v in layout.variables if v.causality == "output"]
    ders = [index[v.vr] for v in layout.variables if v.derivative is not None]
    L.append('  <ModelStructure>')
    L.append('    <Outputs>' + "".join(f'<Unknown index="{i}"/>' for i in outputs) + '</Outputs>')
    L.append('    <Derivatives>' + "".join(f'<Unknown index="{i}"/>' for i in ders) + '</Derivatives>')
    L.append('    <InitialUnknowns>' + "".join(f'<Unknown index="{i}"/>' for i in sorted(outputs + ders))
             + '</InitialUnknowns>')
    L.append('  </ModelStructure>')
    L.append('</fmiModelDescription>')
    return "\n".join(L) + "\n"


def _num(v: float) -> str:
    return repr(float(v))


def _description(model: Model, scenario: Scenario) -> str:
    modes = ", ".join(m.value for m in model.shape.modes)
    grav = "gravity" if model.shape.gravity else "no gravity"
    loop = "; closed loop: Basilisk's VSCMG FSW chain inside" if scenario.control is not None else ""
    return (f"vscmg: rigid hub with {model.layout.n} VSCMGs ({modes}; {grav}) from {Path(scenario.source).name}, "
            f"parameters {model.param_mode.value}{loop}")


def _c_real(v: float) -> str:
    return repr(float(v)) if np.isfinite(v) else "0.0"


def binding_header(model: Model, scenario: Scenario, name: str, guid: str, layout: Layout, work: dict) -> str:
    """``vscmg_fmu_model.h``: the model's sizes, value references, start values and functions."""
    lay = model.layout
    closed = scenario.control is not None
    used = ["xdot", "condition", "energy", "gimbal_frame", "mrp_switch"] + (["fsw_chain_target"] if closed else [])
    sz = {k: max(1, *(work[f"{name}_{q}"][f"sz_{k}"] for q in used)) for k in ("arg", "res", "iw", "w")}
    o = layout.offsets
    L = ["/* vscmg_fmu_model.h: written by vscmg codegen --fmu; binds vscmg_fmi2.c to the generated model. */",
         "#ifndef VSCMG_FMU_MODEL_H_INCLUDED", "#define VSCMG_FMU_MODEL_H_INCLUDED", "",
         f'#include "{name}.h"', "",
         f'#define FMU_MODEL_NAME "{name}"', f'#define FMU_GUID "{guid}"', f"#define FMU_NAME_CHARS {NAME_CHARS}",
         f"#define FMU_NX {lay.nx}", f"#define FMU_NU {lay.nu}",
         f"#define FMU_NP {len(param_names(model.shape)) if model.param_mode is ParamMode.VECTOR else 0}",
         f"#define FMU_N_DEVICES {lay.n}",
         f"#define FMU_X_SIGMA_BN {lay.sigma_BN.start}", f"#define FMU_X_OMEGA_BN_B {lay.omega_BN_B.start}",
         f"#define FMU_X_GAMMA {lay.gamma.start}"]
    L += [f"#define FMU_VR_{k} {v}" for k, v in o.items()]
    L += [f"#define FMU_N_ENERGY {N_ENERGY}", "/* each energy figure's offset from FMU_VR_E (the energy layout) */"]
    L += [f"#define FMU_E_{k} {ENERGY_COLUMNS[k].start}" for k in ENERGY_NAMES]
    L += [f"#define FMU_N_FSW {layout.n_fsw}", f"#define FMU_NR {layout.size}",
          "/* r[] at instantiation: the scenario's initial state, commands, step (and parameters) */",
          "#define FMU_START { " + ", ".join(_c_real(v) for v in layout.start) + " }",
          "/* work of one call of the generated functions the wrapper calls (at least 1) */"]
    L += [f"#define FMU_SZ_{k.upper()} {v}" for k, v in sz.items()]
    L += [f"#define FMU_XDOT {name}_xdot", f"#define FMU_CONDITION {name}_condition",
          f"#define FMU_ENERGY {name}_energy", f"#define FMU_GIMBAL {name}_gimbal_frame",
          f"#define FMU_MRP_SWITCH {name}_mrp_switch",
          f"#define FMU_RK4_RUN {name}_{RUNNER}", f"#define FMU_CONTROL {1 if closed else 0}"]
    if closed:
        from vscmg.model.control_table import Sampling, Schedule

        ctrl = scenario.control
        L += [f"#define FMU_FSW_CHAIN {name}_fsw_chain_target",
              f"#define FMU_CONTROL_STEPS_PER_FSW {ctrl.steps_per_fsw}",
              f"#define FMU_CONTROL_FSW_FIRST {1 if ctrl.schedule is Schedule.FSW_FIRST else 0}",
              f"#define FMU_CONTROL_SYNCHRONOUS {1 if ctrl.sampling is Sampling.SYNCHRONOUS else 0}",
              f"#define FMU_CONTROL_FSW_DT_CLOCK {_c_real(ctrl.fsw_period)}"]
    L += ["", "#endif", ""]
    return "\n".join(L)


def fmu_flags(cc: str) -> list[str]:
    """Flags of the FMU's binary: portable (no -march), symbols hidden but the fmi2 functions'. -std=c99
    keeps -ffp-contract=off, so the step's operations round as the simulator's do."""
    flags = ["-std=c99", "-O2", *WARNINGS, "-fPIC", "-fvisibility=hidden"]
    if accepts(cc, "-fno-semantic-interposition"):
        flags.append("-fno-semantic-interposition")
    return flags


def _sources(model: Model, scenario: Scenario, name: str) -> tuple[dict[str, str], Layout, str]:
    """Every file of sources/ (name -> text), the variable layout and the GUID."""
    extra = ()
    if scenario.control is not None:
        from .control import target_chain_generated

        extra = (target_chain_generated(model, scenario, name),)
    files = render(model, Options(name=name, jacobians=False), scenario, extra)
    work = work_sizes(files[f"{name}.h"])
    layout = variable_layout(model, scenario)
    h = hashlib.sha256()
    for k in sorted(files):
        h.update(k.encode())
        h.update(files[k].encode())
    h.update(repr((FMU_FORMAT, layout.offsets, layout.start.tolist())).encode())
    d = h.hexdigest()
    guid = f"{{{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}}}"
    src = {f"{name}.c": files[f"{name}.c"], f"{name}.h": files[f"{name}.h"],
           BINDING: binding_header(model, scenario, name, guid, layout, work),
           WRAPPER: (C_DIR / WRAPPER).read_text()}
    for f in FMI2_HEADERS:
        src[f] = (C_DIR / "fmi2" / f).read_text()
    return src, layout, guid


BINDING_PREFIX = "FMU"
"""Prefix of the macros of vscmg_fmu_model.h (FMU_NX, FMU_VR_X...)."""
FIXED_FILES = (WRAPPER, BINDING, *FMI2_HEADERS)
"""The FMU's sources/ files that are the same for every model (beside the generated NAME.c, NAME.h)."""


def check_fmu_name(name: str) -> None:
    """The model identifier of an FMU (prefix of its C symbols, NAME.so, sources/NAME.[ch]): a name
    :func:`vscmg.codegen.functions.check_name` takes, whose NAME.c or NAME.h is not one of the wrapper's
    own files (compared without case: FMUs are unzipped on case-insensitive file systems too) and not
    ``fmu`` (the generated header's NAME_NX... would be the binding's macros). Every other name's
    symbols and macros differ from the wrapper's identifiers (tests/test_fmu_input.py). Raises
    ValueError, one line."""
    check_name(name)
    if name.lower() == BINDING_PREFIX.lower():
        raise ValueError(f"name {name!r} would make the model header's {name.upper()}_NX, {name.upper()}_NU... "
                         f"macros the FMU's binding ({BINDING}: {BINDING_PREFIX}_NX...)")
    for f in FIXED_FILES:
        stem = f.rsplit(".", 1)[0]
        if name.lower() == stem.lower():
            raise ValueError(f"name {name!r} would write sources/{name}.c and .h beside the FMU's own {f}")


def check_fmu_path(path, key: str = "out") -> Path:
    """The output path of an FMU, refused before any work (:class:`InputError`, one line, naming ``key``)
    when it cannot be used: not ending in .fmu, a folder, inside a path that is not a folder, in a
    folder that does not exist or cannot be written (:func:`vscmg.model.files.check_writable`)."""
    p = Path(path)
    if p.suffix.lower() != ".fmu" or p.name.lower() == ".fmu":
        raise InputError(str(p), key, "an FMU's file name ends in .fmu")
    check_writable(p, key)
    return p


def check_fmu_args(scenario, out, name, param_mode, model) -> ParamMode:
    """build_fmu's arguments checked before any work: a TypeError naming a wrong kind, a ValueError (one
    line) a value that cannot be used. Returns the parameter mode as a ParamMode."""
    if not isinstance(scenario, Scenario):
        raise wrong_type("build_fmu", "scenario", "a Scenario", scenario, loader="load_scenario(path)")
    if not isinstance(out, (str, os.PathLike)):
        raise wrong_type("build_fmu", "out", "a file name (str or os.PathLike)", out)
    if not isinstance(name, str):
        raise wrong_type("build_fmu", "name", "a str (a C identifier)", name)
    check_fmu_name(name)
    mode = member("build_fmu", "param_mode", ParamMode, param_mode, "param_mode")
    if scenario.control is not None and mode is not ParamMode.BAKED:
        raise ValueError("a closed-loop scenario ([control]) is generated with --params baked only "
                         "(its laws' frames and gains are constants)")
    if model is not None:
        if not isinstance(model, Model):
            raise wrong_type("build_fmu", "model", "a Model (vscmg.model.build.build_model) or None", model)
        if (model.shape != scenario.spacecraft.shape or model.param_mode is not mode
                or not np.array_equal(model.p, pack(scenario.spacecraft))):
            raise ValueError(f"build_fmu: model is not the {mode.value} model of the scenario's spacecraft "
                             f"(build it with build_model(scenario.spacecraft, {mode.value!r}))")
    return mode


ZIP_DATE = (2020, 1, 1, 0, 0, 0)
"""Every member's date in the zip: the same model gives the same bytes (a reproducible FMU)."""


def _member(name: str, mode: int = 0o644) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
    info.external_attr = mode << 16
    info.compress_type = zipfile.ZIP_DEFLATED
    return info


class FmuWriteError(OSError):
    """The FMU could not be written (its message is one line naming the file); nothing was left."""


@dataclass(frozen=True)
class Fmu:
    """A written FMU: its path, the model's name and GUID, its variables and where its binary was built."""

    path: Path
    name: str
    guid: str
    variables: tuple[Variable, ...]
    closed_loop: bool
    cache_entry: Path
    reused: bool  # the binary came from the cache


def build_fmu(scenario: Scenario, out, name: str = "vscmg", param_mode: ParamMode | str = ParamMode.BAKED,
              cache_dir=None, model: Model | None = None) -> Fmu:
    """Write the FMU of ``scenario`` to ``out`` (``.fmu``; written to a temporary file and moved into
    place: nothing half-written). ``name``: the model identifier, prefix of every C symbol
    (:func:`check_fmu_name`). ``param_mode``: ``vector`` exposes the spacecraft's parameters as
    variables settable before initialisation; ``baked`` (default) keeps them constants in the code.
    ``model``: the scenario's model when already built (else built here). Before any work, raises
    TypeError for a wrong kind of argument and ValueError (:class:`InputError` for the path) for a
    value that cannot be used; :class:`FmuWriteError` when the file cannot be written (a full disk)."""
    mode = check_fmu_args(scenario, out, name, param_mode, model)
    path = check_fmu_path(out)
    model = model if model is not None else build_model(scenario.spacecraft, mode)
    src, layout, guid = _sources(model, scenario, name)
    xml = model_description(model, scenario, name, guid, layout, sorted(f for f in src if f.endswith(".c")))
    cc = require_compiler()
    flags = fmu_flags(cc)
    lib = f"{name}.so"
    record = {"kind": "fmu", "name": name, "format": FMU_FORMAT, "flags": flags, "cc": cc,
              "cc_version": compiler_version(cc), "vscmg": vscmg.__version__,
              "sources": hashlib.sha256("".join(f"{k}\0{src[k]}\0" for k in sorted(src)).encode()).hexdigest()}

    def make(folder: Path) -> dict:
        for f, text in src.items():
            (folder / f).write_text(text)
        objs = []
        for c_file in sorted(f for f in src if f.endswith(".c")):
            obj = c_file[:-2] + ".o"
            run_compiler([cc, *flags, "-I.", "-c", c_file, "-o", obj], folder)
            objs.append(obj)
        run_compiler([cc, "-shared", "-o", lib, *objs, "-lm"], folder)
        return {**record, "artefacts": [lib]}

    entry = cached(cache_root(cache_dir) / "fmu", name, key_of(record), make)
    binary = entry.path(lib).read_bytes()
    def write(tmp: str) -> None:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr(_member("modelDescription.xml"), xml)
            z.writestr(_member(f"binaries/{PLATFORM}/{lib}", 0o755), binary)
            for f in sorted(src):
                z.writestr(_member(f"sources/{f}"), src[f])

    try:
        atomic_write(path, write)
    except OSError as exc:  # a full disk, a folder made read-only since the check: nothing is left
        raise FmuWriteError(exc.errno, f"{path}: cannot be written ({exc.strerror or exc}); nothing written") from None
    return Fmu(path, name, guid, layout.variables, scenario.control is not None, entry.directory, entry.reused)


__all__ = ["Fmu", "FmuWriteError", "build_fmu", "check_fmu_name", "check_fmu_path", "model_description",
           "variable_layout"]
