"""``vscmg slew PROBLEM.toml``: solve a minimum-torque slew, replay it through the servo, report.

Exit status: 0 solved; 1 IPOPT found no solution (one line on stderr saying why, no traceback);
2 bad input (the problem file, an option or an output path; one line naming the file and the key).
"""

from __future__ import annotations

import contextlib
import math
import sys
import time

import numpy as np

from vscmg.cli.args import print_json, print_outputs, whole_number

from .solution import SINGULAR_THRESHOLD

DEFAULT_STARTS = None
"""Starts of ``vscmg slew`` unless told (``--starts`` or slew.starts): None, the global search of
:mod:`vscmg.ocp.search` (many starts screened on a coarse grid, the best few refined; docs/slew.md)."""

FAILURE_HINTS = {
    "Infeasible_Problem_Detected": "no slew meets every limit: the limits are probably too tight for the "
                                   "duration; try a longer duration or wider limits",
    "Restoration_Failed": "IPOPT could not get back to a feasible point: the limits may be too tight for the "
                          "duration",
    "Maximum_Iterations_Exceeded": "IPOPT did not converge within its iteration limit",
}


def register(sub) -> None:
    ap = sub.add_parser("slew",
                        description="Solve the minimum-gimbal-torque rest-to-rest slew of a slew problem file "
                                    "(spacecraft tables plus [slew]) and fly it through the servo replay.")
    ap.add_argument("problem", help="slew problem TOML file (examples/problems/slew_pyramid.toml)")
    ap.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    ap.add_argument("--out", metavar="FILE", help="write the trajectory (.csv: the nodes; .npz: nodes and replay)")
    ap.add_argument("--plot", metavar="FILE.png", help="plot the slew (attitude error, rates, gimbals, wheels, "
                                                       "torques with bounds, manipulability)")
    ap.add_argument("--verbose", action="store_true", help="show IPOPT's own log instead of the progress line")
    ap.add_argument("--backend", choices=["auto", "compiled", "casadi"], default="auto",
                    help="compiled C (default when a compiler is found) or the CasADi VM")
    ap.add_argument("--opt", default="-O2",
                    help="C optimisation flags of the compiled backend, e.g. --opt=-O1 (default -O2)")
    ap.add_argument("--no-replay", action="store_true", help="skip the servo replay")
    ap.add_argument("--coupled", action="store_true",
                    help="also replay on the fully coupled model (wheel imbalance as internal forces)")
    ap.add_argument("--open-loop", action="store_true", help="replay the feedforward alone (no servo)")
    ap.add_argument("--substeps", type=whole_number(1, 10**9), default=20, metavar="K",
                    help="replay steps per control interval (default 20)")
    ap.add_argument("--gimbal-bandwidth", type=float, default=10.0, metavar="W",
                    help="gimbal servo natural frequency [rad/s] (default 10)")
    ap.add_argument("--gimbal-damping", type=float, default=1.0, metavar="Z",
                    help="gimbal servo damping ratio (default 1)")
    ap.add_argument("--wheel-bandwidth", type=float, default=5.0, metavar="W",
                    help="wheel-speed loop bandwidth [rad/s] (default 5)")
    ap.add_argument("--starts", type=int, default=None, metavar="K",
                    help="plain multi-start: solve from the first K guesses on the full grid and keep the best "
                         "(default: the problem's slew.starts, else the global search, which screens many starts "
                         "on a coarse grid and refines the best; 1 = the documented guess alone)")
    ap.add_argument("--quick", action="store_true",
                    help="the global search's first part only: screened with the bounds at the nodes, polished "
                         "with them along the path, not searched again with them along the path (about half the "
                         "CPU; it can miss the best optimum: docs/slew.md)")
    ap.add_argument("--solver", default=None, metavar="NAME",
                    help="NLP solver: ipopt or fatrop (default: the problem's slew.solver, else ipopt)")
    ap.add_argument("--workers", type=int, default=None, metavar="N",
                    help="threads running the starts (default: one per core)")
    ap.add_argument("--singular-threshold", type=float, default=SINGULAR_THRESHOLD, metavar="M",
                    help=f"report the time the gimbal array spends below det(A A^T) = M (default {SINGULAR_THRESHOLD:g})")
    ap.add_argument("--no-progress", action="store_true", help="never show the progress line")
    ap.set_defaults(func=run)


