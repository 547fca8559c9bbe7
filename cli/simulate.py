"""``vscmg simulate SCENARIO.toml``: run a scenario and print, save or plot the result."""

from __future__ import annotations

import json
import math
import sys



def register(sub) -> None:
    ap = sub.add_parser("simulate", help="integrate a scenario file with fixed-step RK4",
                        description="Integrate a scenario file (REFERENCE.md schema) with fixed-step RK4.")
    ap.add_argument("scenario", help="scenario TOML file")
    ap.add_argument("--json", action="store_true", help="print the final state and energy/momentum as JSON")
    ap.add_argument("--out", metavar="FILE", help="write the trajectory (.csv or .npz)")
    ap.add_argument("--plot", metavar="FILE.png", help="plot attitude, rates, gimbals, wheels and drift")
    ap.add_argument("--log-every", type=int, default=1, metavar="K", help="log every K-th step (default 1)")
    ap.add_argument("--backend", choices=["auto", "compiled", "casadi"], default="auto",
                    help="compiled C (default when a compiler is found) or the CasADi VM")
    ap.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    ap.set_defaults(func=run)


PLOT_POINTS = 20000
"""Samples kept for --plot (evenly spaced over the run, the first and last always): memory stays bounded."""


def _json_safe(v):
    """NaN and inf have no JSON spelling: null (the run stops on a non-finite state, so only a
    non-finite energy figure of a finite state can get here)."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, list):
        return [_json_safe(a) for a in v]
    if isinstance(v, dict):
        return {k: _json_safe(a) for k, a in v.items()}
    return v


def run(args) -> int:
    from vscmg.model.scenario import InputError, load_scenario
    from vscmg.sim import Backend, NonFiniteState, simulate
    from vscmg.sim.output import check_output_path
    from vscmg.sim.plot import relative_drift

    scenario = load_scenario(args.scenario)
    if args.log_every < 1:
        raise InputError(args.scenario, "--log-every", f"must be >= 1, got {args.log_every}")
    if args.out:
        check_output_path(args.out)
    if args.plot:
        check_output_path(args.plot, "--plot", (".png", ".pdf", ".svg"))
    try:
        res = simulate(scenario, Backend(args.backend), log_every=args.log_every,
                       progress=False if args.no_progress else None, out=args.out,
                       keep=PLOT_POINTS if args.plot else 2)
    except NonFiniteState as exc:
        print(f"vscmg simulate: error: {scenario.source}: {exc}; nothing written", file=sys.stderr)
        return 1
    if args.plot and scenario.control is not None:
        from vscmg.sim.plot_control import plot_closed_loop

        plot_closed_loop(res, args.plot, f"{scenario.name}: closed loop, {res.steps} RK4 steps of {res.dt:g} s, "
                                         f"FSW every {scenario.control.fsw_dt:g} s")
    elif args.plot:
        from vscmg.sim.plot import plot_simulation

        plot_simulation(res, args.plot, f"{scenario.name}: {res.steps} RK4 steps of {res.dt:g} s")
    summary = res.summary()
    if args.json:
        json.dump(_json_safe(summary), sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
        return 0
    print(f"{scenario.source}: {res.steps} steps of {res.dt:g} s on {res.backend} in {res.wall_s:.3f} s "
          f"({1e6 * res.wall_s / max(res.steps, 1):.2f} us/step)")
    for k in ("r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B", "gamma", "gammaDot", "Omega"):
        print(f"  {k:<11} = " + ", ".join(f"{v:.15g}" for v in summary[k]))
    for k, e in res.energy.items():
        print(f"  {k:<19} relative drift {relative_drift(e)[-1]:.3e}")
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
