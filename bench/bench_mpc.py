"""The onboard MPC against what users fly today, side by side in one run (docs/mpc.md).

    python bench/bench_mpc.py [--no-acados] [--no-optimum] [--no-reference] [--no-exact]
                              [--no-seed3 | --only-seed3] [--json OUT.json]

1. The reference slew (60 deg about b1, 4-VSCMG pyramid), three ways: our MPC (shrinking horizon to the
   slew's 20 s end, examples/mpc/pyramid_slew60_shrinking.toml), Basilisk's FSW chain
   (examples/control/pyramid_slew60.toml) and vscmg slew's open-loop optimum flown with the servo
   (vscmg.ocp.replay). Then the same with the plant in ``jitter_fully_coupled`` mode (the MPC still
   predicting with the balanced model) and an initial error of 1 deg and 1e-3 rad/s. The imbalance is the
   seed's Table 3 (U_s = 4.8e-6 kg m, U_d = 1.54e-6 kg m^2): the example scenarios' 1e4 times larger
   values drive the free gimbals at tens of rad/s at wheel speed, beyond any gimbal controller.
2. The receding-horizon NMPC of 40 intervals of 0.25 s (3 RK4 steps each) against acados (SQP-RTI,
   HPIPM, Gauss-Newton; bench/acados_peer.py, in a virtual environment of its own): CPU per call, and
   the closed loop on the same plant (the model at dt = 0.01 s, sampled as the peer's loop samples it:
   the whole state at the sample, ``sampling = "synchronous"``). Each with the Gauss-Newton Hessian and
   with the exact one (ours: ``hessian = "exact"``, the stage Hessians projected onto the positive
   definite matrices; acados: EXACT with its PROJECT regularisation). The exact Hessian is also flown on
   the reference slew's shrinking horizon.
3. The second closed-loop case of examples/control/, seed3_slew30 (the seed's 3 VSCMGs, 30 deg about
   (1,1,1)/sqrt(3), 120 s): our MPC shrinking to a 30 s end (examples/mpc/seed3_slew30_shrinking.toml:
   from its warm-up; with ``warm_start = "slew"``, from vscmg slew's optimum of the same problem solved
   before the flight; and from a vscmg slew file of the best optimum known, that of the search without
   the relaxed screens) and receding
   (examples/mpc/seed3_slew30_receding.toml), Basilisk's FSW chain (examples/control/seed3_slew30.toml)
   and the optimum of examples/problems/seed3_slew30.toml flown with the servo.

Every figure comes from the flown trajectory: the torque integral (sum of u_g^2 + u_s^2 over time), the
time after which the attitude error stays below 0.01 deg, the smallest manipulability det(A A^T), the
peak gimbal rate and the largest bound excess (relative to the bound). CPU times are
time.process_time, the MPC's own compiled step (generated C, -O2), one call at a time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

SETTLE_DEG = 0.01
TABLE3 = {"U_s": 4.8e-6, "U_d": 1.54e-6}
"""[kg m], [kg m^2] the seed's Table 3 imbalance (the jitter runs)."""


def _scenario(path: Path, **integrator):
    from vscmg.model.scenario import load_scenario

    sc = load_scenario(path)
    if integrator:
        integ = dataclasses.replace(sc.integrator, **integrator)
        if sc.mpc is not None:
            m = round(sc.mpc.period / integ.dt)
            sc = dataclasses.replace(sc, mpc=dataclasses.replace(sc.mpc, steps_per_period=m))
        if sc.control is not None:
            m = round(sc.control.fsw_dt / integ.dt)
            sc = dataclasses.replace(sc, control=dataclasses.replace(sc.control, steps_per_fsw=m))
        sc = dataclasses.replace(sc, integrator=integ)
    return sc


def _perturbed(sc, coupled: bool, error: bool):
    """The scenario's plant in jitter_fully_coupled mode with Table 3's imbalance, and/or started 1 deg
    (about b2) and 1e-3 rad/s (about b3) off."""
    from vscmg.model.params import Mode

    sp = sc.spacecraft
    if coupled:
        sp = sp.with_devices(mode=Mode.JITTER_FULLY_COUPLED, **TABLE3)
    if error:
        hub = dataclasses.replace(sp.hub, sigma_BNInit=(0.0, math.tan(math.radians(1.0) / 4), 0.0),
                                  omega_BN_BInit=(0.0, 0.0, 1e-3))
        sp = dataclasses.replace(sp, hub=hub)
    return dataclasses.replace(sc, spacecraft=sp)


