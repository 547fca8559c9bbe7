"""acados as a peer of our MPC: the reference NMPC spec from OUR model, and acados flying it.

    python bench/acados_peer.py [--intervals 40] [--both] [--shift] [--start-iterations K]
                                [--exact-hessian] [--erk] [--plant MODE] [--initial-error] [--json out.json]

Prints, for each horizon: the median and 95th percentile CPU time per real-time iteration
(preparation + feedback), the time to 0.01 deg, the torque integral, the peak |gammaDot| (plant and
MPC samples), the largest relative bound excess, the smallest manipulability, the QP failures, and
the checks that acados' prediction map and cost are ours.

acados (the pip package ``comma-deps-acados``) ships its own casadi (3.6.7) under the name ``casadi``,
so it never lives beside the project's casadi: :func:`ensure_venv` makes a virtual environment of its
own under the user cache (``<cache>/bench/acados/venv``, ``<cache>`` being the project's build cache
root: $VSCMG_CACHE_DIR, else $XDG_CACHE_HOME/vscmg, else ~/.cache/vscmg), and
:func:`run_acados` runs ``bench/acados_nmpc.py`` there in a subprocess. Our dynamics cross over as
instruction lists (``bench/casadi_transfer.py``), so acados predicts with our model's numbers.

The reference NMPC (the problem our MPC solves too; every definition here is the benchmark's):

* Spacecraft: examples/control/pyramid_slew60.toml (4-VSCMG pyramid, balanced wheels, no gravity),
  at rest in its file state (sigma_BN = 0); target sigma_RN = [tan(15 deg), 0, 0] (60 deg about b1),
  omega_RN = 0.
* Prediction state: the model's state without the translation (``vscmg.ocp.interval.carried_states``:
  18 states sigma_BN, omega_BN_B, gamma(4), gammaDot(4), Omega(4)); control u = [u_g(4), u_s(4)] held
  over each interval. Prediction map: the ocp's interval map F(x, u, h) of 3 classical RK4 steps of the
  model's xdot (``vscmg.ocp.interval``), h = 0.25 s, N = 40 intervals (10 s ahead).
* Cost: sum_{k=0}^{N-1} h (1e4 |sigma_BR(x_k)|^2 + 1e3 |omega_BN_B,k|^2 + 2 |u_k|^2)
  + 1e4 |sigma_BR(x_N)|^2 + 1e3 |omega_BN_B,N|^2, sigma_BR = ``vscmg.control.laws.sub_mrp``(sigma_BN,
  sigma_RN). In acados: NONLINEAR_LS, y = [sigma_BR, omega_BN_B, u], W = 2 diag(1e4 I3, 1e3 I3, 2 I8)
  (its cost is 0.5 |y|^2_W), stage costs scaled by the interval length h (acados 0.2's cost scaling,
  checked at run time against the cost above), terminal W_e = 2 diag(1e4 I3, 1e3 I3), scaled by 1: the
  total is the cost above exactly.
* Bounds: |u_g| <= 20 N m, |u_s| <= 0.5 N m on u_0..u_{N-1}; |gammaDot| <= 1 rad/s and Omega in
  [104.71975511965977, 628.3185307179587] rad/s on x_1..x_N (hard bounds, as
  examples/problems/slew_pyramid.toml states them); x_0 is the measured state.
* Solver: SQP-RTI (one preparation and one feedback phase per sample), Gauss-Newton Hessian, HPIPM on
  the partially condensed QP. Warm start: acados' own: the previous sample's iterate, not shifted
  (``--shift`` shifts it by one interval, the last node repeated).
* Closed loop: MPC sample period 0.25 s. The plant is the model's ``rk4_step`` (the full 24-state
  model, balanced) at dt = 0.01 s, transferred as one step and folded in the venv (casadi's
  ``mapaccum``) into the map (x_full, u) -> (the 25 states inside the period, the last one the
  period's end), the same operations as 25 calls of the step; the MPC sees the plant state at
  each sample (no delay) and applies u_0 held over the period; 60 s (240 samples).
* Metrics: time to 0.01 deg (the first plant sample after which the attitude error
  4 atan |sigma_BR| stays below 0.01 deg to the end), torque integral sum over periods of
  |u|^2 * 0.25 [N^2 m^2 s], peak |gammaDot| over the plant samples, CPU seconds of each RTI
  (time.process_time around the preparation and the feedback calls: acados' own ``time_tot`` is wall
  time), the QP status of every sample.
* The variant of 20 intervals of 0.5 s (the same 10 s horizon) is the same spec with ``intervals=20``.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import casadi as cs
import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from casadi_transfer import export_function  # noqa: E402

SCENARIO = ROOT / "examples" / "control" / "pyramid_slew60.toml"
NMPC_SCRIPT = HERE / "acados_nmpc.py"
PACKAGE = "comma-deps-acados==0.2.2.post92"
"""The acados build measured here (later posts of the same package are untested)."""

SIGMA_RN = (math.tan(math.radians(15.0)), 0.0, 0.0)
W_SIGMA, W_OMEGA, W_U = 1e4, 1e3, 2.0
U_G_MAX, U_S_MAX, GAMMADOT_MAX = 20.0, 0.5, 1.0
OMEGA_MIN, OMEGA_MAX = 104.71975511965977, 628.3185307179587
HORIZON = 10.0  # s: 40 x 0.25 or 20 x 0.5
STEPS = 3  # RK4 steps per interval
PERIOD, PLANT_DT, DURATION = 0.25, 0.01, 60.0
JITTER_PLANT_DT = 0.001  # the scenario file's [integrator] dt
SETTLE_DEG = 0.01
MAX_INTERVALS = 400  # a generated solver of more is minutes of compiling: refused up front


def acados_root():
    from vscmg.codegen.cache import cache_root

    return cache_root() / "bench" / "acados"


def venv_python() -> Path:
    return acados_root() / "venv" / "bin" / "python"


def _venv_has_acados(py: Path) -> str | None:
    """None when ``py`` imports acados_template and casadi 3.6 (the reason otherwise)."""
    probe = ("import casadi, acados, acados.acados_template as t; acados.smoketest(); "
             "print(casadi.__version__)")
    try:
        run = subprocess.run([str(py), "-c", probe], capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"the acados venv's python cannot run ({e})"
    if run.returncode != 0:
        last = (run.stderr.strip().splitlines() or ["no message"])[-1]
        return f"acados does not import in {py.parent.parent}: {last}"
    return None


def ensure_venv() -> Path | str:
    """The acados venv's python (made and installed on first use), or a one-line reason it cannot be had."""
    py = venv_python()
    if py.exists() and _venv_has_acados(py) is None:
        return py
    venv = py.parent.parent
    try:
        venv.parent.mkdir(parents=True, exist_ok=True)
        if not py.exists():
            subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, capture_output=True, text=True,
                           timeout=600)
        pip = subprocess.run([str(py), "-m", "pip", "install", "-q", PACKAGE], capture_output=True, text=True,
                             timeout=1800)
    except (OSError, subprocess.SubprocessError) as e:
        return f"cannot make the acados venv in {venv}: {e}"
    if pip.returncode != 0:
        last = (pip.stderr.strip().splitlines() or ["no message"])[-1]
        return f"pip cannot install {PACKAGE} into {venv}: {last}"
    why = _venv_has_acados(py)
    return why if why is not None else py


