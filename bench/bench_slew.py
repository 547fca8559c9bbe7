"""The reference slew against its peers, side by side, and IPOPT against fatrop on two sizes.

    python bench/bench_slew.py [--skip-rockit] [--skip-hand] [--skip-solvers] [--opt -O2]

Peers (every one on the same dynamics Function, the model's ``xdot``, the same grid, multiple
shooting with 100 intervals of 2 RK4 steps and piecewise-constant torques, the same initial guess, the
eigen-axis profile of examples/problems/slew_pyramid.toml, and the same tolerance, 1e-8):

* ours: ``vscmg.ocp.MultipleShooting`` with IPOPT (compiled interval functions and their derivatives,
  the library found in the build cache; a cold compile is reported on its own line), and with fatrop;
* rockit (``pip install rockit-meco``) as a user writes it: ``Ocp`` + ``MultipleShooting(N=100, M=2,
  intg="rk")``, the bounds as rockit constraints, IPOPT with the tolerance only (rockit turns the bounds
  into general constraints, and IPOPT then ends at another local optimum);
* rockit's fastest set-up that reaches our optimum: the integrator expanded to SX
  (``MultipleShooting(..., expand=True)``), casadi's ``detect_simple_bounds`` and our IPOPT options;
* rockit with fatrop (expanded integrator, ``structure_detection="auto"``);
* by hand: casadi MX variables, the RK4 steps as an expression of ``xdot`` calls, ``nlpsol`` with
  IPOPT's defaults and the tolerance, no code generation.

Construction is everything before the solver's first iteration (building the NLP and the solver;
compiling when not cached, which the table's runs are not); solve is the solver's own wall time. The
table prints objective, iterations, both times, the total as a multiple of ours (IPOPT), and the CPU
seconds of the process over the run with their multiple of ours (on a shared machine the wall times
wait for other jobs; the CPU seconds measure the work). Then the
issue's floors: at least 25x for rockit's fastest set-up at the same optimum, at least 10x for the
hand-written MX.

The solver table solves the reference problem and a 6-device, 200-interval pyramid (the reference's
devices re-aimed by ``pyramid.skew_deg``'s geometry) with IPOPT and with fatrop from the documented
guess, and says whether they reach the same optimum (1e-6 relative).
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

import casadi as cs
import numpy as np

from vscmg.codegen import Backend
from vscmg.model.scenario import read_toml
from vscmg.ocp import MultipleShooting, load_problem, problem_from_dict
from vscmg.ocp.nlp import IPOPT_DEFAULTS, SIGMA_BOUND

PROBLEM = Path(__file__).resolve().parents[1] / "examples" / "problems" / "slew_pyramid.toml"
TOL = 1e-8


def setup():
    problem = load_problem(PROBLEM)
    method = MultipleShooting(Backend.COMPILED)
    model = method.model_of(problem)
    guess = method.initial_guess(problem)
    return problem, model, guess


def six_devices(intervals: int = 200):
    """The reference problem with six devices on the same pyramid skew, on ``intervals`` intervals."""
    from vscmg.sweep.spec import set_pyramid_skew

    source, data = read_toml(PROBLEM)
    data = copy.deepcopy(data)
    data["vscmg"] = [copy.deepcopy(data["vscmg"][0]) for _ in range(6)]
    set_pyramid_skew(data, float(np.degrees(np.arccos(1 / np.sqrt(3)))))
    data["slew"]["intervals"] = intervals
    return problem_from_dict(data, f"{source} (6 devices, {intervals} intervals)")


def timed(fn):
    c0 = time.process_time()
    r = fn()
    r["cpu"] = time.process_time() - c0
    return r


def ours(problem, opt: str, solver: str = "ipopt", starts: int = 1, substep_bounds: bool = False) -> dict:
    """Our solve. The peers hold the path bounds at the nodes only, so by default ours does too
    (``substep_bounds=False``: the same NLP, the same optimum); True is the command line's default NLP."""
    t0 = time.perf_counter()
    method = MultipleShooting(Backend.COMPILED, opt=opt, solver=solver, substep_bounds=substep_bounds)
    sol = method.solve(problem, progress=False, starts=starts)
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


def with_rockit(problem, model, guess, solver: str, solver_opts: dict, expand: bool) -> dict:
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
    ocp.solver(solver, {"print_time": False, "record_time": True, **solver_opts})
    ocp.method(rockit.MultipleShooting(N=N, M=problem.steps_per_interval, intg="rk", expand=expand))
    sol = ocp.solve_limited() if hasattr(ocp, "solve_limited") else ocp.solve()
    total = time.perf_counter() - t0
    stats = sol.stats
    return {"objective": float(sol.value(ocp.objective)), "iterations": int(stats["iter_count"]),
            "construction": total - stats["t_wall_total"], "solve": stats["t_wall_total"],
            "status": str(stats.get("return_status"))}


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
                  {"print_time": False, "record_time": True, "ipopt": {"print_level": 0, "sb": "yes", "tol": TOL}})
    construction = time.perf_counter() - t0
    res = S(x0=np.concatenate(w0), lbx=np.concatenate(lb), ubx=np.concatenate(ub), lbg=0, ubg=0)
    stats = S.stats()
    return {"objective": float(res["f"]), "iterations": int(stats["iter_count"]), "construction": construction,
            "solve": stats["t_wall_total"], "status": stats["return_status"]}