def _exact(sc):
    """``sc`` with its MPC on the exact Hessian."""
    from vscmg.model.mpc_table import Hessian

    return dataclasses.replace(sc, mpc=dataclasses.replace(sc.mpc, hessian=Hessian.EXACT))


def _acados_row(acados_peer, res: dict) -> dict:
    s = acados_peer.summary(res)
    rti = 1e3 * (np.asarray(res["cpu_prep"]) + np.asarray(res["cpu_feedback"]))
    return {"torque_integral": s["torque_integral"], "settled_s": s["settle_s"], "manipulability_min": s["manipulability"],
            "peak_gammaDot": s["peak_gammaDot"], "bound_excess": s["bound_excess"], "cpu_ms_median": s["median_ms"],
            "cpu_ms_max": float(rti.max()), "fallbacks": s["qp_failures"]}


def _settled(t: np.ndarray, err_deg: np.ndarray) -> float | None:
    above = np.nonzero(err_deg > SETTLE_DEG)[0]
    if above.size == 0:
        return 0.0
    return None if above[-1] == err_deg.size - 1 else float(t[above[-1] + 1])


def ours(sc) -> dict:
    """The MPC of ``sc`` flown on compiled C (its first plan as its ``warm_start`` says)."""
    from vscmg.mpc.loop import MpcLoop

    t0 = time.process_time()
    loop = MpcLoop(sc, compiled=True)
    res = loop.run()
    s = res.summary()
    return {"torque_integral": s["torque_integral"], "settled_s": s["settled_s"],
            "manipulability_min": s["manipulability_min"], "peak_gammaDot": s["peak_gammaDot"],
            "bound_excess": max(s["bound_excess"].values()), "cpu_ms_median": s["mpc"]["cpu_ms_median"],
            "cpu_ms_max": s["mpc"]["cpu_ms_max"], "fallbacks": s["mpc"]["fallback"],
            "cpu_ms_first": 1e3 * float(res.mpc["cpu_s"][0]),
            "cpu_ms_max_after_first": 1e3 * float(np.max(res.mpc["cpu_s"][1:], initial=0.0)),
            "qp_iterations_median": s["mpc"]["qp_iterations_median"], "qp_iterations_max": s["mpc"]["qp_iterations_max"],
            "first_plan": s["mpc"]["first_plan"], "run_cpu_s": time.process_time() - t0}


def chain(sc, bounds) -> dict:
    """Basilisk's FSW chain (our implementation, checked against Basilisk in the tests) on the model."""
    from vscmg.control.laws import sub_mrp
    from vscmg.ocp.problem import manipulability_along
    from vscmg.sim import simulate
    from vscmg.sim.closed_loop import attitude_error_deg
    import casadi as cs

    res = simulate(sc, "compiled", progress=False)
    lay = res.layout
    s = cs.SX.sym("s", 3)
    f = cs.Function("e", [s], [sub_mrp(s, cs.DM(sc.control.sigma_RN))]).map(res.x.shape[0])
    err = attitude_error_deg(np.array(f(res.x[:, lay.sigma_BN].T), dtype=float).T)
    u = res.fsw["u"]
    held = np.diff(np.r_[res.fsw_t, sc.integrator.duration])
    n = lay.n
    gd = float(np.abs(res.x[:, lay.gammaDot]).max())
    from vscmg.mpc.nlp import prediction_spacecraft

    excess = max(gd / bounds.gammaDot_max - 1, np.abs(u[:, :n]).max() / bounds.u_g_max - 1,
                 np.abs(u[:, n:]).max() / bounds.u_s_max - 1, 0.0)
    return {"torque_integral": float(np.sum(held * np.sum(u ** 2, axis=1))), "settled_s": _settled(res.t, err),
            "manipulability_min": float(manipulability_along(res.x, prediction_spacecraft(sc.spacecraft)).min()),
            "peak_gammaDot": gd, "bound_excess": float(excess)}


def optimum(problem_path: Path, coupled: bool = False):
    """vscmg slew's default optimum (the global search): (problem, solution, search CPU [s])."""
    from vscmg.ocp import load_problem
    from vscmg.ocp.search import global_search
    from vscmg.ocp.method import MultipleShooting

    problem = load_problem(problem_path)
    if coupled:
        problem = dataclasses.replace(problem, spacecraft=problem.spacecraft.with_devices(**TABLE3))
    t0 = time.process_time()
    sol = global_search(MultipleShooting(), problem, progress=False)
    return problem, sol, time.process_time() - t0


