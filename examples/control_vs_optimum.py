"""Basilisk's VSCMG steering chain against the minimum-torque optimum, on the reference slew problem.

    python examples/control_vs_optimum.py [OUT_DIR]

The problem (examples/problems/slew_pyramid.toml): 60 deg about b1, rest to rest, four-device pyramid,
|u_g| <= 20 N m, |u_s| <= 0.5 N m, |gammaDot| <= 1 rad/s, wheels within 1000-6000 rpm. `vscmg slew`'s
optimum takes the fixed 20 s. The chain (mrpFeedback -> vscmgVelocitySteering -> vscmgGimbalRateServo,
examples/control/pyramid_slew60.toml: same spacecraft and target) has no end time: it is flown for 60 s
with the same torque limits applied by the effector (u_g_max, u_s_max), with the case's gains and with
the gains of a loop 1.5 times faster (K x 2.25, P x 1.5), which is as fast as the chain goes: the
steering drives the array into singularity, where the wheel mode takes over. For each: the integral of sum(u_g^2) + weight *
sum(u_s^2) (the optimum's objective; for the chain, the torques the effector applies, held over each
FSW period), the peak commanded torques and gimbal rate, the slowest and fastest wheel, and the time after which the attitude
error stays below 0.01 deg. Prints a table and plots the attitude error, the gimbal torques and the
accumulated objective (OUT_DIR/control_vs_optimum.png).
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from vscmg.control import sub_mrp
from vscmg.model.scenario import load_scenario
from vscmg.ocp import MultipleShooting, load_problem, replay
from vscmg.ocp.search import global_search
from vscmg.sim import simulate

HERE = Path(__file__).resolve().parent
THRESHOLD_DEG = 0.01


def error_deg(sigma_BN: np.ndarray, target) -> np.ndarray:
    import casadi as cs

    f = cs.Function("e", [s := cs.SX.sym("s", 3)], [sub_mrp(s, cs.SX(cs.DM(target)))])
    sig = np.array(f.map(sigma_BN.shape[0])(sigma_BN.T), dtype=float).T
    return np.degrees(4 * np.arctan(np.linalg.norm(sig, axis=1)))


def settle_time(t: np.ndarray, err: np.ndarray) -> float:
    """The first time after which the error stays below the threshold (inf if it never does)."""
    above = np.nonzero(err >= THRESHOLD_DEG)[0]
    if above.size == 0:
        return float(t[0])
    return float(t[above[-1] + 1]) if above[-1] + 1 < t.size else math.inf


def fly_chain(K_scale: float, P_scale: float, problem):
    scn = load_scenario(HERE / "control" / "pyramid_slew60.toml")
    sc = scn.spacecraft.with_devices(u_g_max=problem.u_g_max, u_s_max=problem.u_s_max)
    ctrl = dataclasses.replace(scn.control, K=scn.control.K * K_scale, P=scn.control.P * P_scale)
    res = simulate(dataclasses.replace(scn, spacecraft=sc, control=ctrl), progress=False)
    n = sc.n
    u = res.fsw["u"]
    # each FSW call's command is held over fsw_dt (the last one, at t = 60 s, over nothing)
    hold = np.full(u.shape[0], ctrl.fsw_dt)
    hold[-1] = 0.0
    w = problem.wheel_torque_weight
    # what the effector applies: the commands clipped to the limits (no deadband or friction here)
    ug, us = np.clip(u[:, :n], -problem.u_g_max, problem.u_g_max), np.clip(u[:, n:], -problem.u_s_max, problem.u_s_max)
    rate = (ug ** 2).sum(axis=1) + w * (us ** 2).sum(axis=1)
    J = np.concatenate([[0.0], np.cumsum(rate * hold)])[:-1]
    err = np.degrees(4 * np.arctan(np.linalg.norm(res.fsw["sigma_BR"], axis=1)))
    return {"t": res.fsw_t, "err": err, "u_g": ug, "J_t": J, "J": float(J[-1] + rate[-1] * hold[-1]),
            "delta_min": float(res.fsw["delta"].min()),
            "peak_u_g": float(np.abs(u[:, :n]).max()), "peak_u_s": float(np.abs(u[:, n:]).max()),
            "peak_gammaDot": float(np.abs(res.series("gammaDot")).max()),
            "Omega": (float(res.series("Omega").min()), float(res.series("Omega").max())),
            "settle": settle_time(res.fsw_t, err), "K": ctrl.K, "P": ctrl.P}


def main() -> int:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(".")
    problem = load_problem(HERE / "problems" / "slew_pyramid.toml")
    sol = global_search(MultipleShooting(opt="-O1"), problem, progress=False)  # what `vscmg slew` does by default
    flown = replay(problem, sol)
    n = problem.spacecraft.n
    w = problem.wheel_torque_weight
    err_opt = error_deg(flown.x[:, flown.layout.sigma_BN], sol.sigma_final)
    u = sol.u
    h = np.diff(sol.t)
    J_opt_t = np.concatenate([[0.0], np.cumsum(((u[:, :n] ** 2).sum(1) + w * (u[:, n:] ** 2).sum(1)) * h)])
    opt = {"t": flown.t, "err": err_opt, "J": sol.objective, "peak_u_g": float(np.abs(u[:, :n]).max()),
           "peak_u_s": float(np.abs(u[:, n:]).max()), "peak_gammaDot": float(np.abs(flown.series("gammaDot")).max()),
           "Omega": (float(flown.series("Omega").min()), float(flown.series("Omega").max())),
           "settle": settle_time(flown.t, err_opt)}
    chains = {"chain, the case's gains": fly_chain(1.0, 1.0, problem),
              "chain, gains x2.25 / x1.5": fly_chain(2.25, 1.5, problem)}
    rows = [("optimum (vscmg slew, 20 s)", opt)] + list(chains.items())
    print(f"{'':32s} {'J [N^2 m^2 s]':>14s} {'x optimum':>10s} {'peak u_g':>9s} {'peak u_s':>9s} "
          f"{'peak gDot':>9s} {'Omega min..max [rad/s]':>23s} {'t(<0.01 deg)':>13s}")
    for name, r in rows:
        print(f"{name:32s} {r['J']:14.6g} {r['J'] / opt['J']:10.3g} {r['peak_u_g']:9.4g} {r['peak_u_s']:9.4g} "
              f"{r['peak_gammaDot']:9.4g} {r['Omega'][0]:11.2f}..{r['Omega'][1]:<11.2f} {r['settle']:13.2f}")
    for name, r in chains.items():
        print(f"{name}: K = {r['K']:g} N m, P = {r['P']:g} N m s; smallest steering delta {r['delta_min']:.2e}")
    print("(J of the chains: the torques the effector applies, the commands clipped to the limits; peaks: "
          "commanded)")
    keys = ("J", "peak_u_g", "peak_u_s", "peak_gammaDot", "settle")
    print("json: " + json.dumps({name: {k: r[k] for k in keys} for name, r in rows}))
    plot(out / "control_vs_optimum.png", opt, J_opt_t, sol, chains)
    print(f"plot: {out / 'control_vs_optimum.png'}")
    return 0


def plot(path: Path, opt: dict, J_opt_t, sol, chains: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(3, 1, figsize=(9, 10), sharex=True)
    ax = axs[0]
    ax.semilogy(opt["t"], np.maximum(opt["err"], 1e-6), label="optimum (servo replay)")
    for name, r in chains.items():
        ax.semilogy(r["t"], np.maximum(r["err"], 1e-6), label=name)
    ax.axhline(THRESHOLD_DEG, color="k", lw=0.8, ls=":")
    ax.set_ylabel("attitude error [deg]")
    ax = axs[1]
    n = sol.u.shape[1] // 2
    for i in range(n):
        ax.step(sol.t[:-1], sol.u[:, i], where="post", color="C0", alpha=0.8, label="optimum" if i == 0 else None)
    for c, (name, r) in zip(("C1", "C2"), chains.items()):
        for i in range(n):
            ax.step(r["t"], r["u_g"][:, i], where="post", color=c, alpha=0.8, label=name if i == 0 else None)
    ax.set_ylabel("gimbal torque u_g [N m]")
    ax = axs[2]
    ax.plot(sol.t, J_opt_t, label="optimum")
    for name, r in chains.items():
        ax.plot(r["t"], r["J_t"], label=name)
    ax.set_ylabel("integral of sum u_g^2 + w sum u_s^2 [N^2 m^2 s]")
    ax.set_xlabel("time [s]")
    for ax in axs:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("60 deg slew, 4-VSCMG pyramid: Basilisk's steering chain against the minimum-torque optimum")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
