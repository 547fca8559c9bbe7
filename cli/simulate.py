"""``vscmg simulate SCENARIO.toml``: run a scenario and print, save or plot the result."""

from __future__ import annotations

import sys

from vscmg.cli.args import print_final_state, print_json, print_outputs, whole_number


def register(sub) -> None:
    ap = sub.add_parser("simulate",
                        description="Integrate a scenario file (its keys: docs/scenarios.md) with fixed-step RK4.")
    ap.add_argument("scenario", help="scenario TOML file")
    ap.add_argument("--json", action="store_true", help="print the final state and energy/momentum as JSON")
    ap.add_argument("--out", metavar="FILE", help="write the trajectory (.csv or .npz)")
    ap.add_argument("--plot", metavar="FILE.png",
                    help="plot attitude, rates, gimbals, wheels and the energy and momentum figures")
    ap.add_argument("--log-every", type=whole_number(1, 10**15), default=1, metavar="K",
                    help="log every K-th step (default 1; more than the steps logs the start and the end)")
    ap.add_argument("--backend", choices=["auto", "compiled", "casadi"], default="auto",
                    help="compiled C (default when a compiler is found) or the CasADi VM")
    ap.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    ap.set_defaults(func=run)


PLOT_POINTS = 20000
"""Samples kept for --plot (evenly spaced over the run, the first and last always): memory stays bounded."""


def run(args) -> int:
    from vscmg.model.scenario import load_scenario
    from vscmg.model.validate import one_line
    from vscmg.sim import NonFiniteState, simulate
    from vscmg.sim.conserved import drift_scales, not_conserved

    scenario = load_scenario(args.scenario)
    log_every = min(args.log_every, max(scenario.integrator.steps, 1))
    if scenario.mpc is not None:
        from vscmg.mpc.cli import run_scenario

        return run_scenario(args, scenario, log_every, _notice(args))
    _check_before_the_run(args, scenario, log_every)
    try:
        res = simulate(scenario, args.backend, log_every=log_every, progress=False if args.no_progress else None,
                       out=args.out, keep=PLOT_POINTS if args.plot else 2, notice=_notice(args))
    except NonFiniteState as exc:
        print(f"vscmg simulate: error: {one_line(scenario.source)}: {one_line(exc)}; nothing written", file=sys.stderr)
        return 1
    changes = not_conserved(scenario.spacecraft, controlled=scenario.control is not None)
    scales = drift_scales(scenario.spacecraft, res) if args.plot or not args.json else None
    if args.plot:
        _plot(args.plot, scenario, res, changes, scales)
    summary = res.summary()
    if args.json:
        summary["conserved"] = {k: why is None for k, why in changes.items()}
        print_json(summary)
        return 0
    _print_summary(scenario, res, summary, changes, scales)
    print_outputs(args)
    return 0


def _check_before_the_run(args, scenario, log_every: int) -> None:
    """Every output and budget refused before any work (one line, exit 2)."""
    from vscmg.model.energy import N_ENERGY
    from vscmg.model.files import check_output_path, check_plot
    from vscmg.model.layout import Layout
    from vscmg.sim.budget import check_closed_loop, check_trajectory_file

    if args.out:
        check_output_path(args.out)
        check_trajectory_file(scenario, log_every, args.out)
    if args.plot:  # at most PLOT_POINTS samples of every state entry and energy component
        samples = min(PLOT_POINTS, scenario.integrator.steps // log_every + 2)
        check_plot(args.plot, samples * (Layout(scenario.spacecraft.shape).nx + N_ENERGY))
    if scenario.control is not None:
        check_closed_loop(scenario)


def _plot(path: str, scenario, res, changes: dict, scales: dict) -> None:
    if scenario.control is not None:
        from vscmg.sim.plot_control import plot_closed_loop

        plot_closed_loop(res, path, f"{scenario.name}: closed loop, {res.steps} RK4 steps of {res.dt:g} s, "
                                    f"FSW every {scenario.control.fsw_dt:g} s", not_conserved=changes, scales=scales)
    else:
        from vscmg.sim.plot import plot_simulation

        plot_simulation(res, path, f"{scenario.name}: {res.steps} RK4 steps of {res.dt:g} s",
                        not_conserved=changes, scales=scales)


def _print_summary(scenario, res, summary: dict, changes: dict, scales: dict) -> None:
    """The text summary: the run, the final state, each figure's drift or change against its scale,
    and the closed loop's figures."""
    from vscmg.model.energy import SCALE_MEANING
    from vscmg.sim.conserved import drift

    print(f"{scenario.source}: {res.steps} steps of {res.dt:g} s on {res.backend.label} in {res.wall_s:.3f} s "
          f"({1e6 * res.wall_s / max(res.steps, 1):.2f} us/step)")
    print_final_state(summary)
    for k, e in res.energy.items():
        why = changes.get(k)
        of = f"of {scales[k]:.4g} ({SCALE_MEANING[k]})"
        if why is None:
            print(f"  {k:<19} conserved: drift {drift(e, scales[k])[-1]:.3e} {of}")
        else:
            print(f"  {k:<19} change {drift(e, scales[k])[-1]:.3e} {of}; not conserved: {why}")
    if scenario.control is not None:
        print(f"  closed loop: {summary['fsw_steps']} FSW calls every {scenario.control.fsw_dt:g} s "
              f"({scenario.control.schedule.value})")
        print("  sigma_BR    = " + ", ".join(f"{v:.15g}" for v in summary["sigma_BR"]))
        err = summary["attitude_error_deg"]
        print(f"  attitude error {err['final']:.6g} deg (peak {err['peak']:.6g} deg); peak commanded torques "
              f"gimbal {summary['peak_gimbal_torque']:.6g} N m, wheel {summary['peak_wheel_torque']:.6g} N m; "
              f"peak gimbal rate {summary['peak_gammaDot']:.6g} rad/s")


def _notice(args):
    """Where a cold compile is announced: stderr, when a person watches it (the progress bar's rule)."""
    if args.no_progress or not sys.stderr.isatty():
        return None
    return lambda message: print(f"vscmg simulate: {message}", file=sys.stderr, flush=True)
