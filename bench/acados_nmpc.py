"""acados flying an NMPC spec: run by the acados venv's python (casadi 3.6.7), never by the project's.

    <venv>/bin/python bench/acados_nmpc.py SPEC.json RESULTS.json BUILD_DIR

SPEC.json is written by ``bench/acados_peer.py`` (``reference_spec``; its docstring defines the
problem). This script imports nothing of the project but ``casadi_transfer`` beside it (plain data
in, plain data out):

* the prediction map: the transferred xdot Function (``ode``), and F(x, u) = ``rk4_steps`` classical
  RK4 steps of it over h with u held, written as an MX graph of ode calls in the same operation order
  as the project's interval map (``y + dt/6 (k1 + 2 k2 + 2 k3 + k4)``, dt = h / steps); acados gets it
  as DISCRETE dynamics, so it predicts with our numbers. F is checked against the project's at the
  spec's points (``check_F``: the largest difference is reported, 0 when bit-identical);
* the cost: NONLINEAR_LS on the transferred residuals, W and W_e from the spec; acados scales stage
  costs by the interval length (its 0.2 rule). The cost acados reports for its first iterate is
  checked against the spec's definition (``cost_weights``) computed here from the same iterate;
* the bounds on u (every stage) and on x (stages 1..N; x_0 is the measured state);
* SQP-RTI, Gauss-Newton, HPIPM (partial condensing, acados' default horizon), generated C compiled
  once per BUILD_DIR (which the caller names by a hash of what enters the code; a folder without its
  ``complete`` mark is wiped and rebuilt). Under Gauss-Newton acados never calls the discrete
  dynamics' Hessian (its template leaves it unset); its generator still writes and compiles one, so
  here it is generated as zeros to save minutes of compiling code that is never run;
* the closed loop on the transferred plant step, folded over the period (``plant_steps`` steps,
  ``mapaccum``; checked against the project's step-by-step flight of the period): at each sample the
  preparation phase, then x_0 set to the measured plant state, then the feedback phase; u_0 applied
  over the period, whatever the QP status (the status is counted); a non-finite u_0 or plant state
  ends the run (``stopped`` says when).

Timing: time.process_time() around each phase's solve() call (CPU seconds of this process; acados'
``time_tot`` is wall time and is reported beside it).
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def preload() -> None:
    """Load acados' shared libraries globally, so the generated solver links without LD_LIBRARY_PATH."""
    lib = Path(os.environ["ACADOS_SOURCE_DIR"]) / "lib"
    for name in ("libblasfeo.so", "libhpipm.so", "libqpOASES_e.so", "libacados.so"):
        ctypes.CDLL(str(lib / name), mode=ctypes.RTLD_GLOBAL)


def rk4_map(cs, ode, X, U, h: float, steps: int):
    """``steps`` RK4 steps of ``ode`` over h with U held, in the project's operation order."""
    dt = h / steps
    y = X
    for _ in range(steps):
        k1 = ode(y, U)
        k2 = ode(y + dt / 2 * k1, U)
        k3 = ode(y + dt / 2 * k2, U)
        k4 = ode(y + dt * k3, U)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


