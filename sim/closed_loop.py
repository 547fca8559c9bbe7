"""Closed-loop simulation: Basilisk's VSCMG FSW chain (``vscmg.control``) flying the model.

The FSW runs every ``fsw_dt``; its commands are held over the RK4 steps between (the model's
``rk4_step`` conditions them once per step, as the effector does). Python never loops per step or per
FSW period: one FSW period (sample, laws, hold, RK4 steps) is one Function
(:func:`vscmg.control.period_function`), ``mapaccum``-ed over blocks of periods. The hold intervals and
samples follow the scenario's ``schedule`` exactly (:mod:`vscmg.control.schedule`).

States are logged at the start of each hold interval and at the end; the FSW's outputs (commands,
torque request, steering delta and W_s, the samples it saw) once per FSW call.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as cs
import numpy as np

from vscmg.control import LOG_NAMES, chain_numbers, fsw_chain, period_function
from vscmg.control.chain import log_sizes
from vscmg.control.laws import guidance
from vscmg.control.schedule import runs, ticks
from vscmg.model.build import Model, model_initial_state
from vscmg.model.params import Scenario

from vscmg.model.files import check_output_path, write_results
from .simulator import NonFiniteState, SimResult, energy_dict, progress_bar

STEPS_PER_CALL = 4000
"""RK4 steps per Python call (a block of FSW periods); keeps the call overhead negligible."""


def attitude_error_deg(sigma_BR: np.ndarray) -> np.ndarray:
    """The principal rotation angle of an MRP, 4 atan|sigma|, in degrees (rows of sigma_BR)."""
    return np.degrees(4 * np.arctan(np.linalg.norm(np.atleast_2d(sigma_BR), axis=1)))


@dataclass
class ClosedLoopResult(SimResult):
    """A closed-loop run: the logged states (SimResult) and the FSW's outputs at each of its calls."""

    fsw_t: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (F,) FSW call times t_k
    fsw: dict[str, np.ndarray] = field(default_factory=dict)  # LOG_NAMES and "z" -> (F, size)
    row_tick: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # per logged row: FSW call held from it, -1: none
    sigma_BR_final: np.ndarray = field(default_factory=lambda: np.zeros(3))
    peak_gammaDot: float = 0.0  # max |gammaDot| over the states at every hold interval's start and the end

    def summary(self) -> dict:
        out = super().summary()
        n = self.layout.n
        u = self.fsw["u"]
        err = attitude_error_deg(self.fsw["sigma_BR"])
        final = float(attitude_error_deg(self.sigma_BR_final)[0])
        out["sigma_BR"] = self.sigma_BR_final.tolist()
        out["attitude_error_deg"] = {"final": final, "peak": float(max(err.max(), final))}
        out["peak_gimbal_torque"] = float(np.abs(u[:, :n]).max())
        out["peak_wheel_torque"] = float(np.abs(u[:, n:]).max())
        out["peak_gammaDot"] = self.peak_gammaDot
        out["fsw_steps"] = int(self.fsw_t.size)
        return out

    def command_columns(self) -> tuple[list[str], np.ndarray]:
        """Per logged row, the FSW output held from that row's time (NaN where none is)."""
        n = self.layout.n
        names = [f"u_g[{i}]" for i in range(n)] + [f"u_s[{i}]" for i in range(n)] + ["delta"]
        names += [f"W_s[{i}]" for i in range(n)]
        table = np.hstack([self.fsw["u"], self.fsw["delta"], self.fsw["W_s"]])
        rows = np.full((self.row_tick.size, table.shape[1]), np.nan)
        ok = self.row_tick >= 0
        rows[ok] = table[self.row_tick[ok]]
        return names, rows

    def extra_arrays(self) -> dict[str, np.ndarray]:
        """For the .npz output: every FSW call's time (fsw_t) and outputs (fsw_<name>), and the
        per-row commands (u, delta, W_s held from each logged row, NaN where none is)."""
        out = {"fsw_t": self.fsw_t, **{f"fsw_{k}": v for k, v in self.fsw.items()}}
        names, rows = self.command_columns()
        n = self.layout.n
        out.update({"u": rows[:, :2 * n], "delta": rows[:, 2 * n], "W_s": rows[:, 2 * n + 1:]})
        return out

    def columns(self) -> tuple[list[str], np.ndarray]:
        names, table = super().columns()
        cn, ct = self.command_columns()
        return names + cn, np.hstack([table, ct])


