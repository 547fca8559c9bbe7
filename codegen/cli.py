"""``vscmg codegen SCENARIO.toml -o DIR [--name NAME] [--float] [--params baked|vector]`` and
``vscmg codegen SCENARIO.toml --fmu OUT.fmu [--name NAME] [--params baked|vector]``."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

from vscmg.model.build import build_model
from vscmg.model.files import check_free_space, disk_errors
from vscmg.model.params import ParamMode
from vscmg.model.scenario import load_scenario
from vscmg.model.validate import InputError, one_line

from .functions import check_name, state_groups
from .target import TARGETS, TargetUnavailable

SOURCE = "vscmg codegen"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "codegen",
        description="Write <NAME>.c, <NAME>.h, <NAME>_manifest.json, the C API (vscmg_api.[ch]) and the "
                    "examples' header (vscmg_example_util.h) for the spacecraft of SCENARIO.toml. <NAME>.h "
                    "also holds the scenario's initial state, commands and step, for the example program "
                    "(docs/embedding.md). A scenario with an [mpc] table also gets its onboard MPC: <NAME>_mpc.c, "
                    "<NAME>_mpc.h and the MPC's C API vscmg_api_mpc.[ch] (docs/mpc.md, \"Flight C\"). With --fmu, an FMI 2.0 FMU (Model Exchange and Co-Simulation; "
                    "Co-Simulation with the FSW chain inside for a [control] scenario) of the same C "
                    "(docs/fmu.md); -o and --fmu may be given together.")
    p.add_argument("scenario", metavar="SCENARIO.toml")
    p.add_argument("-o", "--output", metavar="DIR", help="folder to write (created if needed)")
    p.add_argument("--fmu", metavar="OUT.fmu",
                   help="write an FMI 2.0 FMU: states, derivatives, the commanded torques as inputs (the "
                        "target attitude for a [control] scenario), energy, momentum, gimbal frame and "
                        "manipulability as outputs; the binary for this host (linux64) and the sources. "
                        "--params vector makes the spacecraft's parameters variables, settable before "
                        "initialisation")
    p.add_argument("--force", action="store_true",
                   help="write into DIR even if it holds files that are not an earlier vscmg codegen output")
    p.add_argument("--name", default="vscmg", help="prefix of every C symbol and file (default: vscmg)")
    p.add_argument("--float", dest="float_", action="store_true", help="single precision (default: double)")
    p.add_argument("--params", choices=[m.value for m in ParamMode], default=ParamMode.BAKED.value,
                   help="baked: the spacecraft's numbers are constants in the code (default); "
                        "vector: they are the input p of every function")
    p.add_argument("--no-jacobians", dest="jacobians", action="store_false",
                   help="leave out <NAME>_xdot_jac (faster to compile)")
    p.add_argument("--functions", metavar="LIST",
                   help="comma-separated quantities to generate (e.g. rk4_step,xdot_jac); what the C API "
                        "needs (rk4_increment, energy) always comes too. Default: all")
    p.add_argument("--avoid-stack", action="store_true",
                   help="keep the generated functions' locals in the work array w instead of the stack")
    p.add_argument("--measure", action="store_true",
                   help="compile once (-O2) and add .text sizes and the stack of one step to the manifest")
    p.add_argument("--target", choices=sorted(TARGETS),
                   help="also cross-compile the code with the C API for this core and measure it there "
                        "(ARM cores in an emulator; needs the 'embedded' extra): flash, stack of one step, "
                        "instructions per RK4 step, the scenario's final state against the host's; for an [mpc] "
                        "scenario also the MPC's instructions per call, stack, flash and memory. "
                        "cortex-m4f implies --float (its FPU is single precision)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from . import generate, measure

    try:
        check_name(args.name)
    except ValueError as exc:
        raise InputError(SOURCE, "--name", str(exc)) from None
    if args.output is None and args.fmu is None:
        raise InputError(SOURCE, "-o", "give -o DIR (the C sources), --fmu OUT.fmu, or both")
    if args.fmu is not None:
        from .fmu import check_fmu_name, check_fmu_path

        try:
            check_fmu_name(args.name)
        except ValueError as exc:
            raise InputError(SOURCE, "--name", str(exc)) from None
        if args.float_:
            raise InputError(SOURCE, "--float", "an FMU is double precision (FMI 2.0's fmi2Real): leave out --float")
        if args.output is None:
            only_o = [k for k, v in (("--functions", args.functions), ("--measure", args.measure),
                                     ("--target", args.target), ("--avoid-stack", args.avoid_stack),
                                     ("--no-jacobians", not args.jacobians), ("--force", args.force)) if v]
            if only_o:
                raise InputError(SOURCE, only_o[0], "applies to the -o output only (give -o DIR too)")
        check_fmu_path(args.fmu, "--fmu")
    if args.output is None:
        return _fmu_only(args)
    out = Path(args.output)
    check_output_folder(out, args.force)
    only = [q.strip() for q in args.functions.split(",") if q.strip()] if args.functions else None
    target = TARGETS[args.target] if args.target else None
    float_ = args.float_ or (target is not None and target.precision == "float")
    if target is not None and target.emulated:
        from .target import available

        if not available():
            raise InputError(SOURCE, "--target", "the ARM targets need ziglang and unicorn: "
                             "pip install 'vscmg[embedded]'")
    scenario = load_scenario(args.scenario)
    _check_params(args, scenario)
    model = build_model(scenario.spacecraft, ParamMode(args.params))
    mpc = None
    if scenario.mpc is not None:
        from vscmg.mpc.plan import GroundPlanFailed

        notice = ((lambda m: print(f"vscmg codegen: {m}", file=sys.stderr, flush=True)) if sys.stderr.isatty()
                  else None)
        try:  # before anything is written: a ground plan's file checked, its slew solved
            mpc = mpc_code(scenario, model, args.name, notice=notice)
        except GroundPlanFailed as exc:
            print(f"vscmg codegen: error: {one_line(exc)}; nothing written", file=sys.stderr)
            return 1
    with staged_output(out) as stage:
        try:
            manifest = generate(model, stage, args.name, float_, jacobians=args.jacobians,
                                avoid_stack=args.avoid_stack, functions=only, scenario=scenario,
                                check_space=lambda need: check_free_space(
                                    stage, need, SOURCE, "-o", f"{out}: the generated code"), mpc=mpc)
        except InputError:
            raise
        except ValueError as exc:  # an unknown function name
            raise InputError(SOURCE, "--functions", str(exc)) from None
        if args.measure:
            manifest["measured"] = measure(stage, args.name)
        if target is not None:
            manifest["target"] = _measure_target(model, scenario, stage, args, target, float_, only)
            if mpc is not None and target.emulated:
                manifest["target"]["mpc"] = _measure_mpc_target(mpc, stage, args, target)
        if args.measure or target is not None:
            (stage / f"{args.name}_manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    step = next(f for f in manifest["functions"] if f["quantity"] == "rk4_increment")
    print(f"{out}: {', '.join(manifest['files'])} ({len(manifest['functions'])} functions; "
          f"{step['name']}: {step['instructions']} instructions)")
    if mpc is not None:
        print(mpc_summary(manifest["mpc"], args.name))
    if target is not None:
        print(target_summary(manifest["target"]))
        if "mpc" in manifest["target"]:
            print(mpc_target_summary(manifest["target"]["mpc"]))
    if args.fmu is not None:
        return _write_fmu(args, scenario, model)
    return 0


def _fmu_only(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    _check_params(args, scenario)
    return _write_fmu(args, scenario, build_model(scenario.spacecraft, ParamMode(args.params)))


def _check_params(args, scenario) -> None:
    if scenario.mpc is not None:
        if args.fmu is not None:
            raise InputError(args.scenario, "--fmu", "an FMU cannot carry the [mpc] controller (its step is not "
                             "part of the FMU's C): give -o DIR for the MPC's C, or a scenario without [mpc]")
        if ParamMode(args.params) is not ParamMode.BAKED:
            raise InputError(args.scenario, "--params", "an MPC scenario ([mpc]) is generated with --params baked "
                             "only (its prediction model's numbers are constants)")
    if scenario.control is not None and ParamMode(args.params) is not ParamMode.BAKED:
        raise InputError(args.scenario, "--params", "a closed-loop scenario ([control]) is generated with "
                         "--params baked only (its laws' frames and gains are constants)")


def _write_fmu(args, scenario, model) -> int:
    from .fmu import FmuWriteError, build_fmu

    try:
        fmu = build_fmu(scenario, args.fmu, args.name, args.params, model=model)
    except FmuWriteError as exc:
        print(f"vscmg codegen: error: {one_line(exc.strerror)}", file=sys.stderr)
        return 1
    kinds = "Co-Simulation, the FSW chain inside" if fmu.closed_loop else "Model Exchange and Co-Simulation"
    counts = {}
    for v in fmu.variables:
        counts[v.causality] = counts.get(v.causality, 0) + 1
    print(f"{fmu.path}: FMI 2.0 FMU ({kinds}), model {fmu.name}, binaries/linux64/{fmu.name}.so and sources/; "
          f"{len(fmu.variables)} variables ({', '.join(f'{n} {k}' for k, n in sorted(counts.items()))})")
    return 0


@contextlib.contextmanager
def staged_output(out: Path) -> Iterator[Path]:
    """A temporary folder to write a whole output into: inside ``out`` when it exists, else in its
    nearest existing parent (the same file system, so the files move by rename). When the block ends
    normally, each file replaces its namesake in ``out`` (created if needed); on any failure (an
    error, SIGINT, SIGTERM) the temporary folder goes and ``out`` stays as it was: nothing
    half-written."""
    base = out if out.is_dir() else next((up for up in out.parents if up.is_dir()), Path("."))
    stage = Path(tempfile.mkdtemp(dir=base, prefix=".vscmg-codegen-"))
    try:
        with disk_errors(out):  # a disk that fills: one line, the staging folder goes
            yield stage
            out.mkdir(parents=True, exist_ok=True)
            for f in sorted(stage.iterdir()):
                dest = out / f.name
                if dest.is_dir() and not dest.is_symlink():
                    shutil.rmtree(dest)
                os.replace(f, dest)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def earlier_output(folder: Path) -> bool:
    """Whether ``folder`` holds the manifest of an earlier ``vscmg codegen`` run."""
    for m in folder.glob("*_manifest.json"):
        try:
            data = json.loads(m.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and "vscmg_version" in data and "functions" in data:
            return True
    return False


def check_output_folder(out: Path, force: bool) -> None:
    """Refuse -o before any work: a file, a path through a file, a folder that cannot be written, or a
    folder of someone else's files (unless --force)."""
    if out.exists() and not out.is_dir():
        raise InputError(SOURCE, "-o", f"{out} exists and is not a folder")
    for up in out.parents:
        if up.exists():
            if not up.is_dir():
                raise InputError(SOURCE, "-o", f"{out}: {up} is a file, not a folder")
            break
    if out.is_dir():
        if any(out.iterdir()) and not force and not earlier_output(out):
            raise InputError(SOURCE, "-o", f"{out} is not empty and holds no earlier vscmg codegen output "
                                           "(its manifest): choose an empty folder, or --force to write there")
        probe_dir = out
    else:
        probe_dir = next((up for up in out.parents if up.exists()), Path("."))
    try:
        fd, probe = tempfile.mkstemp(dir=probe_dir, prefix=".vscmg-probe-")
    except OSError as exc:
        raise InputError(SOURCE, "-o", f"cannot write in {probe_dir} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def _measure_target(model, scenario, out: Path, args, target, float_: bool, only) -> dict:
    from . import generate
    from .target import measure_target

    groups = dict(state_groups(model.layout))
    if target.emulated:
        print(f"vscmg codegen: cross-compiling for {target.name} with ziglang and running it in unicorn (the "
              "first build for a core also builds its musl: a few minutes, once)", file=sys.stderr)
    with tempfile.TemporaryDirectory(prefix="vscmg-double-") as ref:
        if float_:  # the same model in double, for the float build's comparison
            generate(model, ref, args.name, False, jacobians=False, functions=only, scenario=scenario)
        try:
            return measure_target(out, args.name, target, groups, scenario.integrator.steps,
                                  reference_dir=Path(ref) if float_ else None)
        except TargetUnavailable as exc:
            raise InputError(SOURCE, "--target", str(exc)) from None


def target_summary(m: dict) -> str:
    """The console lines of a target measurement."""
    fb = m["flash_bytes"]
    lines = [f"target {m['target']} ({m['part']}), {m['precision']}:",
             f"  flash (.text + .rodata): model {fb['model']} B, API {fb['api']} B"
             + (f", linked image with libm {fb['image']} B" if fb.get("image") else "")]
    if "instructions_per_step" in m:
        lines.append(f"  one RK4 step (vscmg_api_step): {m['instructions_per_step']} instructions (mean of steps "
                     f"{', '.join(map(str, m['instructions_sampled_at_steps']))}; max {m['instructions_per_step_max']}), "
                     f"about {m['us_per_step_at_clock']:.0f} us at {m['clock_mhz']:g} MHz; stack {m['stack_step_bytes']} B")
        lines.append(f"  soft-float double calls per step: {m['soft_double_calls_per_step']:.1f}, of which from the "
                     f"generated code and the API {m['soft_double_calls_per_step_from_own_code']:.1f}"
                     + (f" (callers: {', '.join(f'{k.rsplit(chr(46), 1)[-1]} {v}' for k, v in m['soft_double_callers'].items())})"
                        if m["soft_double_callers"] else ""))
    diff = m["rel_diff_vs_host"]
    lines.append(f"  final state after {m['steps']} steps against the host's {m['precision']} build: "
                 + ", ".join(f"{k} {v:.1e}" for k, v in diff.items()))
    if "rel_diff_vs_host_double" in m:
        lines.append("  against the host's double build: "
                     + ", ".join(f"{k} {v:.1e}" for k, v in m["rel_diff_vs_host_double"].items()))
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------------
# The onboard MPC of an [mpc] scenario: built by vscmg.mpc, generated by codegen (codegen/mpc.py)

def mpc_code(scenario, model, name: str, backend=None, notice=None):
    """The :class:`~vscmg.codegen.mpc.MpcCode` of the scenario's ``[mpc]`` table for the generated unit
    ``name``: the MPC's step and warm-up (``vscmg.mpc.nlp.MpcFunctions``, named ``<name>_mpc_*``),
    where its prediction state sits in ``model``'s state (group by group: the prediction model is the
    balanced one, the model may carry more, e.g. the wheel angles of jitter modes) and the first plan
    when ``warm_start`` makes it on the ground (``vscmg.mpc.plan.first_plan``: a file read and checked,
    or the ground slew solved, on ``backend``: the default resolved as ``vscmg simulate`` resolves it),
    the plan ``vscmg simulate`` starts from."""
    from vscmg.model.layout import STATE_GROUPS
    from vscmg.model.mpc_table import WarmStart
    from vscmg.mpc.nlp import MpcFunctions
    from vscmg.mpc.plan import first_plan

    from .backend import Backend, resolve_backend
    from .mpc import MpcCode, MpcPlan

    cfg = scenario.mpc
    mf = MpcFunctions(scenario.spacecraft, cfg, name=f"{name}_mpc")
    pred, lay = mf.layout, model.layout
    index = []
    for i in mf.states:
        group = next(g for g in STATE_GROUPS if getattr(pred, g).start <= i < getattr(pred, g).stop)
        index.append(getattr(lay, group).start + i - getattr(pred, group).start)
    target = ", ".join(f"{v:.6g}" for v in cfg.sigma_RN)
    what = ("the minimum-torque slew to sigma_RN = [" + target + f"] at t = {cfg.end_time:g} s, re-solved from the "
            "sampled state, then a hold" if cfg.form.value == "shrinking" else
            "tracking of sigma_RN = [" + target + "] with a terminal cost")
    summary = (f"{cfg.form.value.capitalize()}-horizon MPC of {scenario.source}: {what}; real-time SQP "
               f"({cfg.sqp_iterations} iteration(s) per call, {cfg.qp_iterations} interior-point QP iterations, "
               f"Riccati), {cfg.steps_per_interval} RK4 step(s) per interval.")
    bounds = tuple((k, float(getattr(cfg, k))) for k in ("u_g_max", "u_s_max", "gammaDot_max", "Omega_min",
                                                         "Omega_max"))
    if cfg.manipulability_min is not None:
        bounds += (("manipulability_min", float(cfg.manipulability_min)),)
    slew = cfg.warm_start is WarmStart.SLEW  # only the ground slew runs on a backend
    ground = first_plan(scenario, mf, resolve_backend(backend or Backend.AUTO, "vscmg codegen") if slew
                        else Backend.CASADI, notice)
    plan = None if ground is None else MpcPlan(ground.X, ground.U, ground.Y, Path(ground.source).name, ground.cost)
    return MpcCode(mf.step(), mf.warm_up(), tuple(index), tuple((g, tuple(p)) for g, p in mf.slices.items()),
                   cfg.period, cfg.steps_per_period, cfg.form.value, summary, bounds, tuple(cfg.sigma_RN), plan)


def mpc_summary(entry: dict, name: str) -> str:
    """The console line of the MPC's unit."""
    s, w = entry["sizes"], entry["work"]
    line = (f"  MPC ({entry['form']}): {name}_mpc.c, {name}_mpc.h, vscmg_api_mpc.[ch]; {s['N']} intervals, "
            f"{s['nx']} states, {s['nu']} torques; work of a call: {w['sz_w']} reals, plan {entry['mem']} reals")
    if "plan" in entry:
        p = entry["plan"]
        line += (f"\n  first plan from the ground ({p['from']}, torque cost {p['cost']:.6g} N^2 m^2 s): "
                 f"{', '.join(p['arrays'])}; start from it with {name.upper()}_MPC_INIT_GROUND_PLAN(&mem)")
    return line


def _measure_mpc_target(code, out: Path, args, target) -> dict:
    from .target import measure_mpc_target

    print(f"vscmg codegen: measuring the MPC on {target.name} (its C cross-compiled, the closed loop emulated, "
          "the instructions of its calls counted: minutes for a large MPC)", file=sys.stderr)
    try:
        return measure_mpc_target(out, args.name, target, code.step, code.warm_up, plan=code.plan)
    except TargetUnavailable as exc:
        raise InputError(SOURCE, "--target", str(exc)) from None


def mpc_target_summary(m: dict) -> str:
    """The console lines of an MPC's target measurement."""
    fb, ram, d = m["flash_bytes"], m["ram_bytes"], m["rel_diff_vs_casadi"]
    calls = m["calls"]
    return "\n".join([
        f"  MPC on {m['target']} ({m['precision']}): flash {fb['mpc']} B (+ API {fb['api']} B); static memory "
        f"{ram['total']} B (plan {ram['plan']} B, work {ram['work']} B)",
        f"  MPC call (vscmg_api_mpc_step): {m['instructions_per_call']} instructions per call (mean of calls "
        f"2..{len(calls)}; max {m['instructions_per_call_max']}), about {m['ms_per_call_at_clock']:.1f} ms at "
        f"{m['clock_mhz']:g} MHz; first call {m['instructions_first_call']} ({m['ms_first_call_at_clock']:.1f} ms); "
        f"stack {m['stack_call_bytes']} B",
        f"  first plan: {FIRST_PLAN_TEXT[m['first_plan']]}; status of the calls {[c['status'] for c in calls]}",
        f"  against CasADi's VM from the same states: u {d['u']:.1e}, plan {d['plan']:.1e}, first plan "
        f"{d['first_plan']:.1e} (relative to the largest entry)"])


FIRST_PLAN_TEXT = {"ground": "the ground plan the generated C carries ([mpc] warm_start)",
                   "warm-up": "the warm-up"}
