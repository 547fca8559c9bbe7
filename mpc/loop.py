"""The closed loop through the onboard MPC: the scenario's model flown with the MPC in the loop.

Every MPC period (``[mpc] period``, a whole number of integrator steps) the MPC samples the state with
the FSW chain's rules (``vscmg.control.schedule``: which steps each command is held over, both
schedules; the devices one dynamics step stale unless ``sampling = "synchronous"``), makes one call
(:meth:`vscmg.mpc.nlp.MpcFunctions.step`) and the torques it returns are held over the RK4 steps of
the model's ``rk4_step`` until the next call (the model conditions them once per step, as Basilisk's
effector does). The first call starts from the warm-up plan (``warmup_iterations`` SQP iterations from
the sampled start), or from a plan made on the ground (``warm_start``: :mod:`vscmg.mpc.plan`). The
plant is the scenario's model in its own modes; the MPC predicts with the balanced one.

Every call of the MPC and every hold runs on a worker thread that the loop waits for
(:mod:`vscmg.codegen.calls`): SIGINT and SIGTERM stop the run at once, mid-call (the warm-up takes
seconds), and each call's CPU time is its own thread's.

Every figure of the result is computed from the flown fine-step trajectory (every RK4 step), not from
the MPC's nodes: the attitude error, the time to 0.01 deg, the peak gimbal rate, the wheel speed band,
the smallest manipulability and each bound's excess.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as cs
import numpy as np

from vscmg.codegen import Backend, compile_functions, resolve_backend
from vscmg.codegen.calls import interruptible, timed_call
from vscmg.codegen.cache import sources_digest
from vscmg.control.schedule import ticks
from vscmg.model.build import Model, build_model, model_initial_state
from vscmg.model.control_table import Sampling
from vscmg.model.params import Scenario
from vscmg.ocp.problem import manipulability_along
from vscmg.sim.closed_loop import attitude_error_deg
from vscmg.sim.simulator import NonFiniteState, SimResult, energy_dict

from .nlp import STATUS, MpcFunctions
from .plan import GroundPlan, first_plan, without_warm_start

SETTLED_DEG = 0.01
"""[deg] the attitude error the result's settling time is measured to."""


@dataclass
class MpcResult(SimResult):
    """A run through the MPC: the logged states (SimResult, at the start of every hold and the end) and,
    per MPC call, its time, torques, status and numbers; the figures of the flown fine-step trajectory."""

    mpc_t: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (K,) call times
    mpc: dict[str, np.ndarray] = field(default_factory=dict)  # u (K, nu), status, mu, infeasibility, cost,
    # qp_iterations, cpu_s
    flown: dict[str, float] = field(default_factory=dict)  # figures of the fine-step trajectory
    sigma_BR_final: np.ndarray = field(default_factory=lambda: np.zeros(3))
    first_plan: dict = field(default_factory=lambda: {"from": "warm-up", "cost": None})  # GroundPlan.summary()

    def summary(self) -> dict:
        out = super().summary()
        st = self.mpc["status"].astype(int)
        out["sigma_BR"] = self.sigma_BR_final.tolist()
        out["mpc"] = {
            "calls": int(st.size), **{name: int(np.sum(st == i)) for i, name in enumerate(STATUS)},
            "cpu_ms_median": float(1e3 * np.median(self.mpc["cpu_s"])) if st.size else 0.0,
            "cpu_ms_max": float(1e3 * np.max(self.mpc["cpu_s"])) if st.size else 0.0,
            "qp_iterations_median": float(np.median(self.mpc["qp_iterations"])) if st.size else 0.0,
            "qp_iterations_max": int(np.max(self.mpc["qp_iterations"])) if st.size else 0,
            "first_plan": self.first_plan,
        }
        out.update(self.flown)
        return out

    def columns(self) -> tuple[list[str], np.ndarray]:
        names, table = super().columns()
        n = self.layout.n
        cn = [f"u_g[{i}]" for i in range(n)] + [f"u_s[{i}]" for i in range(n)] + ["mpc_status"]
        rows = np.full((table.shape[0], len(cn)), np.nan)
        k = np.searchsorted(self.mpc_t, self.t + 1e-12, side="right") - 1  # the call held from each row
        ok = (k >= 0) & (np.arange(table.shape[0]) < table.shape[0] - 1)
        rows[ok, :2 * n] = self.mpc["u"][k[ok]]
        rows[ok, 2 * n] = self.mpc["status"][k[ok]]
        return names + cn, np.hstack([table, rows])

    def extra_arrays(self) -> dict[str, np.ndarray]:
        return {"mpc_t": self.mpc_t, **{f"mpc_{k}": v for k, v in self.mpc.items()}}