def _blocks_of(count: int, largest: int) -> list[int]:
    """``count`` periods as calls of power-of-two blocks (``largest`` a power of two): few distinct
    Functions, however the run is cut."""
    out = []
    while count:
        b = largest
        while b > count:
            b //= 2
        out.append(b)
        count -= b
    return out


class ClosedLoop:
    """Flies a scenario's ``[control]`` chain on a model.

    ``compiled=True`` (the model must be the symbolic one): the period Functions and their blocks are
    generated as C with the model's RK4 step inside and compiled into one cached library, so a whole
    block of FSW periods (laws, hold, RK4 steps) runs in C. Otherwise they call the model's Functions
    (symbolic, or a compiled model's) through the CasADi VM.
    """

    def __init__(self, model: Model, scenario: Scenario, compiled: bool = False):
        if scenario.control is None:
            raise ValueError(f"{scenario.source} has no [control] table")
        if compiled and model.library is not None:
            raise ValueError("compiled=True needs the symbolic model (it generates the closed-loop C itself)")
        self.model, self.scenario, self.ctrl = model, scenario, scenario.control
        self.compiled = compiled
        sc = scenario.spacecraft
        self.x0 = model_initial_state(model, sc)
        self.numbers = chain_numbers(model, sc, self.ctrl, self.x0)
        self.chain = fsw_chain(sc, self.ctrl, self.numbers)
        self.dt = scenario.integrator.dt
        self._periods: dict[int, cs.Function] = {}
        self._blocks: dict[tuple[int, int], cs.Function] = {}
        self.compile_seconds = 0.0
        self._tag_value: str | None = None

    def _tag(self) -> str:
        """A name unique to this model (its Functions and numbers), chain and step: the C symbols of two
        closed loops never collide, and it is part of the cache key."""
        if self._tag_value is None:
            import hashlib

            h = hashlib.sha256(self.model.hash.encode())
            h.update(np.asarray(self.model.p, dtype=float).tobytes())
            h.update(repr((self.ctrl, self.numbers.ISCPntB_B.tolist(), self.numbers.h_bar2, self.dt)).encode())
            self._tag_value = h.hexdigest()[:16]
        return self._tag_value

    def period(self, steps: int) -> cs.Function:
        if steps not in self._periods:
            self._periods[steps] = period_function(self.model, self.chain, self.ctrl, self.dt, steps,
                                                   f"cl_{self._tag()}_period_{steps}", with_energy=True)
        return self._periods[steps]

    def block(self, steps: int, count: int) -> cs.Function:
        key = (steps, count)
        if key not in self._blocks:
            f, name = self.period(steps), f"cl_{self._tag()}_block_{steps}_{count}"
            if count == 1:  # mapaccum of one returns the Function itself: name it as a block
                args = [cs.MX.sym(f.name_in(j), f.sparsity_in(j)) for j in range(f.n_in())]
                self._blocks[key] = cs.Function(name, args, f(*args), f.name_in(), f.name_out())
            else:
                self._blocks[key] = f.mapaccum(name, count, 3)
        return self._blocks[key]

    def plan(self, n_steps: int) -> tuple[list, list[tuple[int, int, int]]]:
        """The FSW calls and the (first call, count, steps) of each Python call."""
        tk = ticks(self.ctrl, n_steps)
        calls = []
        for first, count, steps in runs(tk):
            largest = 1 << max(0, (STEPS_PER_CALL // max(steps, 1)).bit_length() - 1)
            done = 0
            for c in _blocks_of(count, largest):
                calls.append((first + done, c, steps))
                done += c
        return tk, calls

    def compile(self, n_steps: int, cache_dir=None, notice=None) -> None:
        """Generate and compile every block the run of ``n_steps`` calls (or find them in the cache).

        The cache key is a record of what the C depends on, known without generating it: the model's
        hash, the chain's numbers (gains, inertia, h_bar, step: the tag), the blocks, the toolchain and
        the sources that write the C (codegen's, vscmg.control's and this module's). The C is generated
        only when the entry is not there.
        """
        from vscmg.codegen import compile_functions

        _, calls = self.plan(n_steps)
        wanted = sorted({(steps, c) for _, c, steps in calls})
        name = f"cl_{self._tag()}"
        lib = compile_functions(lambda: [self.block(steps, c) for steps, c in wanted], name, cache_dir,
                                notice=notice, folder="control", what="the closed loop's FSW periods",
                                depends_on={"kind": "closed-loop blocks", "blocks": wanted,
                                            "sources": _sources_digest()},
                                names=[f"{name}_block_{steps}_{c}" for steps, c in wanted])
        for (steps, c) in wanted:
            self._blocks[steps, c] = lib.functions[f"{name}_block_{steps}_{c}"]
        self.compile_seconds = lib.seconds

    def feedback_dt(self, k: np.ndarray) -> np.ndarray:
        """mrpFeedback's dt at call k: 0 at k = 0 and k = 1 (its priorTime == 0 test), then the period
        on Basilisk's nanosecond clock."""
        return np.where(k >= 2, self.ctrl.fsw_period, 0.0)

    def run(self, log_every: int = 1, progress=None) -> ClosedLoopResult:
        """Fly the whole scenario; log every ``log_every``-th hold interval's start (and the end)."""
        n_steps = self.scenario.integrator.steps
        tk, calls = self.plan(n_steps)
        flown = self._fly(tk, calls, progress)
        return self._result(tk, flown, n_steps, log_every)

    def _fly(self, tk, calls, progress) -> "_Flown":
        """Every block of FSW periods called in turn; stops at the first non-finite state."""
        lay = self.model.layout
        x, x_dev, z = cs.DM(self.x0), cs.DM(self.x0[lay.devices]), cs.DM.zeros(3)
        sizes = log_sizes(lay.n)
        fl = _Flown(logs={k: [] for k in LOG_NAMES})
        for first, c, steps in calls:
            k = np.arange(first, first + c)
            t0, c0 = time.perf_counter(), time.process_time()
            out = self.block(steps, c)(x, x_dev, z, cs.DM(self.feedback_dt(k)).T)
            fl.wall += time.perf_counter() - t0
            fl.cpu += time.process_time() - c0
            X = np.array(out[0], dtype=float)
            fl.zs.append(np.array(out[2], dtype=float))
            fl.states.append(np.hstack([np.array(x, dtype=float), X[:, :-1]]))
            for name, v in zip(LOG_NAMES, out[3:]):
                fl.logs[name].append(np.array(v, dtype=float).reshape(sizes[name], c))
            fl.energies.append(np.array(out[-1], dtype=float))
            x, x_dev, z = out[0][:, -1], out[1][:, -1], out[2][:, -1]
            bad = ~np.all(np.isfinite(X), axis=0)
            if bad.any():
                j = int(np.argmax(bad))
                end = tk[k[j]].start + tk[k[j]].steps
                raise NonFiniteState(end, end * self.dt, X[:, j], lay.state_names())
            if progress is not None:
                progress(c * steps)
        fl.x_final = np.array(x, dtype=float).ravel()
        return fl

    def _result(self, tk, fl: "_Flown", n_steps: int, log_every: int) -> ClosedLoopResult:
        """The logged rows: the start of every hold interval that integrates something, then the end,
        every ``log_every``-th kept; the energy figures of x0, then at the end of each call's hold."""
        model, lay = self.model, self.model.layout
        start_states = np.hstack(fl.states)  # (nx, F)
        fsw = {k: np.hstack(v).T for k, v in fl.logs.items()}
        fsw["z"] = np.hstack(fl.zs).T
        keep = [j for j, t in enumerate(tk) if t.steps > 0]
        rows_t = [tk[j].start for j in keep] + [n_steps]
        rows_x = [start_states[:, j] for j in keep] + [fl.x_final]
        final_tick = [j for j, t in enumerate(tk) if t.steps == 0 and t.start == n_steps]
        row_tick = keep + [final_tick[0] if final_tick else -1]
        sel = _subsample(len(rows_t), log_every)
        E_end = np.hstack(fl.energies)  # (8, F)
        E0 = np.concatenate([np.ravel(np.array(v, dtype=float)) for v in model["energy"](self.x0, *model.extra_args())])
        E_start = np.hstack([E0[:, None], E_end[:, :-1]])
        energy = energy_dict(np.hstack([E_start[:, keep], E_end[:, -1:]]).T[sel])
        s_BR = np.array(guidance()(fl.x_final[lay.sigma_BN], fl.x_final[lay.omega_BN_B], cs.DM(self.ctrl.sigma_RN),
                                   cs.DM.zeros(3), cs.DM.zeros(3))[0], dtype=float).ravel()
        res = ClosedLoopResult(lay, np.array(rows_t, dtype=float)[sel] * self.dt, np.array(rows_x)[sel], energy,
                               n_steps, self.dt, fl.wall,
                               fsw_t=np.array([tt.k for tt in tk], dtype=float) * self.ctrl.fsw_dt,
                               fsw=fsw, row_tick=np.array(row_tick)[sel], sigma_BR_final=s_BR,
                               peak_gammaDot=float(np.abs(np.array(rows_x)[:, lay.gammaDot]).max()))
        res.meta["scenario"] = self.scenario.source
        res.meta["cpu_s"] = fl.cpu  # processor time of the same work as wall_s (a shared machine inflates wall_s)
        return res


@dataclass
class _Flown:
    """What :meth:`ClosedLoop._fly` collects, per block of FSW calls."""

    logs: dict[str, list[np.ndarray]]  # the FSW outputs of each call
    states: list[np.ndarray] = field(default_factory=list)  # the state at the start of each tick
    zs: list[np.ndarray] = field(default_factory=list)  # mrpFeedback's integral after each call
    energies: list[np.ndarray] = field(default_factory=list)  # the energy figures (8) at the end of each call's hold
    x_final: np.ndarray | None = None
    wall: float = 0.0
    cpu: float = 0.0


def _sources_digest() -> str:
    """Digest of the sources that write the closed loop's Functions: vscmg.control's and this module's."""
    from pathlib import Path

    import vscmg.control
    from vscmg.codegen.cache import sources_digest

    return sources_digest([*Path(vscmg.control.__file__).resolve().parent.glob("*.py"), Path(__file__).resolve()])


def _subsample(rows: int, every: int) -> np.ndarray:
    sel = list(range(0, rows - 1, every)) + [rows - 1]
    return np.array(sorted(set(sel)))


def write_closed_loop(res: ClosedLoopResult, path: str) -> None:
    """The logged rows with the commands held from each (.csv), or those and every FSW call's outputs
    (.npz), written to a temporary file and moved into place."""
    write_results(check_output_path(path), res.columns,
                  lambda: {"t": res.t, "x": res.x, "state_names": np.array(res.layout.state_names()), **res.energy,
                           **res.extra_arrays()})


def simulate_closed_loop(scenario: Scenario, backend=None, log_every: int = 1, progress: bool | None = None,
                         model: Model | None = None, out: str | None = None,
                         notice=None) -> ClosedLoopResult:
    """Fly ``scenario``'s [control] chain (see :func:`vscmg.sim.simulate` for the arguments); ``out``
    is written once the run is complete (never on a non-finite state). ``model`` None and the compiled
    backend: the chain's periods are generated and compiled with the model inside (``notice`` is called
    before that compile); a model given runs through the CasADi VM on its Functions."""
    from vscmg.codegen import Backend

    from vscmg.codegen import resolve_backend
    from vscmg.model.build import build_model

    backend = resolve_backend(backend or Backend.AUTO)
    compiled = model is None and backend is Backend.COMPILED
    if model is not None:
        backend = Backend.COMPILED if model.runner is not None else Backend.CASADI
    if model is None:
        model = build_model(scenario.spacecraft)  # symbolic: the closed-loop C is generated from it
    steps = scenario.integrator.steps
    loop = ClosedLoop(model, scenario, compiled=compiled)
    if compiled:
        loop.compile(steps, notice=notice)
    with progress_bar(steps, progress) as bar:
        res = loop.run(log_every, progress=bar.update)
    res.backend = backend
    if out is not None:
        write_closed_loop(res, out)
    return res


__all__ = ["ClosedLoop", "ClosedLoopResult", "attitude_error_deg", "simulate_closed_loop"]