def _check_args(args) -> None:
    from vscmg.model.validate import InputError
    from vscmg.model.files import check_output_path, check_plot

    if args.out:
        check_output_path(args.out)
    if args.plot:
        check_plot(args.plot)
    from vscmg.model import validate

    from .problem import MAX_STARTS, SOLVERS

    if args.starts is not None:  # the same cap as the file's slew.starts (one owner: problem.MAX_STARTS)
        validate.integer(args.problem, "--starts", args.starts, 1, MAX_STARTS)
    if args.workers is not None:
        validate.integer(args.problem, "--workers", args.workers, 1)
    if args.quick and args.starts is not None:
        raise InputError(args.problem, "--quick", "is the global search's; --starts runs a plain multi-start instead")
    if args.solver is not None and args.solver not in SOLVERS:
        raise InputError(args.problem, "--solver", f"unknown solver {args.solver!r}: one of {', '.join(SOLVERS)}")
    t = args.singular_threshold
    if not (math.isfinite(t) and t > 0):
        raise InputError(args.problem, "--singular-threshold", f"must be a finite number > 0, got {t}")
    if args.substeps < 1:
        raise InputError(args.problem, "--substeps", f"must be >= 1, got {args.substeps}")
    _check_opt(args)
    for key in ("gimbal_bandwidth", "gimbal_damping", "wheel_bandwidth"):
        v = getattr(args, key)
        if not (math.isfinite(v) and v >= 0):
            raise InputError(args.problem, "--" + key.replace("_", "-"), f"must be a finite number >= 0, got {v}")


def _check_opt(args) -> None:
    """Every --opt flag must be one the C compiler takes (probed once each on an empty file)."""
    from vscmg.codegen.build import accepts, find_compiler, makes_library
    from vscmg.model.validate import InputError

    if args.backend == "casadi":
        return
    cc = find_compiler()
    if cc is None:
        return  # the backend falls back to the CasADi VM (or says there is no compiler)
    flags = args.opt.split()
    if not flags:
        raise InputError(args.problem, "--opt", "is empty (e.g. --opt=-O2)")
    for flag in flags:
        if not flag.startswith("-") or not accepts(cc, flag):
            raise InputError(args.problem, "--opt", f"the C compiler ({cc}) does not take {flag!r} "
                                                    "(e.g. --opt=-O1, --opt=-O3)")
    if not makes_library(cc, args.opt):
        raise InputError(args.problem, "--opt", f"{args.opt!r} makes no shared library with {cc} (it stops "
                                                "before linking, or links something else): give optimisation "
                                                "flags, e.g. --opt=-O1, --opt=-O3")


RK4_STABLE = 2.5  # |lambda| dt below RK4's stability limit (2.78 on the real axis, 2.83 on the imaginary)


def _check_servo_step(args, problem) -> None:
    """The servo's fastest pole on the replay's step must lie inside RK4's stability region: a bandwidth
    of 1e300 rad/s would fly the slew to NaN. (The fully coupled replay's step is only shorter.)"""
    from vscmg.model.validate import InputError

    shortest = problem.duration_min if problem.free_duration and problem.duration_min else problem.duration
    dt = shortest / problem.intervals / args.substeps
    w, z, ww = args.gimbal_bandwidth, args.gimbal_damping, args.wheel_bandwidth
    gimbal = w * (z + math.sqrt(z * z - 1.0)) if z > 1.0 else w  # fastest root of s^2 + 2 z w s + w^2
    for key, pole, hint in (("--gimbal-bandwidth", gimbal, "--gimbal-bandwidth or --gimbal-damping"),
                            ("--wheel-bandwidth", ww, "--wheel-bandwidth")):
        if pole * dt > RK4_STABLE:
            raise InputError(args.problem, key, f"the servo's pole at {pole:.3g} rad/s is unstable on the replay's "
                                                f"RK4 step of {dt:.3g} s (it needs {RK4_STABLE / dt:.3g} rad/s at "
                                                f"most): lower {hint}, or more --substeps")