def table(rows: dict, ref_name: str) -> None:
    ref = rows[ref_name]
    ref_total = ref["construction"] + ref["solve"]
    head = (f"{'':<34}{'objective':>16}{'rel. diff':>10}{'iter':>6}{'construct s':>12}{'solve s':>9}"
            f"{'total s':>9}{'x ours':>8}{'CPU s':>8}{'x ours':>8}  status")
    print(head)
    print("-" * len(head))
    for name, r in rows.items():
        if "error" in r:
            print(f"{name:<34}failed: {r['error']}")
            continue
        total = r["construction"] + r["solve"]
        rel = abs(r["objective"] - ref["objective"]) / abs(ref["objective"])
        print(f"{name:<34}{r['objective']:>16.11g}{rel:>10.1e}{r['iterations']:>6d}{r['construction']:>12.2f}"
              f"{r['solve']:>9.2f}{total:>9.2f}{total / ref_total:>7.1f}x{r['cpu']:>8.1f}"
              f"{r['cpu'] / ref['cpu']:>7.1f}x  {r['status']}", flush=True)


def attempt(fn) -> dict:
    try:
        return timed(fn)
    except Exception as exc:  # a peer that fails is a row saying so, not the end of the benchmark
        return {"error": str(exc).splitlines()[-1][:120]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--opt", default="-O2", help="our C optimisation level (default -O2)")
    ap.add_argument("--skip-rockit", action="store_true")
    ap.add_argument("--skip-hand", action="store_true")
    ap.add_argument("--skip-solvers", action="store_true", help="skip the IPOPT / fatrop table")
    ap.add_argument("--skip-peers", action="store_true", help="only the IPOPT / fatrop table")
    args = ap.parse_args()
    problem, model, guess = setup()
    for solver in ("ipopt", "fatrop"):
        first = ours(problem, args.opt, solver)
        if first["compile"] > 0:
            print(f"(ours, {solver}: compiled the interval functions once at {args.opt} in {first['compile']:.1f} s; "
                  "the table's runs find them in the cache)")
    if not args.skip_peers:
        rows = {"ours (IPOPT, cached library)": timed(lambda: ours(problem, args.opt)),
                "ours (fatrop, cached library)": timed(lambda: ours(problem, args.opt, "fatrop")),
                "ours, 4-start multi-start": timed(lambda: ours(problem, args.opt, starts=4))}
        ipopt_ours = {**IPOPT_DEFAULTS, "print_level": 0, "sb": "yes"}
        if not args.skip_rockit:
            rows["rockit + IPOPT (as written)"] = attempt(lambda: with_rockit(
                problem, model, guess, "ipopt", {"ipopt": {"tol": TOL, "print_level": 0, "sb": "yes"}}, False))
            rows["rockit fastest (expand, bounds)"] = attempt(lambda: with_rockit(
                problem, model, guess, "ipopt", {"detect_simple_bounds": True, "ipopt": ipopt_ours}, True))
            rows["rockit + fatrop (expand)"] = attempt(lambda: with_rockit(
                problem, model, guess, "fatrop", {"structure_detection": "auto", "fatrop": {"tol": TOL, "print_level": 0}},
                True))
        if not args.skip_hand:
            rows["hand-written MX nlpsol"] = attempt(lambda: by_hand(problem, model, guess))
        print(f"\n{problem.source}: the documented guess, tolerance {TOL:g}\n")
        table(rows, "ours (IPOPT, cached library)")
        ref = rows["ours (IPOPT, cached library)"]
        ref_total = ref["construction"] + ref["solve"]
        for name, floor in (("rockit fastest (expand, bounds)", 25.0), ("hand-written MX nlpsol", 10.0)):
            r = rows.get(name)
            if r is None or "error" in r:
                continue
            ratio = (r["construction"] + r["solve"]) / ref_total
            cpu = r["cpu"] / ref["cpu"]
            rel = abs(r["objective"] - ref["objective"]) / abs(ref["objective"])
            print(f"{name}: {ratio:.1f}x our wall time, {cpu:.1f}x our CPU time (floor {floor:g}x: "
                  f"{'met' if min(ratio, cpu) >= floor else 'NOT met'}); "
                  f"same optimum (1e-6 relative): {'yes' if rel <= 1e-6 else 'NO'}")
    if not args.skip_solvers:
        for p in (problem, six_devices()):
            rows = {s: timed(lambda s=s: ours(p, args.opt, s)) for s in ("ipopt", "fatrop")}
            print(f"\n{p.source}\n")
            table(rows, "ipopt")
            rel = abs(rows["fatrop"]["objective"] - rows["ipopt"]["objective"]) / abs(rows["ipopt"]["objective"])
            print(f"same optimum from the same start (1e-6 relative): {'yes' if rel <= 1e-6 else 'no'} ({rel:.1e})")


if __name__ == "__main__":
    main()