class MpcLoop:
    """Flies a scenario's ``[mpc]`` on its model. ``compiled``: the MPC's step and warm-up are generated
    as C and compiled (cached), and the plant is the compiled model; otherwise both run on the CasADi VM."""

    def __init__(self, scenario: Scenario, compiled: bool = False, notice=None, cache_dir=None):
        if scenario.mpc is None:
            raise ValueError(f"{scenario.source} has no [mpc] table")
        self.scenario, self.cfg = scenario, scenario.mpc
        self.functions = MpcFunctions(scenario.spacecraft, self.cfg)
        plant = build_model(scenario.spacecraft)
        if compiled:
            from vscmg.codegen import compile_model

            plant = compile_model(plant, jacobians=False, notice=notice)
        self.plant: Model = plant
        self.dt = scenario.integrator.dt
        self.compile_seconds = 0.0
        # before any compile: a plan file is checked, a ground slew solved (vscmg.mpc.plan)
        self.first_plan: GroundPlan | None = first_plan(
            scenario, self.functions, Backend.COMPILED if compiled else Backend.CASADI, notice)
        self._step, self._warm = self.functions.step(), self.functions.warm_up()
        if compiled:
            self._compile(notice, cache_dir)
        self._holds: dict[int, cs.Function] = {}

    def _compile(self, notice, cache_dir) -> None:
        f = self.functions
        name = f"mpc_{self.tag()}"
        step, warm = self._step, self._warm
        lib = compile_functions(lambda: [_renamed(step, f"{name}_step"), _renamed(warm, f"{name}_warm")],
                                name, cache_dir, notice=notice, folder="mpc", what="the MPC's step and warm-up",
                                depends_on={"kind": "mpc", "config": repr(without_warm_start(self.cfg)),
                                            "prediction": f.model.hash, "sources": _sources_digest()},
                                names=[f"{name}_step", f"{name}_warm"])
        self._step, self._warm = lib.functions[f"{name}_step"], lib.functions[f"{name}_warm"]
        self.compile_seconds = lib.seconds

    def tag(self) -> str:
        """A name unique to this MPC: its configuration and its prediction model (whose Functions do not
        depend on the initial state, so a new start reuses the compiled MPC)."""
        h = hashlib.sha256(repr((without_warm_start(self.cfg), self.functions.model.hash)).encode())
        return h.hexdigest()[:16]

    def hold(self, steps: int) -> cs.Function:
        """(x, u) -> (the states after each of ``steps`` RK4 steps (nx x steps), the energy figures at
        the end)."""
        if steps not in self._holds:
            x, u = cs.MX.sym("x", self.plant.layout.nx), cs.MX.sym("u", self.plant.layout.nu)
            extra = self.plant.extra_args()
            one = cs.Function("mpc_plant_step", [x, u], [self.plant["rk4_step"](x, u, self.dt, *extra)])
            X = one.mapaccum("mpc_plant_hold", steps)(x, u)
            E = cs.vertcat(*self.plant["energy"](X[:, -1], *extra))
            self._holds[steps] = cs.Function(f"mpc_hold_{steps}", [x, u], [X, E])
        return self._holds[steps]

    def measure(self, x: np.ndarray, x_dev: np.ndarray) -> np.ndarray:
        """The MPC's sample: the hub of ``x`` and the devices of ``x_dev`` (``sampling = "synchronous"``:
        of ``x``), as the prediction state."""
        lay = self.plant.layout
        dev = x[lay.devices] if self.cfg.sampling is Sampling.SYNCHRONOUS else x_dev
        full = np.concatenate([x[:lay.devices.start], dev])  # the balanced layout: hub, then the devices
        return self.functions.prediction_state(full)

    def run(self, log_every: int = 1, progress=None) -> MpcResult:
        sc, lay, cfg = self.scenario, self.plant.layout, self.cfg
        n_steps = sc.integrator.steps
        tk = ticks(cfg, n_steps)
        x = model_initial_state(self.plant, sc.spacecraft)
        x_dev = x[lay.devices].copy()
        log = {k: [] for k in ("u", "status", "mu", "infeasibility", "cost", "qp_iterations", "cpu_s")}
        rows_t, rows_x, energies = [0], [x.copy()], []
        figures = FlownFigures(lay, cfg, sc.spacecraft, self.dt)
        figures.add(x[None, :], 0)
        E0 = np.concatenate([np.ravel(np.array(v, dtype=float)) for v in self.plant["energy"](x, *self.plant.extra_args())])
        energies.append(E0)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        X = U = Y = None
        for call, t in enumerate(tk):
            xm = self.measure(x, x_dev)
            cpu = 0.0
            if X is None and self.first_plan is not None:  # a plan from the ground: no warm-up
                X, U, Y = self.first_plan.X, self.first_plan.U, self.first_plan.Y
            elif X is None:
                (X, U, Y), cpu = timed_call(self._warm, xm)
            out, c = timed_call(self._step, xm, X, U, call, Y)
            log["cpu_s"].append(cpu + c)
            u = np.array(out[0], dtype=float).ravel()
            X, U, Y = out[1], out[2], out[10]
            for key, v in zip(("status", "mu", "infeasibility", "cost"), out[3:7]):
                log[key].append(float(v))
            log["qp_iterations"].append(float(out[9]))
            log["u"].append(u)
            if t.hold_steps == 0:
                continue
            Xs, E = interruptible(self.hold(t.hold_steps), x, u)
            Xs = np.array(Xs, dtype=float)
            bad = ~np.all(np.isfinite(Xs), axis=0)
            if bad.any():
                j = int(np.argmax(bad))
                raise NonFiniteState(t.start + j + 1, (t.start + j + 1) * self.dt, Xs[:, j], lay.state_names())
            x_dev = (Xs[:, -2] if t.hold_steps >= 2 else x)[lay.devices].copy()
            x = Xs[:, -1].copy()
            figures.add(Xs.T, t.start + 1)
            figures.hold(u, t.hold_steps)
            rows_t.append(t.start + t.hold_steps)
            rows_x.append(x.copy())
            energies.append(np.ravel(np.array(E, dtype=float)))
            if progress is not None:
                progress(t.hold_steps)
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        sel = _subsample(len(rows_t), log_every)
        res = MpcResult(lay, np.array(rows_t, dtype=float)[sel] * self.dt, np.array(rows_x)[sel],
                        energy_dict(np.array(energies)[sel]), n_steps, self.dt, wall,
                        mpc_t=np.array([t.start for t in tk], dtype=float) * self.dt,
                        mpc={k: np.array(v, dtype=float) for k, v in log.items()})
        res.sigma_BR_final = _sigma_BR(x[lay.sigma_BN], cfg.sigma_RN)
        res.flown = figures.result(n_steps)
        if self.first_plan is not None:
            res.first_plan = self.first_plan.summary()
        res.meta["scenario"] = sc.source
        res.meta["cpu_s"] = cpu
        return res