def patch_gauss_newton_hessian(gen_module, ocp_solver_module) -> None:
    """The discrete dynamics' generator with the (never called under Gauss-Newton) Hessian as zeros."""
    original = gen_module.generate_c_code_discrete_dynamics

    def generate(model, opts):
        import casadi as ca

        phi = model.disc_dyn_expr
        x, u, p = model.x, model.u, model.p
        nx, nu = x.numel(), u.numel()
        ux = ca.vertcat(u, x)
        jac_ux = ca.jacobian(phi, ux)
        lam = type(x).sym("lam", nx, 1)
        cwd = os.getcwd()
        model_dir = os.path.abspath(os.path.join(opts["code_export_directory"], f"{model.name}_model"))
        os.makedirs(model_dir, exist_ok=True)
        os.chdir(model_dir)
        try:
            o = dict(mex=False, casadi_int="int", casadi_real="double")
            n = model.name
            ca.Function(f"{n}_dyn_disc_phi_fun", [x, u, p], [phi]).generate(f"{n}_dyn_disc_phi_fun", o)
            ca.Function(f"{n}_dyn_disc_phi_fun_jac", [x, u, p], [phi, jac_ux.T]).generate(
                f"{n}_dyn_disc_phi_fun_jac", o)
            ca.Function(f"{n}_dyn_disc_phi_fun_jac_hess", [x, u, lam, p],
                        [phi, jac_ux.T, ca.MX(nx + nu, nx + nu) if isinstance(x, ca.MX) else ca.SX(nx + nu, nx + nu)]
                        ).generate(f"{n}_dyn_disc_phi_fun_jac_hess", o)
        finally:
            os.chdir(cwd)

    generate.original = original
    ocp_solver_module.generate_c_code_discrete_dynamics = generate


def build_solver(spec: dict, build: Path, fns: dict):
    import casadi as cs
    from acados.acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver
    from acados.acados_template import acados_ocp_solver as solver_module
    from acados.acados_template import casadi_function_generation as gen_module
    import numpy as np

    nx, nu, N, h = spec["nx"], spec["nu"], spec["intervals"], spec["h"]
    x, u = cs.MX.sym("x", nx), cs.MX.sym("u", nu)
    model = AcadosModel()
    model.name = "vscmg_peer"
    model.x, model.u = x, u
    if spec["solver"]["integrator_type"] == "DISCRETE":
        model.disc_dyn_expr = rk4_map(cs, fns["ode"], x, u, h, spec["rk4_steps"])
    else:  # acados' own explicit RK4 on our xdot (a cross-check of the discrete form)
        model.f_expl_expr = fns["ode"](x, u)
        model.xdot = cs.MX.sym("xdot", nx)
        model.f_impl_expr = model.xdot - model.f_expl_expr
    model.cost_y_expr = fns["residual"](x, u)
    model.cost_y_expr_e = fns["residual_e"](x)
    ocp = AcadosOcp()
    ocp.model = model
    ocp.dims.N = N
    ocp.cost.cost_type = ocp.cost.cost_type_e = "NONLINEAR_LS"
    ocp.cost.W = np.diag(spec["W"])
    ocp.cost.W_e = np.diag(spec["W_e"])
    ocp.cost.yref = np.zeros(len(spec["W"]))
    ocp.cost.yref_e = np.zeros(len(spec["W_e"]))
    c = ocp.constraints
    c.x0 = np.asarray(spec["x0_full"])[spec["carried"]]
    c.idxbu, c.lbu, c.ubu = np.asarray(spec["idxbu"]), np.asarray(spec["lbu"]), np.asarray(spec["ubu"])
    c.idxbx, c.lbx, c.ubx = np.asarray(spec["idxbx"]), np.asarray(spec["lbx"]), np.asarray(spec["ubx"])
    c.idxbx_e, c.lbx_e, c.ubx_e = c.idxbx, c.lbx, c.ubx
    so = ocp.solver_options
    so.tf = N * h
    so.integrator_type = spec["solver"]["integrator_type"]
    if so.integrator_type == "ERK":
        so.sim_method_num_stages, so.sim_method_num_steps = 4, spec["rk4_steps"]
    so.nlp_solver_type = spec["solver"]["nlp_solver_type"]
    so.hessian_approx = spec["solver"]["hessian_approx"]
    so.qp_solver = spec["solver"]["qp_solver"]
    if spec["solver"].get("qp_tol") is not None:
        so.qp_tol = float(spec["solver"]["qp_tol"])
    if spec["solver"].get("qp_solver_iter_max") is not None:
        so.qp_solver_iter_max = int(spec["solver"]["qp_solver_iter_max"])
    if spec["solver"].get("qp_solver_cond_N") is not None:
        so.qp_solver_cond_N = int(spec["solver"]["qp_solver_cond_N"])
    if "regularize_method" in spec["solver"]:
        so.regularize_method = spec["solver"]["regularize_method"]
    so.print_level = 0
    ocp.code_export_directory = str(build / "c_generated_code")
    json_file = str(build / "acados_ocp.json")
    mark = build / "complete"
    if mark.exists():
        try:
            return AcadosOcpSolver(ocp, json_file=json_file, build=False, generate=False, verbose=False), "cached"
        except Exception as e:  # a corrupt cache entry: rebuilt below
            print(f"cached solver in {build} unusable ({e}): rebuilding", file=sys.stderr)
    shutil.rmtree(build, ignore_errors=True)
    build.mkdir(parents=True)
    if so.hessian_approx == "GAUSS_NEWTON" and so.integrator_type == "DISCRETE":
        patch_gauss_newton_hessian(gen_module, solver_module)
    t0 = time.perf_counter()
    cwd = os.getcwd()
    os.chdir(build)  # acados writes a few files in the working folder
    try:
        solver = AcadosOcpSolver(ocp, json_file=json_file, verbose=False)
    finally:
        os.chdir(cwd)
    mark.write_text(f"{time.perf_counter() - t0:.1f}\n")
    return solver, f"built in {time.perf_counter() - t0:.0f} s"


