"""``vscmg simulate`` of a scenario with an ``[mpc]`` table: the closed loop through the MPC (the
command line's layer: it prints, writes and plots what :func:`vscmg.mpc.loop.simulate_mpc` returns)."""

from __future__ import annotations

import sys


def run_scenario(args, scenario, log_every: int, notice) -> int:
    from vscmg.cli.args import print_json, print_outputs
    from vscmg.model.energy import N_ENERGY
    from vscmg.model.files import check_output_path, check_plot, write_results
    from vscmg.model.layout import Layout
    from vscmg.model.validate import one_line
    from vscmg.sim import NonFiniteState

    from .loop import simulate_mpc
    from .plan import GroundPlanFailed

    calls = scenario.integrator.steps // scenario.mpc.steps_per_period + 2
    if args.out:
        check_output_path(args.out)
    if args.plot:
        check_plot(args.plot, calls * (Layout(scenario.spacecraft.shape).nx + N_ENERGY))
    try:
        res = simulate_mpc(scenario, args.backend, log_every=log_every, notice=notice)
    except NonFiniteState as exc:
        print(f"vscmg simulate: error: {one_line(scenario.source)}: {one_line(exc)}; nothing written", file=sys.stderr)
        return 1
    except GroundPlanFailed as exc:
        print(f"vscmg simulate: error: {one_line(exc)}; nothing written", file=sys.stderr)
        return 1
    if args.out:
        write_results(check_output_path(args.out), res.columns,
                      lambda: {"t": res.t, "x": res.x, "state_names": res.layout.state_names(), **res.energy,
                               **res.extra_arrays()})
    if args.plot:
        from .plot import plot_mpc

        plot_mpc(res, args.plot, scenario)
    summary = res.summary()
    if args.json:
        print_json(summary)
        return 0
    _print_summary(scenario, res, summary)
    print_outputs(args)
    return 0


def _print_summary(scenario, res, s: dict) -> None:
    from vscmg.cli.args import print_final_state

    cfg = scenario.mpc
    print(f"{scenario.source}: {res.steps} steps of {res.dt:g} s, MPC ({cfg.form.value} horizon, {cfg.intervals} "
          f"intervals of {cfg.period:g} s) on {res.backend.label} in {res.wall_s:.3f} s")
    print_final_state(s)
    m = s["mpc"]
    print(f"  MPC calls: {m['calls']} ({m['converged']} converged, {m['iteration cap']} at the QP's iteration cap, "
          f"{m['fallback']} fallbacks); CPU per call median {m['cpu_ms_median']:.3g} ms, max {m['cpu_ms_max']:.3g} ms; "
          f"QP iterations per call median {m['qp_iterations_median']:.3g}, max {m['qp_iterations_max']}")
    fp = m["first_plan"]
    print("  first plan: the warm-up" if fp["cost"] is None else
          f"  first plan: {'the ground slew' if fp['from'] == 'slew' else fp['from']} ({fp['cost']:.6g} N^2 m^2 s)")
    err = s["attitude_error_deg"]
    settled = "never" if s["settled_s"] is None else f"{s['settled_s']:.6g} s"
    print(f"  attitude error {err['final']:.6g} deg (peak {err['peak']:.6g}); below 0.01 deg from {settled}")
    print(f"  torque integral {s['torque_integral']:.6g} N^2 m^2 s; flown: peak gimbal rate "
          f"{s['peak_gammaDot']:.6g} rad/s, wheel speeds [{s['Omega_range'][0]:.6g}, {s['Omega_range'][1]:.6g}] "
          f"rad/s, smallest manipulability {s['manipulability_min']:.3g}")
    worst = max(s["bound_excess"].items(), key=lambda kv: kv[1])
    print(f"  largest bound excess: {100 * worst[1]:.3g} % ({worst[0]})")
