"""``vscmg simulate SCENARIO.toml``: run a scenario and print, save or plot the result."""

from __future__ import annotations

import sys
import threading
from contextlib import contextmanager

from vscmg.cli.args import print_json, whole_number

BACKEND_NAMES = {"compiled": "compiled C", "casadi": "the CasADi VM"}
COMPILE_NOTICE_AFTER = 0.5  # [s] a cache hit loads in milliseconds: only a real compile lasts this long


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


@contextmanager
def compile_notice(enabled: bool):
    """Say so on stderr when preparing the model takes longer than a cache hit does (a cold compile)."""
    if not enabled:
        yield
        return
    timer = threading.Timer(COMPILE_NOTICE_AFTER, lambda: print(
        "vscmg simulate: compiling the model to C (a few seconds, once: later runs load it from the cache)",
        file=sys.stderr, flush=True))
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


def run(args) -> int:
    from vscmg.model.scenario import load_scenario
    from vscmg.sim import Backend, NonFiniteState, prepare_model, simulate
    from vscmg.sim.budget import check_closed_loop, check_trajectory_file
    from vscmg.sim.conserved import not_conserved
    from vscmg.model.files import check_output_path
    from vscmg.model.validate import one_line
    from vscmg.sim.plot import relative_drift

    scenario = load_scenario(args.scenario)
    log_every = min(args.log_every, max(scenario.integrator.steps, 1))
    if args.out:
        check_output_path(args.out)
        check_trajectory_file(scenario, log_every, args.out)
    if args.plot:
        check_output_path(args.plot, "--plot", (".png", ".pdf", ".svg"))
    if scenario.control is not None:
        check_closed_loop(scenario)
    model, backend = None, Backend(args.backend)
    if scenario.control is None:  # (a closed loop compiles its own library, with the FSW laws)
        with compile_notice(sys.stderr.isatty() and not args.no_progress and args.backend != "casadi"):
            model, backend = prepare_model(scenario, backend)
    try:
        res = simulate(scenario, backend, log_every=log_every, progress=False if args.no_progress else None,
                       model=model, out=args.out, keep=PLOT_POINTS if args.plot else 2)
    except NonFiniteState as exc:
        print(f"vscmg simulate: error: {one_line(scenario.source)}: {one_line(exc)}; nothing written", file=sys.stderr)
        return 1
    changes = not_conserved(scenario.spacecraft, controlled=scenario.control is not None)
    if args.plot and scenario.control is not None:
        from vscmg.sim.plot_control import plot_closed_loop

        plot_closed_loop(res, args.plot, f"{scenario.name}: closed loop, {res.steps} RK4 steps of {res.dt:g} s, "
                                         f"FSW every {scenario.control.fsw_dt:g} s")
    elif args.plot:
        from vscmg.sim.plot import plot_simulation

        plot_simulation(res, args.plot, f"{scenario.name}: {res.steps} RK4 steps of {res.dt:g} s",
                        not_conserved=changes)
    summary = res.summary()
    if args.json:
        summary["conserved"] = {k: why is None for k, why in changes.items()}
        print_json(summary)
        return 0
    where = BACKEND_NAMES.get(res.backend, res.backend)
    print(f"{scenario.source}: {res.steps} steps of {res.dt:g} s on {where} in {res.wall_s:.3f} s "
          f"({1e6 * res.wall_s / max(res.steps, 1):.2f} us/step)")
    for k in ("r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B", "gamma", "gammaDot", "Omega"):
        print(f"  {k:<11} = " + ", ".join(f"{v:.15g}" for v in summary[k]))
    for k, e in res.energy.items():
        why = changes.get(k)
        if why is None:
            print(f"  {k:<19} conserved: relative drift {relative_drift(e)[-1]:.3e}")
        else:
            print(f"  {k:<19} relative change {relative_drift(e)[-1]:.3e} (not conserved: {why})")
    if scenario.control is not None:
        print(f"  closed loop: {summary['fsw_steps']} FSW calls every {scenario.control.fsw_dt:g} s "
              f"({scenario.control.schedule.value})")
        print("  sigma_BR    = " + ", ".join(f"{v:.15g}" for v in summary["sigma_BR"]))
        err = summary["attitude_error_deg"]
        print(f"  attitude error {err['final']:.6g} deg (peak {err['peak']:.6g} deg); peak commanded torques "
              f"gimbal {summary['peak_gimbal_torque']:.6g} N m, wheel {summary['peak_wheel_torque']:.6g} N m; "
              f"peak gimbal rate {summary['peak_gammaDot']:.6g} rad/s")
    if args.out:
        print(f"  trajectory: {args.out}")
    if args.plot:
        print(f"  plot: {args.plot}")
    return 0