def optimum_flown(problem_path: Path | None, coupled: bool, found=None) -> dict:
    """vscmg slew's default optimum (the global search; ``found``: optimum()'s result), flown with the
    servo over the slew's duration."""
    from vscmg.ocp import replay

    problem, sol, cpu = found or optimum(problem_path, coupled)
    rep = replay(problem, sol, coupled=coupled)
    err = np.degrees(rep.attitude_errors())
    return {"torque_integral": float(np.sum(rep.dt * np.sum(rep.u ** 2, axis=1))), "settled_s": _settled(rep.t, err),
            "manipulability_min": float(rep.manipulability().min()),
            "peak_gammaDot": float(np.abs(rep.series("gammaDot")).max()),
            "bound_excess": rep.largest_bound_excess()[1], "objective": sol.objective, "search_cpu_s": cpu}


def warm_started(sc, value: str):
    """``sc`` with ``[mpc] warm_start = value`` (a word, or a path: a vscmg slew --out file)."""
    from vscmg.model.mpc_table import WarmStart

    kind = WarmStart(value) if value in ("warm-up", "slew") else WarmStart.FILE
    return dataclasses.replace(sc, mpc=dataclasses.replace(sc.mpc, warm_start=kind,
                                                           warm_start_file=value if kind is WarmStart.FILE else None))


def seed3(a) -> dict:
    """The seed's 3-VSCMG spacecraft, 30 deg about (1,1,1)/sqrt(3) (examples/control/seed3_slew30.toml):
    the MPC (shrinking to 30 s, and receding) against the chain and the optimum, all on 120 s but the
    optimum's replay (its 30 s)."""
    mpc = ROOT / "examples" / "mpc"
    shr = _scenario(mpc / "seed3_slew30_shrinking.toml")
    rows = {"MPC, shrinking horizon (to 30 s)": ours(shr)}
    if not a.no_optimum:
        import tempfile

        from vscmg.ocp import MultipleShooting, load_problem
        from vscmg.ocp.output import write_solution
        from vscmg.ocp.search import SearchSettings, global_search

        problem_path = ROOT / "examples" / "problems" / "seed3_slew30.toml"
        found = optimum(problem_path)
        rows['MPC, shrinking horizon, warm_start = "slew"'] = ours(warm_started(shr, "slew"))
        # a worse plan: the search without its second, path-bounded screen (SearchSettings.path_screen)
        worse = global_search(MultipleShooting(), load_problem(problem_path), SearchSettings(path_screen=False),
                              progress=False)
        with tempfile.TemporaryDirectory() as tmp:
            write_solution(found[1], f"{tmp}/found.npz")
            rows[f"MPC, shrinking horizon, warm_start = a file of the same {found[1].objective:.4f} optimum"] = \
                ours(warm_started(shr, f"{tmp}/found.npz"))
            write_solution(worse, f"{tmp}/worse.npz")
            rows[f"MPC, shrinking horizon, warm_start = a file of {worse.objective:.4f} (path_screen = false)"] = \
                ours(warm_started(shr, f"{tmp}/worse.npz"))
    rows["MPC, receding horizon (10 s ahead)"] = ours(_scenario(mpc / "seed3_slew30_receding.toml"))
    rows["Basilisk's FSW chain"] = chain(_scenario(ROOT / "examples" / "control" / "seed3_slew30.toml"), shr.mpc)
    if not a.no_optimum:
        rows["vscmg slew optimum + servo (30 s)"] = optimum_flown(None, False, found)
    print(f"\nseed3_slew30, 30 deg about (1,1,1)/sqrt(3), 3 VSCMGs, plant at dt = 0.001 s, 120 s:\n{HEAD}")
    for name, r in rows.items():
        print(_row(name, r))
    return rows


def _row(name: str, r: dict) -> str:
    st = "never" if r["settled_s"] is None else f"{r['settled_s']:.2f}"
    cpu = f"{r['cpu_ms_median']:.1f} / {r['cpu_ms_max']:.0f}" if "cpu_ms_median" in r else "-"
    if "cpu_ms_first" in r:  # ours: the largest call after the first, and the first (the warm-up's)
        cpu = f"{r['cpu_ms_median']:.1f} / {r['cpu_ms_max_after_first']:.1f} (first {r['cpu_ms_first']:.0f})"
    return (f"| {name} | {r['torque_integral']:.4g} | {st} | {r['manipulability_min']:.2g} | "
            f"{r['peak_gammaDot']:.4f} | {100 * r['bound_excess']:.2f} % | {cpu} |")