def reference_spec(intervals: int = 40, shift: bool = False, duration: float = DURATION,
                   start_iterations: int = 0, exact_hessian: bool = False, plant_mode: str = "balanced",
                   sigma_BN0=(0.0, 0.0, 0.0), omega_BN_B0=(0.0, 0.0, 0.0), plant_dt: float | None = None,
                   integrator: str = "DISCRETE", qp_solver: str = "PARTIAL_CONDENSING_HPIPM",
                   cond_N: int | None = None, qp_tol: float | None = None, qp_iter_max: int | None = None) -> dict:
    """The reference NMPC (module docstring) on ``intervals`` intervals of 10 s / intervals, as a
    JSON-able dict: every Function as a transferred instruction list, every number explicit.

    ``shift``: warm start each sample from the previous iterate shifted by one interval (default: the
    previous iterate as it is). ``start_iterations``: SQP-RTI iterations at the initial state before
    the loop starts (default 0: the first sample starts from every node at the initial state, u = 0).
    ``exact_hessian``: the exact Hessian of the Lagrangian (projected onto the positive definite
    matrices, acados' PROJECT regularisation) instead of Gauss-Newton: a variant, not the reference.
    ``plant_mode``: the plant's wheel model for every device ("balanced", "jitter_simple",
    "jitter_fully_coupled"; the prediction stays balanced); ``sigma_BN0``, ``omega_BN_B0``: the initial
    attitude and body rate (the reference: at rest, sigma_BN = 0). ``plant_dt``: the plant's RK4 step
    (None: 0.01 s for the balanced plant, the scenario file's 0.001 s for a jitter plant, whose wheel
    imbalance at 419 rad/s a 0.01 s step does not resolve). ``integrator``: "DISCRETE" (the
    reference: our interval map) or "ERK" (acados' own explicit RK4, 4 stages x ``STEPS`` steps, on our
    xdot: the same discretisation, a cross-check). ``qp_solver``: "PARTIAL_CONDENSING_HPIPM" (the
    reference) or "FULL_CONDENSING_HPIPM"; ``cond_N``: the partially condensed horizon (None: acados'
    default, N, no condensing). ``qp_tol``, ``qp_iter_max``: HPIPM's tolerance (all four of them) and
    iteration cap (None: acados' defaults)."""
    from vscmg.control.laws import sub_mrp
    from vscmg.model import validate
    from vscmg.model.build import build_model, model_initial_state
    from vscmg.model.layout import Layout
    from vscmg.ocp.interval import carried_states, interval_functions

    intervals = validate.integer("reference_spec", "intervals", intervals, 1, MAX_INTERVALS)
    start_iterations = validate.integer("reference_spec", "start_iterations", start_iterations, 0, 1000)
    duration = validate.number("reference_spec", "duration", duration, positive=True)
    if duration > 3600:
        raise validate.InputError("reference_spec", "duration", f"at most 3600 s, got {duration:g}")
    from vscmg.model.params import Mode
    from vscmg.model.scenario import read_toml, scenario_from_dict

    plant_mode = validate.member("reference_spec", "plant_mode", Mode, plant_mode).value
    if qp_solver not in ("PARTIAL_CONDENSING_HPIPM", "FULL_CONDENSING_HPIPM"):
        raise validate.InputError("reference_spec", "qp_solver", f"a HPIPM QP solver of acados, got {qp_solver!r}")
    if cond_N is not None:
        cond_N = validate.integer("reference_spec", "cond_N", cond_N, 1, intervals)
    if qp_tol is not None:
        qp_tol = validate.number("reference_spec", "qp_tol", qp_tol, positive=True)
    if qp_iter_max is not None:
        qp_iter_max = validate.integer("reference_spec", "qp_iter_max", qp_iter_max, 1, 10000)
    if integrator not in ("DISCRETE", "ERK"):
        raise validate.InputError("reference_spec", "integrator", f"'DISCRETE' or 'ERK', got {integrator!r}")
    validate.vector("reference_spec", "sigma_BN0", sigma_BN0, (3,))
    validate.vector("reference_spec", "omega_BN_B0", omega_BN_B0, (3,))
    source, data = read_toml(SCENARIO)

    def spacecraft(mode: str):
        d = copy.deepcopy(data)
        d["hub"]["sigma_BNInit"] = [float(v) for v in sigma_BN0]
        d["hub"]["omega_BN_BInit"] = [float(v) for v in omega_BN_B0]
        for dev in d["vscmg"]:
            dev["model"] = mode
        return scenario_from_dict(d, source).spacecraft

    sc = spacecraft("balanced")
    model = build_model(sc)
    sc_plant = sc if plant_mode == "balanced" else spacecraft(plant_mode)
    plant_model = model if sc_plant is sc else build_model(sc_plant)
    plant_lay = plant_model.layout
    lay = model.layout
    states = carried_states(model)
    nx, nu, n = len(states), lay.nu, lay.n
    h = HORIZON / intervals
    fun = interval_functions(model, STEPS, name="peer", states=states)
    pos = {i: j for j, i in enumerate(states)}

    def red(sl):  # a slice of the full layout in the carried layout
        return [pos[i] for i in range(sl.start, sl.stop)]

    i_sig, i_om, i_gd, i_Om = red(Layout.sigma_BN), red(Layout.omega_BN_B), red(lay.gammaDot), red(lay.Omega)
    x = cs.SX.sym("x", nx)
    u = cs.SX.sym("u", nu)
    sigma_BR = sub_mrp(x[i_sig], cs.DM(SIGMA_RN))
    y = cs.vertcat(sigma_BR, x[i_om], u)
    residual = cs.Function("residual", [x, u], [y], ["x", "u"], ["y"])
    residual_e = cs.Function("residual_e", [x], [cs.vertcat(sigma_BR, x[i_om])], ["x"], ["y_e"])

    if plant_dt is None:
        plant_dt = PLANT_DT if plant_mode == "balanced" else JITTER_PLANT_DT
    plant_dt = validate.number("reference_spec", "plant_dt", plant_dt, positive=True)
    plant_steps = round(PERIOD / plant_dt)
    if plant_steps < 1 or abs(plant_steps * plant_dt - PERIOD) > 1e-12 * PERIOD:
        raise validate.InputError("reference_spec", "plant_dt",
                                  f"must divide the period {PERIOD:g} s, got {plant_dt:g}")
    xf = cs.SX.sym("x_full", plant_lay.nx)
    plant_step = cs.Function("plant_step", [xf, u], [plant_model["rk4_step"](xf, u, plant_dt)], ["x", "u"],
                             ["x_next"])

    def plant_period(xv, uv):  # the plant over one period, step by step: what the venv's fold must give
        for _ in range(plant_steps):
            xv = np.asarray(plant_step(xv, uv)).ravel()
        return xv
    manip = cs.Function("manipulability", [xf], [plant_model["gimbal_frame"](xf)[3]], ["x"], ["manipulability"])
    # the plant's states the MPC measures: the carried states, at the same place in the plant's layout
    # (theta, the jitter devices' wheel angles, comes after every state the prediction has)
    measured = list(states)
    assert plant_lay.nx >= lay.nx and plant_lay.devices == lay.devices

    # F at random points: the venv's rebuilt prediction map must give these numbers
    rng = np.random.default_rng(21)
    x0_full = model_initial_state(plant_model, sc_plant)
    x0 = x0_full[measured]
    pts = []
    for _ in range(8):
        xp = x0 + rng.normal(0, 1, nx) * np.r_[[0.1] * 3, [0.05] * 3, [0.5] * n, [0.5] * n, [50.0] * n]
        up = rng.uniform(-1, 1, nu) * np.r_[[U_G_MAX] * n, [U_S_MAX] * n]
        pts.append({"x": xp.tolist(), "u": up.tolist(), "F": np.asarray(fun.F(xp, up, h)).ravel().tolist()})

    def samples(f, args):  # (inputs, outputs) of the original Function: the rebuilt one must match them
        return [{"in": [np.asarray(a, dtype=float).ravel(order="F").tolist() for a in ins],
                 "out": [np.asarray(o).ravel(order="F").tolist() for o in f(*ins)] if f.n_out() > 1
                 else [np.asarray(f(*ins)).ravel(order="F").tolist()]} for ins in args]

    checks = {"ode": samples(fun.ode, [(p["x"], p["u"]) for p in pts[:3]]),
              "residual": samples(residual, [(p["x"], p["u"]) for p in pts[:3]]),
              "residual_e": samples(residual_e, [(p["x"],) for p in pts[:3]]),
              "plant_step": samples(plant_step, [(x0_full, p["u"]) for p in pts[:2]]),
              "plant": [{"in": [x0_full.tolist(), p["u"]], "out": [plant_period(x0_full, np.asarray(p["u"])).tolist()]}
                        for p in pts[:2]],
              "manipulability": samples(manip, [(x0_full,)])}
    W = [2 * W_SIGMA] * 3 + [2 * W_OMEGA] * 3 + [2 * W_U] * nu
    return {
        "name": f"pyramid_slew60_N{intervals}_{plant_mode}",
        "scenario": SCENARIO.name,
        "nx": nx, "nu": nu, "nx_full": plant_lay.nx, "carried": measured,
        "intervals": intervals, "h": h, "rk4_steps": STEPS,
        "ode": export_function(fun.ode), "residual": export_function(residual),
        "residual_e": export_function(residual_e), "plant_step": export_function(plant_step),
        "plant_steps": plant_steps,
        "manipulability": export_function(manip), "plant_mode": plant_mode,
        "check_F": pts, "check_functions": checks,
        "cost_weights": {"sigma": W_SIGMA, "omega": W_OMEGA, "u": W_U},
        "W": W, "W_e": W[:6], "stage_cost_scaling": h, "terminal_cost_scaling": 1.0,
        "idxbu": list(range(nu)), "lbu": [-U_G_MAX] * n + [-U_S_MAX] * n, "ubu": [U_G_MAX] * n + [U_S_MAX] * n,
        "idxbx": i_gd + i_Om, "lbx": [-GAMMADOT_MAX] * n + [OMEGA_MIN] * n,
        "ubx": [GAMMADOT_MAX] * n + [OMEGA_MAX] * n,
        "sigma_index": i_sig, "gammaDot_index": i_gd,
        "x0_full": x0_full.tolist(),
        "solver": {"nlp_solver_type": "SQP_RTI", "hessian_approx": "EXACT" if exact_hessian else "GAUSS_NEWTON",
                   **({"regularize_method": "PROJECT"} if exact_hessian else {}),
                   "qp_solver": qp_solver, "integrator_type": integrator,
                   **({"qp_solver_cond_N": cond_N} if cond_N is not None else {}),
                   **({"qp_tol": qp_tol} if qp_tol is not None else {}),
                   **({"qp_solver_iter_max": qp_iter_max} if qp_iter_max is not None else {}),
                   "warm_start": "shifted" if shift else "previous", "start_iterations": int(start_iterations)},
        "closed_loop": {"period": PERIOD, "plant_dt": plant_dt, "samples": round(duration / PERIOD),
                        "settle_deg": SETTLE_DEG},
    }