def _diverged(flown) -> str | None:
    """Why a replay is not a result (a non-finite state), or None."""
    for r in flown:
        bad = ~np.isfinite(r.x).all(axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            model = "fully coupled" if r.coupled else "balanced"
            return f"the replay on the {model} model diverged: its state is not finite at t = {r.t[k]:.6g} s"
    return None


def run(args) -> int:
    from vscmg.sim.budget import check_replay

    from .problem import load_problem

    t_start = time.perf_counter()
    problem = load_problem(args.problem)
    _check_args(args)
    if args.solver is not None:
        problem = problem.replace(solver=args.solver)  # validated again: fatrop's limits are checked
    if not args.no_replay:
        check_replay(problem.source, problem.spacecraft.shape, problem.intervals, args.substeps,
                     replays=2 if args.coupled else 1)
        if not args.open_loop:
            _check_servo_step(args, problem)
    sol = _solve(args, problem)
    parts = {"solve": time.perf_counter() - t_start}
    if _failed(args, problem, sol):
        return 1
    t0 = time.perf_counter()
    flown, fine, why = _fly(args, sol)
    if why is not None:
        print(f"vscmg slew: error: {problem.source}: {why}; nothing written", file=sys.stderr)
        return 1
    summary = {"problem": problem.source, **sol.summary(args.singular_threshold, fine), "rk4_check": fine.rk4}
    if flown:
        summary["replay"] = flown[0].summary()
        if args.coupled:
            summary["replay_coupled"] = flown[1].summary()
    parts["replay"] = time.perf_counter() - t0
    for warning in (sol.singularity_warning(args.singular_threshold, fine), _rk4_warning(sol, fine.rk4)):
        if warning:
            print(f"vscmg slew: warning: {warning}", file=sys.stderr)
    if args.out:
        from .output import write_solution

        t0 = time.perf_counter()
        write_solution(sol, args.out, flown[0] if flown else None)
        parts["output"] = time.perf_counter() - t0
    if args.plot:
        from .plot import plot_slew

        t0 = time.perf_counter()
        plot_slew(sol, args.plot, flown[0] if flown else None, threshold=args.singular_threshold, fine=fine)
        parts["plot"] = time.perf_counter() - t0
    parts["total"] = time.perf_counter() - t_start
    summary["time_parts"] = parts
    if args.json:
        print_json(summary)
        return 0
    _print_summary(problem, sol, flown, args, fine, parts)
    return 0


def _solve(args, problem):
    """The slew's solution: one start, a multi-start, or the global search (``--starts``)."""
    from vscmg.codegen import Backend

    from .method import MultipleShooting

    def notice(message: str) -> None:
        print(f"vscmg slew: {message}", file=sys.stderr, flush=True)

    show = sys.stderr.isatty() and not args.no_progress  # a compile notice on a terminal only
    method = MultipleShooting(Backend(args.backend), opt=args.opt, notice=notice if show else None)
    progress = False if args.no_progress else None
    starts = args.starts or problem.starts or DEFAULT_STARTS
    if args.verbose and starts != 1:  # IPOPT's log of parallel starts would interleave
        print("vscmg slew: --verbose shows IPOPT's log of one start: solving from the documented guess only "
              "(--starts 1)", file=sys.stderr)
        starts = 1
    if args.verbose and args.json:  # IPOPT's log goes to stderr: stdout is the JSON object
        with contextlib.redirect_stdout(sys.stderr):
            return method.solve(problem, progress=progress, verbose=True, starts=1)
    if starts is None:
        from .search import SearchSettings, global_search

        return global_search(method, problem, SearchSettings(path_screen=not args.quick), workers=args.workers,
                             progress=progress)
    return method.solve(problem, progress=progress, verbose=args.verbose, starts=starts, workers=args.workers)


def _failed(args, problem, sol) -> bool:
    """Whether the solve found no usable optimum (a diagnosis, or IPOPT without a solution): the
    message said, and the summary printed with ``--json``."""
    if sol.diagnosis:
        print(f"vscmg slew: {problem.source}: {sol.diagnosis}", file=sys.stderr)
        if args.json:
            print_json({"problem": problem.source, **sol.summary(args.singular_threshold)})
        return True
    if not sol.success:
        summary = {"problem": problem.source, **sol.summary(args.singular_threshold)}
        kind, worst = sol.max_violation()
        hint = FAILURE_HINTS.get(sol.status, "IPOPT stopped without a solution")
        print(f"vscmg slew: {problem.source}: no solution: {hint} (IPOPT status {sol.status} after "
              f"{sol.iterations} iterations; largest constraint violation {worst:.3g}, {kind})", file=sys.stderr)
        if args.json:
            print_json(summary)
        return True
    return False


RK4_WORDS = {"sigma_BN": "attitude", "omega_BN_B": "body rates", "gamma": "gimbal angles",
             "gammaDot": "gimbal rates", "Omega": "wheel speeds"}


def _rk4_warning(sol, check: dict) -> str | None:
    """One line when the plan's RK4 steps are too coarse for its motion (vscmg.ocp.replay.rk4_error)."""
    from .replay import RK4_WARN

    if not check["warn"]:
        return None
    step = sol.problem.interval / sol.problem.steps_per_interval
    return (f"the plan's RK4 steps ({step:.3g} s) are too coarse for this slew: integrated on {check['dt']:.3g} s "
            f"steps an interval ends {100 * check['value']:.2g} % of the range of the {RK4_WORDS[check['largest']]} "
            f"from the next node (the check warns above {100 * RK4_WARN:g} %), and the plan's figures and its flight "
            f"part ways; raise slew.steps_per_interval or slew.intervals (docs/slew.md)")


def _fly(args, sol):
    """(the replays flown, the fine-step trajectory the reports see, why a replay diverged or None)."""
    from .replay import ServoGains, fine_plan, replay

    if args.no_replay:
        return [], fine_plan(sol.problem, sol, args.substeps), None  # the reports still see between the nodes
    gains = ServoGains(args.gimbal_bandwidth, args.gimbal_damping, args.wheel_bandwidth)
    flown = [replay(sol.problem, sol, gains, args.substeps, servo=not args.open_loop)]
    if args.coupled:
        flown.append(replay(sol.problem, sol, gains, args.substeps, servo=not args.open_loop, coupled=True))
    return flown, flown[0], _diverged(flown)


def _print_search(s, free: bool = False) -> None:
    """The global search's lines: what it screened and refined, why it stopped, the optima it found
    (``free``: with their durations and torque costs)."""
    grid = "at fixed durations on coarse grids" if free else f"on {s.screen_intervals} intervals"
    nodes = " with the bounds at the nodes" if s.relaxed else ""
    polished = f", {s.polished} polished with the bounds along the path" if s.relaxed else ""
    second = s.path_search
    cpu = f"; {s.cpu_s:.1f} s CPU" if second is None else ""
    print(f"  search                        {s.screened} starts screened {grid}{nodes} "
          f"({s.screen_failed} not solved), {s.refined} refined on {s.intervals}{polished}{cpu}")
    print(f"  stopped                       {s.stop}")
    if second is not None:
        print(f"  then                          {second.screened} starts screened on {second.screen_intervals} "
              f"intervals with the bounds along the path ({second.screen_failed} not solved), {second.refined} "
              f"refined on {second.intervals}; {s.cpu_s:.1f} s CPU in all")
        print(f"  stopped                       {second.stop}")

    def line(o) -> str:
        more = f" and {o.count - 1} more" if o.count > 1 else ""
        value = f"T = {o.duration:.7g} s, torque cost {o.torque_cost:.7g}" if free else f"{o.objective:.10g}"
        return f"{value} reached {o.count}x (first: {o.starts[0]}{more})"

    rows = (("optima (full grid)", s.optima, None),) + ((("optima (bounds at nodes)", s.relaxed_optima, None),)
                                                         if s.relaxed else ())
    rows += (("optima (screen)" if second is None else "optima (screen, nodes)", s.screen_optima, 6),)
    if second is not None:
        rows += (("optima (screen, path)", second.screen_optima, 3),)
    for label, optima, most in rows:
        for k, o in enumerate(optima[:most]):
            print(f"  {label if k == 0 else '':<30}{line(o)}")
        if most is not None and len(optima) > most:
            print(f"  {'':<30}... {len(optima) - most} more distinct screened optima")


def _print_summary(problem, sol, flown, args, fine, parts) -> None:
    from .attitude import attitude_error

    angle = math.degrees(attitude_error(problem.spacecraft.hub.sigma_BNInit, problem.sigma_BN_final))
    kind, worst = sol.max_violation()
    when = (f"free duration in [{problem.duration_min:g}, {problem.duration_max:g}] s, time weight "
            f"{problem.time_weight:g}" if problem.free_duration else f"in {problem.duration:g} s")
    print(f"{problem.source}: {angle:.2f} deg rest-to-rest slew {when}, {problem.intervals} "
          f"intervals x {problem.steps_per_interval} RK4 steps, {sol.backend}")
    guess = sol.guess if sol.guess.startswith("the ") else f"the {sol.guess}"  # "the best refined slew ..."
    print(f"  status                        {sol.status} ({sol.iterations} iterations, from {guess} guess)")
    print(f"  objective                     {sol.objective:.12g} N^2 m^2 s")
    if sol.free_duration and sol.requested.minimum_time:
        print(f"  minimum time                  {sol.duration:.9g} s (the torque cost as tie-break: "
              f"{sol.torque_cost():.9g} N^2 m^2 s)")
    elif sol.free_duration:
        print(f"  duration                      {sol.duration:.9g} s (torque cost {sol.torque_cost():.9g} N^2 m^2 s)")
    if sol.search is not None:
        _print_search(sol.search, sol.free_duration)
    if sol.starts:
        what = "refined" if sol.search is not None else "starts"
        print(f"  {what:<30}{len(sol.starts)}, {sol.reached_best} reached the best (to 1e-6):")
        for r in sol.starts:
            mark = "*" if r.best else ("=" if r.reached_best else " ")
            print(f"   {mark} {r.name:<50} {r.status:<30} {r.objective:>16.10g} {r.iterations:>5d} it  "
                  f"{r.solve_s:7.2f} s")
    build = max(sol.construction_s - sol.compile_s, 0.0)
    rest = ", ".join(f"{name} {parts[key]:.3f} s" for key, name in (("replay", "flying and checking"),
                                                                     ("output", "writing"), ("plot", "plotting"))
                     if key in parts)
    other = parts["total"] - sol.construction_s - sol.solve_s - sum(parts.get(k, 0.0) for k in ("replay", "output", "plot"))
    print(f"  time                          {parts['total']:.3f} s in all: building the NLP and solver "
          f"{build:.3f} s, compiling {sol.compile_s:.3f} s, solving {sol.solve_s:.3f} s, {rest}, "
          f"loading and the rest {max(other, 0.0):.3f} s")
    print(f"  final attitude error          {sol.final_attitude_error():.3e} rad")
    print(f"  largest constraint violation  {worst:.3e} ({kind})")
    from .replay import RK4_WARN

    rk4 = fine.rk4
    print(f"  RK4 check                     intervals on {rk4['dt']:.3g} s steps end within {rk4['value']:.2e} of the "
          f"range of the {RK4_WORDS[rk4['largest']]} from the next node (warned above {RK4_WARN:g})")
    sing = sol.singularity(args.singular_threshold, fine)
    where = "flown" if flown else "fine-step plan"
    print(f"  smallest manipulability       {sing['manipulability_min']:.3e} det(A A^T) at t = {sing['t_min']:.3g} s "
          f"({where}, every {sol.problem.interval / args.substeps:g} s)")
    label = f"time below {sing['threshold']:g}"
    print(f"  {label:<30}{sing['time_below']:.3g} s of {sol.t[-1]:g} s in {sing['dips']} dips")
    for r in flown:
        model = "fully coupled" if r.coupled else "balanced"
        loop = "servo" if r.servo else "open loop"
        print(f"  replay ({model} model, {loop}, {r.u_ff.shape[0]} steps of {r.dt:g} s):")
        print(f"    final attitude error        {r.final_attitude_error():.3e} rad")
        print(f"    final rate error            {r.final_rate_error():.3e} rad/s (body), "
              f"{r.final_gimbal_rate_error():.3e} rad/s (gimbals)")
        for kind_, s in r.torque_stats().items():
            ratio = s["feedback_peak_ratio"]
            share = f"{100 * ratio:.2f} % of its peak" if ratio is not None else "no feedforward"
            print(f"    {kind_ + ' torque feedback':<28}peak {s['feedback_peak']:.3e}, RMS {s['feedback_rms']:.3e} N m "
                  f"(feedforward peak {s['feedforward_peak']:.3e}, RMS {s['feedforward_rms']:.3e}; {share})")
        k, v = r.largest_bound_excess()
        print(f"    largest bound excess        {100 * v:.2f} % ({k})")
    print_outputs(args)