def _renamed(f: cs.Function, name: str) -> cs.Function:
    """``f`` under another name (the library's symbols are unique to the MPC)."""
    ins = f.mx_in()
    return cs.Function(name, ins, f.call(ins), f.name_in(), f.name_out())


def _sigma_BR(sigma_BN, sigma_RN) -> np.ndarray:
    from vscmg.control.laws import sub_mrp

    return np.array(cs.evalf(sub_mrp(cs.DM(np.asarray(sigma_BN, dtype=float)), cs.DM(sigma_RN))), dtype=float).ravel()


class FlownFigures:
    """The figures users compare, accumulated over every RK4 step of the flight (memory bounded by one
    hold): the attitude error and when it last exceeded :data:`SETTLED_DEG`, the peak gimbal rate, the
    wheel speed range, the smallest manipulability, the torque integral and each bound's excess."""

    def __init__(self, lay, cfg, sc, dt: float):
        from vscmg.control.laws import sub_mrp

        self.lay, self.cfg, self.dt = lay, cfg, dt
        self.sc = _balanced(sc)
        s = cs.SX.sym("s", 3)
        self._err = cs.Function("attitude_error", [s], [sub_mrp(s, cs.DM(cfg.sigma_RN))])
        self.last_above, self.err_peak, self.err_final = -1, 0.0, 0.0
        self.gd_peak, self.Om_lo, self.Om_hi, self.manip_min = 0.0, np.inf, -np.inf, np.inf
        self.torque, self.u_g_peak, self.u_s_peak = 0.0, 0.0, 0.0

    def add(self, X: np.ndarray, first_step: int) -> None:
        """The states after the steps first_step, first_step + 1, ... (rows of X)."""
        lay = self.lay
        err = attitude_error_deg(np.array(self._err.map(X.shape[0])(X[:, lay.sigma_BN].T), dtype=float).T)
        above = np.nonzero(err > SETTLED_DEG)[0]
        if above.size:
            self.last_above = first_step + int(above[-1])
        self.err_peak, self.err_final = max(self.err_peak, float(err.max())), float(err[-1])
        self.gd_peak = max(self.gd_peak, float(np.abs(X[:, lay.gammaDot]).max()))
        Om = X[:, lay.Omega]
        self.Om_lo, self.Om_hi = min(self.Om_lo, float(Om.min())), max(self.Om_hi, float(Om.max()))
        self.manip_min = min(self.manip_min, float(manipulability_along(X, self.sc).min()))

    def hold(self, u: np.ndarray, steps: int) -> None:
        n = self.lay.n
        self.torque += steps * self.dt * float(np.sum(u ** 2))
        self.u_g_peak = max(self.u_g_peak, float(np.abs(u[:n]).max()))
        self.u_s_peak = max(self.u_s_peak, float(np.abs(u[n:]).max()))

    def result(self, n_steps: int) -> dict:
        cfg = self.cfg
        settled = (0.0 if self.last_above < 0 else
                   None if self.last_above >= n_steps else float((self.last_above + 1) * self.dt))
        excess = {
            "gammaDot": max(0.0, self.gd_peak / cfg.gammaDot_max - 1),
            "Omega_min": max(0.0, (cfg.Omega_min - self.Om_lo) / abs(cfg.Omega_min)) if cfg.Omega_min else 0.0,
            "Omega_max": max(0.0, (self.Om_hi - cfg.Omega_max) / abs(cfg.Omega_max)),
            "u_g": max(0.0, self.u_g_peak / cfg.u_g_max - 1),
            "u_s": max(0.0, self.u_s_peak / cfg.u_s_max - 1),
        }
        if cfg.manipulability_min is not None:
            excess["manipulability"] = max(0.0, 1 - self.manip_min / cfg.manipulability_min)
        return {"attitude_error_deg": {"final": self.err_final, "peak": self.err_peak},
                "settled_s": settled, "torque_integral": self.torque, "peak_gammaDot": self.gd_peak,
                "Omega_range": [self.Om_lo, self.Om_hi], "manipulability_min": self.manip_min,
                "bound_excess": excess}


def _balanced(sc):
    from .nlp import prediction_spacecraft

    return prediction_spacecraft(sc)


def _subsample(rows: int, every: int) -> np.ndarray:
    sel = list(range(0, rows - 1, every)) + [rows - 1]
    return np.array(sorted(set(sel)))


def _sources_digest() -> str:
    """Digest of the sources that write the MPC's Functions: its problem and QP solver, the prediction's
    ODE and path samples, and the attitude error (the model's own Functions are in its hash)."""
    import vscmg.control.laws
    import vscmg.ocp.interval
    import vscmg.ocp.path

    from . import nlp, qp

    return sources_digest([Path(m.__file__).resolve() for m in (nlp, qp, vscmg.ocp.interval, vscmg.ocp.path,
                                                                vscmg.control.laws)])


def simulate_mpc(scenario: Scenario, backend=None, log_every: int = 1, notice=None, progress=None) -> MpcResult:
    """Fly ``scenario``'s ``[mpc]``: on compiled C (the default when a compiler is found) or the VM."""
    backend = resolve_backend(backend or Backend.AUTO)
    loop = MpcLoop(scenario, compiled=backend is Backend.COMPILED, notice=notice)
    res = loop.run(log_every, progress)
    res.backend = backend
    return res