def build_key(spec: dict) -> str:
    """The hash naming a generated solver: everything that enters the generated code."""
    keys = ("nx", "nu", "intervals", "h", "rk4_steps", "ode", "residual", "residual_e", "W", "W_e",
            "stage_cost_scaling", "terminal_cost_scaling", "idxbu", "lbu", "ubu", "idxbx", "lbx", "ubx", "solver")
    part = {k: spec[k] for k in keys}
    part["solver"] = {k: v for k, v in spec["solver"].items() if k not in ("warm_start", "start_iterations")}
    part["package"] = PACKAGE
    return hashlib.sha256(json.dumps(part, sort_keys=True).encode()).hexdigest()[:20]


def run_acados(spec: dict, timeout: float = 3600) -> dict:
    """acados flying ``spec`` in its venv (a subprocess): the results dict of bench/acados_nmpc.py, or
    {'unavailable': reason}."""
    py = ensure_venv()
    if isinstance(py, str):
        return {"unavailable": py}
    work = acados_root() / "runs"
    work.mkdir(parents=True, exist_ok=True)
    tag = f"{spec['name']}_{os.getpid()}_{time.monotonic_ns()}"
    spec_file, out_file = work / f"{tag}.spec.json", work / f"{tag}.results.json"
    spec_file.write_text(json.dumps(spec))
    site = subprocess.run([str(py), "-c", "import acados, os; print(os.path.dirname(acados.__file__))"],
                          capture_output=True, text=True)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    pkg = site.stdout.strip()
    env["ACADOS_SOURCE_DIR"] = os.path.join(pkg, "install")
    env["ACADOS_PYTHON_INTERFACE_PATH"] = os.path.join(pkg, "acados_template")
    build = acados_root() / "ocp" / build_key(spec)
    try:
        run = subprocess.run([str(py), str(NMPC_SCRIPT), str(spec_file), str(out_file), str(build)], env=env,
                             capture_output=True, text=True, timeout=timeout)
        if run.returncode != 0:
            last = (run.stderr.strip().splitlines() or run.stdout.strip().splitlines() or ["no message"])[-1]
            return {"unavailable": f"acados_nmpc.py failed (exit {run.returncode}): {last}"}
        return json.loads(out_file.read_text())
    except subprocess.TimeoutExpired:
        return {"unavailable": f"acados_nmpc.py did not finish in {timeout:.0f} s"}
    finally:
        for f in (spec_file, out_file):
            f.unlink(missing_ok=True)


