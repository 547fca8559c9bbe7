"""The reference slew three ways: ours, rockit, and the NLP written by hand in casadi MX.

    python bench/bench_slew.py [--skip-hand] [--skip-rockit] [--opt -O2]

All three get the same dynamics Function (the model's ``xdot``), the same grid (multiple shooting,
100 intervals, 2 RK4 steps per interval, piecewise-constant torques), the same initial guess (the
eigen-axis profile of examples/problems/slew_pyramid.toml) and the same IPOPT tolerance (1e-8).

* ours: ``vscmg.ocp.MultipleShooting`` (compiled interval functions with generated derivatives; the
  compile is cached, and a cold compile is reported on its own line);
* rockit (``pip install rockit-meco``): ``Ocp`` + ``MultipleShooting(N=100, M=2, intg="rk")``, the
  bounds as rockit constraints, with casadi's ``detect_simple_bounds`` (without it rockit's general
  constraints lead IPOPT to a different, worse local minimum of the same problem) and our IPOPT options;
* by hand: casadi MX variables, the RK4 steps as an expression of ``xdot`` calls, ``nlpsol`` with
  IPOPT's defaults, no code generation.

Construction is everything before IPOPT's first iteration (building the NLP and the solver, compiling
when not cached); solve is IPOPT's own wall time (``t_wall_total``). The table prints the objective,
the iterations and both times for each, and each one's total as a multiple of ours.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import casadi as cs
import numpy as np

from vscmg.ocp import MultipleShooting, load_problem
from vscmg.ocp.transcription import IPOPT_DEFAULTS, SIGMA_BOUND
from vscmg.codegen import Backend

PROBLEM = Path(__file__).resolve().parents[1] / "examples" / "problems" / "slew_pyramid.toml"


def setup():
    problem = load_problem(PROBLEM)
    method = MultipleShooting(Backend.COMPILED)
    model = method.model_of(problem)
    guess = method.initial_guess(problem)
    return problem, model, guess


def ours(problem, opt: str) -> dict:
    t0 = time.perf_counter()
    method = MultipleShooting(Backend.COMPILED, opt=opt)
    sol = method.solve(problem, progress=False)
    total = time.perf_counter() - t0
    return {"objective": sol.objective, "iterations": sol.iterations, "construction": total - sol.solve_s,
            "solve": sol.solve_s, "status": sol.status, "compile": sol.compile_s}


def limits(problem, lay):
    n = lay.n
    return [(lambda x, u: u[:n], -problem.u_g_max, problem.u_g_max),
            (lambda x, u: u[n:], -problem.u_s_max, problem.u_s_max),
            (lambda x, u: x[lay.gammaDot], -problem.gammaDot_max, problem.gammaDot_max),
            (lambda x, u: x[lay.Omega], problem.Omega_min, problem.Omega_max),
            (lambda x, u: x[lay.sigma_BN], -SIGMA_BOUND, SIGMA_BOUND)]


def with_rockit(problem, model, guess) -> dict:
    import rockit

    lay = model.layout
    n, N = lay.n, problem.intervals
    xdot = model["xdot"]
    t0 = time.perf_counter()
    ocp = rockit.Ocp(T=problem.duration)
    x = ocp.state(lay.nx)
    u = ocp.control(lay.nu)
    ocp.set_der(x, xdot(x, u))
    ocp.subject_to(ocp.at_t0(x) == guess.x[0])
    for expr, lo, hi in limits(problem, lay):
        ocp.subject_to(lo <= (expr(x, u) <= hi))
    ocp.subject_to(ocp.at_tf(x[lay.sigma_BN]) == cs.DM(problem.sigma_BN_final))
    ocp.subject_to(ocp.at_tf(x[lay.omega_BN_B]) == 0)
    ocp.subject_to(ocp.at_tf(x[lay.gammaDot]) == 0)
    ocp.add_objective(ocp.integral(cs.sumsqr(u[:n]) + problem.wheel_torque_weight * cs.sumsqr(u[n:]), grid="control"))
    ocp.set_initial(x, guess.x.T)
    ocp.set_initial(u, guess.u.T)
    ocp.solver("ipopt", {"detect_simple_bounds": True, "print_time": False, "record_time": True,
                         "ipopt": {**IPOPT_DEFAULTS, "print_level": 0, "sb": "yes"}})
    ocp.method(rockit.MultipleShooting(N=N, M=problem.steps_per_interval, intg="rk"))
    sol = ocp.solve_limited() if hasattr(ocp, "solve_limited") else ocp.solve()
    total = time.perf_counter() - t0
    stats = sol.stats
    return {"objective": float(sol.value(ocp.objective)), "iterations": int(stats["iter_count"]),
            "construction": total - stats["t_wall_total"], "solve": stats["t_wall_total"],
            "status": stats["return_status"]}


def by_hand(problem, model, guess) -> dict:
    lay = model.layout
    nx, nu, n, N, M = lay.nx, lay.nu, lay.n, problem.intervals, problem.steps_per_interval
    xdot = model["xdot"]
    h = problem.interval
    dt = h / M
    t0 = time.perf_counter()
    X = [cs.MX.sym(f"x{k}", nx) for k in range(N + 1)]
    U = [cs.MX.sym(f"u{k}", nu) for k in range(N)]
    g = []
    J = 0
    for k in range(N):
        y = X[k]
        for _ in range(M):
            k1 = xdot(y, U[k])
            k2 = xdot(y + dt / 2 * k1, U[k])
            k3 = xdot(y + dt / 2 * k2, U[k])
            k4 = xdot(y + dt * k3, U[k])
            y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        g.append(y - X[k + 1])
        J = J + h * (cs.sumsqr(U[k][:n]) + problem.wheel_torque_weight * cs.sumsqr(U[k][n:]))
    w, lb, ub, w0 = [], [], [], []
    for k in range(N + 1):
        lo, hi = np.full(nx, -np.inf), np.full(nx, np.inf)
        for expr, a, b in limits(problem, lay)[2:]:
            idx = expr(np.arange(nx), None)
            lo[idx], hi[idx] = a, b
        if k == 0:
            lo = hi = guess.x[0]
        if k == N:
            for sl, v in ((lay.sigma_BN, np.asarray(problem.sigma_BN_final)), (lay.omega_BN_B, 0.0),
                          (lay.gammaDot, 0.0)):
                lo[sl] = hi[sl] = v
        w.append(X[k]), lb.append(lo), ub.append(hi), w0.append(guess.x[k])
        if k < N:
            lo = np.r_[np.full(n, -problem.u_g_max), np.full(n, -problem.u_s_max)]
            w.append(U[k]), lb.append(lo), ub.append(-lo), w0.append(guess.u[k])
    S = cs.nlpsol("hand", "ipopt", {"x": cs.vertcat(*w), "f": J, "g": cs.vertcat(*g)},
                  {"print_time": False, "record_time": True, "ipopt": {"print_level": 0, "sb": "yes"}})
    construction = time.perf_counter() - t0
    res = S(x0=np.concatenate(w0), lbx=np.concatenate(lb), ubx=np.concatenate(ub), lbg=0, ubg=0)
    stats = S.stats()
    return {"objective": float(res["f"]), "iterations": int(stats["iter_count"]), "construction": construction,
            "solve": stats["t_wall_total"], "status": stats["return_status"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--opt", default="-O2", help="our C optimisation level (default -O2)")
    ap.add_argument("--skip-rockit", action="store_true")
    ap.add_argument("--skip-hand", action="store_true")
    args = ap.parse_args()
    problem, model, guess = setup()
    rows = {}
    first = ours(problem, args.opt)
    if first["compile"] > 0:
        print(f"(ours: compiled the interval functions once at {args.opt} in {first['compile']:.1f} s; "
              "the table's run finds them in the cache)")
    rows["ours"] = ours(problem, args.opt)
    if not args.skip_rockit:
        rows["rockit"] = with_rockit(problem, model, guess)
    if not args.skip_hand:
        rows["hand-written MX"] = by_hand(problem, model, guess)
    ref = rows["ours"]
    ref_total = ref["construction"] + ref["solve"]
    head = (f"{'':<17}{'objective':>18}{'rel. diff':>11}{'iter':>6}{'construct s':>13}{'solve s':>10}"
            f"{'total s':>10}{'x ours':>9}  status")
    print(head)
    print("-" * len(head))
    for name, r in rows.items():
        total = r["construction"] + r["solve"]
        rel = abs(r["objective"] - ref["objective"]) / abs(ref["objective"])
        print(f"{name:<17}{r['objective']:>18.12g}{rel:>11.1e}{r['iterations']:>6d}{r['construction']:>13.2f}"
              f"{r['solve']:>10.2f}{total:>10.2f}{total / ref_total:>8.1f}x  {r['status']}", flush=True)
    for name, floor in (("rockit", 3.0), ("hand-written MX", 5.0)):
        if name in rows:
            r = rows[name]
            ratio = (r["construction"] + r["solve"]) / ref_total
            rel = abs(r["objective"] - ref["objective"]) / abs(ref["objective"])
            print(f"{name}: {ratio:.1f}x our time (floor {floor:g}x: {'met' if ratio >= floor else 'NOT met'}); "
                  f"objective within 1e-6 relative: {'yes' if rel <= 1e-6 else 'NO'}")


if __name__ == "__main__":
    main()