def rebuild(spec: dict) -> dict:
    """The spec's Functions rebuilt in this casadi, and ``plant``: (x, u) -> (x after the period, the
    states after each plant step in it), the transferred step folded over the period."""
    import numpy as np
    from casadi_transfer import rebuild_function

    fns = {k: rebuild_function(spec[k]) for k in ("ode", "residual", "residual_e", "plant_step", "manipulability")}
    n_plant = spec["plant_steps"]
    fold = fns["plant_step"].mapaccum("plant_fold", n_plant)  # (x, u per step) -> the states after each step

    def plant(xv, uv):
        inside = np.asarray(fold(xv, np.tile(np.reshape(uv, (-1, 1)), (1, n_plant))))
        return inside[:, -1], inside

    fns["plant"] = plant
    return fns


def checks(spec: dict, fns: dict) -> tuple[float, dict]:
    """(the largest |difference| of the rebuilt prediction map from the project's at the spec's points,
    {name: the largest |difference| of each rebuilt Function from the project's outputs})."""
    import casadi as cs
    import numpy as np

    xs, us = cs.MX.sym("x", spec["nx"]), cs.MX.sym("u", spec["nu"])
    F = cs.Function("F", [xs, us], [rk4_map(cs, fns["ode"], xs, us, spec["h"], spec["rk4_steps"])])
    diff = max(float(np.max(np.abs(np.asarray(F(p["x"], p["u"])).ravel() - np.asarray(p["F"]))))
               for p in spec["check_F"])
    fdiff = {}
    for name, cases in spec["check_functions"].items():
        f, worst = fns[name], 0.0
        for case in cases:
            outs = f(*[np.asarray(a, dtype=float) for a in case["in"]])
            outs = outs if isinstance(outs, (list, tuple)) else [outs]
            for o, want in zip(outs, case["out"]):
                worst = max(worst, float(np.max(np.abs(np.asarray(o).ravel(order="F") - np.asarray(want)))))
        fdiff[name] = worst
    return diff, fdiff