HEAD = ("| controller | torque integral [N^2 m^2 s] | below 0.01 deg from [s] | smallest det(A A^T) | "
        "peak gimbal rate [rad/s] | largest bound excess | CPU per MPC call median / max [ms] |\n"
        "| --- | --- | --- | --- | --- | --- | --- |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-acados", action="store_true", help="leave the peer out")
    ap.add_argument("--no-optimum", action="store_true", help="leave the open-loop optimum out (its search: ~1 min)")
    ap.add_argument("--no-reference", action="store_true", help="only the receding-horizon comparison")
    ap.add_argument("--no-seed3", action="store_true", help="leave the seed3_slew30 comparison out")
    ap.add_argument("--no-exact", action="store_true", help="leave the exact-Hessian MPCs out (each compiles for "
                    "about 5 minutes)")
    ap.add_argument("--only-seed3", action="store_true", help="only the seed3_slew30 comparison (about 20 minutes "
                    "with its two compiles)")
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args(argv)
    out: dict = {}
    if a.only_seed3:
        out["seed3_slew30"] = seed3(a)
        if a.json:
            Path(a.json).write_text(json.dumps(out, indent=1))
        return 0
    shr = _scenario(ROOT / "examples" / "mpc" / "pyramid_slew60_shrinking.toml")
    ctl = _scenario(ROOT / "examples" / "control" / "pyramid_slew60.toml")  # 60 s: the chain settles late
    problem = ROOT / "examples" / "problems" / "slew_pyramid.toml"
    cases = () if a.no_reference else (("balanced plant", False, False),
                                       ("fully coupled plant, 1 deg and 1e-3 rad/s initial error", True, True))
    for label, coupled, error in cases:
        rows = {"MPC, shrinking horizon": ours(_perturbed(shr, coupled, error))}
        if not a.no_exact:
            rows["MPC, shrinking, exact Hessian"] = ours(_exact(_perturbed(shr, coupled, error)))
        rows["Basilisk's FSW chain"] = chain(_perturbed(ctl, coupled, error), shr.mpc)
        if not a.no_optimum:
            rows["vscmg slew optimum + servo"] = optimum_flown(problem, coupled)
        out[label] = rows
        print(f"\nReference slew, 60 deg about b1 (the MPC's end time 20 s), {label}:\n{HEAD}")
        for name, r in rows.items():
            print(_row(name, r))
    rec = _scenario(ROOT / "examples" / "mpc" / "pyramid_slew60_receding.toml", dt=0.01)
    # as the peer's loop: the MPC sees the plant's state at the sample (no stale device sample)
    from vscmg.model.control_table import Sampling

    rec = dataclasses.replace(rec, mpc=dataclasses.replace(rec.mpc, sampling=Sampling.SYNCHRONOUS))
    pairs = [("vscmg MPC (Riccati IPM, generated C)", "acados SQP-RTI + HPIPM", False)]
    if not a.no_exact:
        pairs.append(("vscmg MPC, exact Hessian", "acados SQP-RTI + HPIPM, exact Hessian", True))
    rows = {}
    for name, peer, exact in pairs:
        rows[name] = ours(_exact(rec) if exact else rec)
        if not a.no_acados:
            import acados_peer

            res = acados_peer.run_acados(acados_peer.reference_spec(exact_hessian=exact))
            if "unavailable" in res:
                print(f"\nacados: {res['unavailable']}")
            else:
                rows[peer] = _acados_row(acados_peer, res)
    out["receding"] = rows
    print(f"\nReceding horizon, 40 intervals of 0.25 s (3 RK4 steps), plant at dt = 0.01 s, 60 s:\n{HEAD}")
    for name, r in rows.items():
        print(_row(name, r))
    for name, peer, _ in pairs:
        if peer in rows:
            print(f"CPU per call, {name} / {peer}: {rows[name]['cpu_ms_median'] / rows[peer]['cpu_ms_median']:.2f}")
    if not a.no_seed3:
        out["seed3_slew30"] = seed3(a)
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