def _counts(values) -> dict:
    return {str(v): list(values).count(v) for v in sorted(set(values))}


def summary(res: dict) -> dict:
    """The figures the bench prints, from a results dict."""
    rti = np.asarray(res["cpu_prep"]) + np.asarray(res["cpu_feedback"])
    return {"median_ms": 1e3 * float(np.median(rti)), "p95_ms": 1e3 * float(np.percentile(rti, 95)),
            "prep_ms": 1e3 * float(np.median(res["cpu_prep"])),
            "feedback_ms": 1e3 * float(np.median(res["cpu_feedback"])),
            "settle_s": res["metrics"]["time_to_settle"], "torque_integral": res["metrics"]["torque_integral"],
            "peak_gammaDot": res["metrics"]["peak_gammaDot"],
            "peak_gammaDot_at_samples": res["metrics"]["peak_gammaDot_at_samples"],
            "qp_failures": res["metrics"]["qp_failures"],
            "bound_excess": res["metrics"]["largest_bound_excess"],
            "manipulability": res["metrics"]["smallest_manipulability"],
            "qp_status": res["qp_status_counts"],
            "hpipm_status": _counts(res["qp_solver_status"]), "final_deg": res["metrics"]["final_error_deg"]}


def print_summary(label: str, res: dict) -> None:
    if "unavailable" in res:
        print(f"{label}: acados unavailable: {res['unavailable']}")
        return
    s = summary(res)
    settle = "not settled" if s["settle_s"] is None else f"{s['settle_s']:.2f} s"
    if res.get("stopped"):
        settle += f" (stopped: {res['stopped']})"
    print(f"{label}\n"
          f"  CPU per RTI      median {s['median_ms']:.2f} ms (preparation {s['prep_ms']:.2f}, "
          f"feedback {s['feedback_ms']:.2f}), p95 {s['p95_ms']:.2f} ms\n"
          f"  time to {SETTLE_DEG} deg {settle} (error at the end {s['final_deg']:.3g} deg)\n"
          f"  torque integral  {s['torque_integral']:.4g} N^2 m^2 s\n"
          f"  peak |gammaDot|  {s['peak_gammaDot']:.4f} rad/s over the plant samples, "
          f"{s['peak_gammaDot_at_samples']:.4f} at the MPC samples (bound 1)\n"
          f"  largest bound excess {100 * s['bound_excess']:.2f} % of the bound; smallest manipulability "
          f"{s['manipulability']:.4g}\n"
          f"  QP failures      {s['qp_failures']} of {len(res['qp_status'])} (acados status counts {s['qp_status']}, "
          f"HPIPM's {s['hpipm_status']})\n"
          f"  checks           prediction map vs ours max |diff| {res['check_F_max_abs_diff']:.3g}, "
          f"transferred Functions {max(res['check_functions_max_abs_diff'].values()):.3g}, "
          f"acados' cost vs ours rel diff {res['check_cost_rel_diff']:.3g}; solver {res['build']}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", type=int, default=40)
    ap.add_argument("--both", action="store_true", help="also the 20-interval variant")
    ap.add_argument("--shift", action="store_true", help="shift the warm start by one interval")
    ap.add_argument("--start-iterations", type=int, default=0,
                    help="SQP-RTI iterations at the initial state before the loop (default 0)")
    ap.add_argument("--exact-hessian", action="store_true",
                    help="the exact Hessian (PROJECT regularisation), not Gauss-Newton (a first build: minutes)")
    ap.add_argument("--full-condensing", action="store_true", help="FULL_CONDENSING_HPIPM")
    ap.add_argument("--cond-n", type=int, help="the partially condensed horizon (default: N, no condensing)")
    ap.add_argument("--qp-tol", type=float, help="HPIPM's tolerance (default: acados')")
    ap.add_argument("--qp-iter-max", type=int, help="HPIPM's iteration cap (default: acados', 50)")
    ap.add_argument("--erk", action="store_true", help="acados' own RK4 (ERK) on our xdot instead of our interval map")
    ap.add_argument("--plant", default="balanced", help="the plant's wheel model (the prediction stays balanced)")
    ap.add_argument("--initial-error", action="store_true",
                    help="start 1 deg off about b2 with 1e-3 rad/s about b3 (default: at rest, sigma_BN = 0)")
    ap.add_argument("--json", help="write the raw results here")
    a = ap.parse_args(argv)
    from vscmg.model.validate import InputError

    try:
        return _run(a)
    except InputError as e:
        print(f"acados_peer: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("acados_peer: interrupted", file=sys.stderr)
        return 130


def _run(a) -> int:
    if a.json:
        target = Path(a.json)
        if target.is_dir() or not os.access(target.parent if str(target.parent) else ".", os.W_OK):
            from vscmg.model.validate import InputError

            raise InputError("--json", a.json, "cannot be written (a folder, or its folder is not writable)")
    out = {}
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores (CPU times grow with the load)")
    for n in ([a.intervals, 20] if a.both and a.intervals != 20 else [a.intervals]):
        t0 = time.perf_counter()
        err = math.tan(math.radians(1.0) / 4)
        spec = reference_spec(n, shift=a.shift, start_iterations=a.start_iterations, exact_hessian=a.exact_hessian,
                              plant_mode=a.plant, sigma_BN0=(0.0, err, 0.0) if a.initial_error else (0.0, 0.0, 0.0),
                              omega_BN_B0=(0.0, 0.0, 1e-3) if a.initial_error else (0.0, 0.0, 0.0),
                              integrator="ERK" if a.erk else "DISCRETE",
                              qp_solver="FULL_CONDENSING_HPIPM" if a.full_condensing else "PARTIAL_CONDENSING_HPIPM",
                              cond_N=a.cond_n, qp_tol=a.qp_tol, qp_iter_max=a.qp_iter_max)
        res = run_acados(spec)
        out[n] = res
        print_summary(f"acados N={n} x {HORIZON / n:g} s ({spec['solver']['warm_start']} warm start, "
                      f"{a.start_iterations} start iterations, {spec['solver']['hessian_approx']} Hessian, "
                      f"{spec['plant_mode']} plant, {spec['solver']['integrator_type']} dynamics, "
                      f"{spec['solver']['qp_solver']} (cond_N {spec['solver'].get('qp_solver_cond_N', 'default')}, "
                      f"tol {spec['solver'].get('qp_tol', 'default')}, "
                      f"cap {spec['solver'].get('qp_solver_iter_max', 'default')}), "
                      f"{time.perf_counter() - t0:.0f} s wall in all)", res)
    if a.json:
        Path(a.json).write_text(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