def main(argv) -> int:
    spec_path, out_path, build = Path(argv[1]), Path(argv[2]), Path(argv[3])
    spec = json.loads(spec_path.read_text())
    preload()
    import casadi as cs
    import numpy as np

    fns = rebuild(spec)
    nu, N, h, n_plant = spec["nu"], spec["intervals"], spec["h"], spec["plant_steps"]
    diff, fdiff = checks(spec, fns)

    solver, how = build_solver(spec, build, fns)

    carried = spec["carried"]
    x_full = np.asarray(spec["x0_full"], dtype=float)
    x0 = x_full[carried]
    for i in range(N + 1):
        solver.set(i, "x", x0)
    for i in range(N):
        solver.set(i, "u", np.zeros(nu))
    cl = spec["closed_loop"]
    period, samples = cl["period"], cl["samples"]
    shifted = spec["solver"]["warm_start"] == "shifted"
    res_e = fns["residual_e"]
    gd_full = [carried[i] for i in spec["gammaDot_index"]]
    bx_full = [carried[i] for i in spec["idxbx"]]
    lbx, ubx = np.asarray(spec["lbx"]), np.asarray(spec["ubx"])
    idxbu, lbu, ubu = spec["idxbu"], np.asarray(spec["lbu"]), np.asarray(spec["ubu"])
    manip_map = fns["manipulability"].map(n_plant)
    manip_min = float(fns["manipulability"](x_full))

    def att_deg(xr):
        s = np.asarray(res_e(xr)).ravel()[:3]
        return math.degrees(4 * math.atan(float(np.linalg.norm(s))))

    # optional start: full RTIs at the initial state before the loop (not part of any sample's time)
    cpu_start = []
    solver.set(0, "lbx", x0)
    solver.set(0, "ubx", x0)
    solver.options_set("rti_phase", 0)
    for _ in range(spec["solver"].get("start_iterations", 0)):
        c0 = time.process_time()
        solver.solve()
        cpu_start.append(time.process_time() - c0)
    cpu_prep, cpu_fb, wall_tot, status, qp_iter = [], [], [], [], []
    # each sample: the QP's x_1, its largest |gammaDot| over x_1..x_N, the QP solver's own status
    pred_x1, pred_gd, qp_solver_status = [], [], []
    t_s, X_s, U_s = [], [], []
    err = [att_deg(x0)]
    peak_gd = float(np.max(np.abs(x_full[gd_full])))
    excess = 0.0  # the largest bound excess relative to the bound: states over the plant samples, u_0
    stopped = None
    cost_check = None
    for k in range(samples):
        if shifted and k > 0:
            for i in range(N):
                solver.set(i, "x", solver.get(i + 1, "x"))
                if i < N - 1:
                    solver.set(i, "u", solver.get(i + 1, "u"))
        xm = x_full[carried]
        solver.options_set("rti_phase", 1)
        c0 = time.process_time()
        solver.solve()
        c1 = time.process_time()
        w = float(np.ravel(solver.get_stats("time_tot"))[0])
        solver.set(0, "lbx", xm)
        solver.set(0, "ubx", xm)
        solver.options_set("rti_phase", 2)
        c2 = time.process_time()
        st = solver.solve()
        c3 = time.process_time()
        cpu_prep.append(c1 - c0)
        cpu_fb.append(c3 - c2)
        wall_tot.append(w + float(np.ravel(solver.get_stats("time_tot"))[0]))
        status.append(int(st))
        stat = np.atleast_2d(solver.get_stats("statistics"))  # rows: iteration, QP solver status, its iterations
        qp_solver_status.append(int(stat[1, -1]) if stat.shape[0] > 1 else -1)
        qi = np.atleast_1d(solver.get_stats("qp_iter"))
        qp_iter.append(int(qi[-1]) if qi.size else -1)
        u0 = np.asarray(solver.get(0, "u"), dtype=float)
        pred_x1.append(np.asarray(solver.get(1, "x"), dtype=float).tolist())
        pred_gd.append(max(float(np.max(np.abs(np.asarray(solver.get(i, "x"))[spec["gammaDot_index"]])))
                           for i in range(1, N + 1)))
        if k == 0:
            X = [np.asarray(solver.get(i, "x")) for i in range(N + 1)]
            U = [np.asarray(solver.get(i, "u")) for i in range(N)]
            wt = spec["cost_weights"]

            def stage(xv, uv=None):
                y = np.asarray(res_e(xv)).ravel()
                v = wt["sigma"] * y[:3] @ y[:3] + wt["omega"] * y[3:6] @ y[3:6]
                return v + (wt["u"] * uv @ uv if uv is not None else 0.0)

            ours = sum(h * stage(X[i], U[i]) for i in range(N)) + stage(X[N])
            theirs = float(solver.get_cost())
            cost_check = {"ours": ours, "acados": theirs, "rel_diff": abs(theirs - ours) / max(abs(ours), 1e-300)}
        t_s.append(k * period)
        X_s.append(x_full.tolist())
        U_s.append(u0.tolist())
        if not np.all(np.isfinite(u0)):
            stopped = f"non-finite u_0 at t = {k * period:g} s (status {st})"
            break
        xn, inside = fns["plant"](x_full, u0)
        inside = np.asarray(inside)
        if not np.all(np.isfinite(inside)):
            stopped = f"non-finite plant state in the period from t = {k * period:g} s"
            break
        peak_gd = max(peak_gd, float(np.max(np.abs(inside[gd_full, :]))))
        b = inside[bx_full, :]
        excess = max(excess, float(np.max((b - ubx[:, None]) / np.abs(ubx)[:, None])),
                     float(np.max((lbx[:, None] - b) / np.abs(lbx)[:, None])))
        excess = max(excess, float(np.max((u0[idxbu] - ubu) / np.abs(ubu))),
                     float(np.max((lbu - u0[idxbu]) / np.abs(lbu))))
        manip_min = min(manip_min, float(np.min(np.asarray(manip_map(inside)))))
        for j in range(n_plant):
            err.append(att_deg(inside[carried, j]))
        x_full = np.asarray(xn).ravel()

    dt_plant = cl["plant_dt"]
    above = [j for j, e in enumerate(err) if e >= cl["settle_deg"]]
    if stopped is not None:
        settle = None
    elif not above:
        settle = 0.0
    elif above[-1] == len(err) - 1:
        settle = None
    else:
        settle = (above[-1] + 1) * dt_plant
    counts = {}
    for s in status:
        counts[str(s)] = counts.get(str(s), 0) + 1
    from importlib.metadata import version

    results = {
        "peer": "acados", "package": f"comma-deps-acados {version('comma-deps-acados')}", "casadi": cs.__version__,
        "spec": spec["name"], "plant_mode": spec.get("plant_mode", "balanced"), "intervals": N, "h": h,
        "warm_start": spec["solver"]["warm_start"],
        "start_iterations": len(cpu_start),
        "build": how, "check_F_max_abs_diff": diff, "check_functions_max_abs_diff": fdiff, "check_cost": cost_check,
        "check_cost_rel_diff": cost_check["rel_diff"] if cost_check else float("nan"),
        "cpu_start": cpu_start, "cpu_prep": cpu_prep, "cpu_feedback": cpu_fb, "wall_time_tot": wall_tot,
        "qp_status": status, "qp_solver_status": qp_solver_status, "qp_iter": qp_iter, "qp_status_counts": counts,
        "t": t_s, "x": X_s, "u": U_s, "predicted_x1": pred_x1, "predicted_peak_gammaDot": pred_gd,
        "x_end": x_full.tolist(), "stopped": stopped,
        "plant_error_deg": err, "plant_dt": dt_plant,
        "metrics": {"time_to_settle": settle, "settle_deg": cl["settle_deg"],
                    "torque_integral": float(sum(np.dot(v, v) for v in U_s) * period),
                    "peak_gammaDot": peak_gd,
                    "peak_gammaDot_at_samples": float(np.max(np.abs(np.asarray(X_s)[:, gd_full]))),
                    "largest_bound_excess": excess, "smallest_manipulability": manip_min,
                    "qp_failures": sum(1 for s in status if s != 0), "final_error_deg": err[-1]},
    }
    tmp = out_path.with_name(out_path.name + ".part")
    tmp.write_text(json.dumps(results))
    tmp.replace(out_path)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
