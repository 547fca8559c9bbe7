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

import contextlib
import os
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

from vscmg.model.files import check_output_path

from .simulator import Block, NonFiniteState, SimResult, energy_dict, progress_bar
from .stream import Extra, TrajectoryFile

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
        names, table = command_names(self.layout.n), command_table(self.fsw)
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

    def period(self, hold_steps: int) -> cs.Function:
        """One FSW period whose command is held over ``hold_steps`` RK4 steps."""
        if hold_steps not in self._periods:
            self._periods[hold_steps] = period_function(self.model, self.chain, self.ctrl, self.dt, hold_steps,
                                                        f"cl_{self._tag()}_period_{hold_steps}", with_energy=True)
        return self._periods[hold_steps]

    def block(self, hold_steps: int, count: int) -> cs.Function:
        """``count`` FSW periods of ``hold_steps`` RK4 steps each, in one call."""
        key = (hold_steps, count)
        if key not in self._blocks:
            f, name = self.period(hold_steps), f"cl_{self._tag()}_block_{hold_steps}_{count}"
            if count == 1:  # mapaccum of one returns the Function itself: name it as a block
                args = [cs.MX.sym(f.name_in(j), f.sparsity_in(j)) for j in range(f.n_in())]
                self._blocks[key] = cs.Function(name, args, f(*args), f.name_in(), f.name_out())
            else:
                self._blocks[key] = f.mapaccum(name, count, 3)
        return self._blocks[key]

    def plan(self, n_steps: int) -> tuple[list, list[tuple[int, int, int]]]:
        """The FSW calls and the (first call, count, hold_steps) of each Python call."""
        tk = ticks(self.ctrl, n_steps)
        calls = []
        for first, count, hold_steps in runs(tk):
            largest = 1 << max(0, (STEPS_PER_CALL // max(hold_steps, 1)).bit_length() - 1)
            done = 0
            for c in _blocks_of(count, largest):
                calls.append((first + done, c, hold_steps))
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
        wanted = sorted({(hold_steps, c) for _, c, hold_steps in calls})
        name = f"cl_{self._tag()}"
        lib = compile_functions(lambda: [self.block(hold_steps, c) for hold_steps, c in wanted], name, cache_dir,
                                notice=notice, folder="control", what="the closed loop's FSW periods",
                                depends_on={"kind": "closed-loop blocks", "blocks": wanted,
                                            "sources": _sources_digest()},
                                names=[f"{name}_block_{hold_steps}_{c}" for hold_steps, c in wanted])
        for (hold_steps, c) in wanted:
            self._blocks[hold_steps, c] = lib.functions[f"{name}_block_{hold_steps}_{c}"]
        self.compile_seconds = lib.seconds

    def feedback_dt(self, k: np.ndarray) -> np.ndarray:
        """mrpFeedback's dt at call k: 0 at k = 0 and k = 1 (its priorTime == 0 test), then the period
        on Basilisk's nanosecond clock."""
        return np.where(k >= 2, self.ctrl.fsw_period, 0.0)

    def run(self, log_every: int = 1, progress=None, out: str | os.PathLike | None = None) -> ClosedLoopResult:
        """Fly the whole scenario; log every ``log_every``-th hold interval's start (and the end).

        ``out``: a .csv or .npz the logged rows (with the commands held from each) and, in a .npz, every
        FSW call's outputs are streamed to as they are flown (:class:`vscmg.sim.stream.TrajectoryFile`):
        moved into place when the run is complete, nothing left on a non-finite state, an interrupt or
        a full disk."""
        n_steps = self.scenario.integrator.steps
        tk, calls = self.plan(n_steps)
        rows = _Rows.of(tk, log_every)
        with contextlib.ExitStack() as stack:
            sink = None
            if out is not None:
                sink = stack.enter_context(TrajectoryFile(out, self.model.layout, rows.kept,
                                                          self._extras(len(tk), rows.kept)))
                sink.append("fsw_t", self._fsw_t(tk))
            flown = self._fly(tk, calls, rows, progress, sink)
            self._final_row(tk, flown, n_steps, sink)
            if sink is not None:
                sink.commit()
        return self._result(tk, flown, n_steps)

    def _extras(self, n_calls: int, n_rows: int) -> tuple[Extra, ...]:
        """What a closed loop's trajectory carries beside the states and figures: every FSW call's time
        and outputs (``fsw_t``, ``fsw_<name>``, .npz only), then the commands held from each row."""
        n, sizes = self.model.layout.n, log_sizes(self.model.layout.n)
        names = command_names(n)
        return (Extra("fsw_t", n_calls), *(Extra(f"fsw_{k}", n_calls, (sizes[k],)) for k in LOG_NAMES),
                Extra("fsw_z", n_calls, (3,)), Extra("u", n_rows, (2 * n,), tuple(names[:2 * n])),
                Extra("delta", n_rows, (), ("delta",)), Extra("W_s", n_rows, (n,), tuple(names[2 * n + 1:])))

    def _fsw_t(self, tk) -> np.ndarray:
        return np.array([tt.k for tt in tk], dtype=float) * self.ctrl.fsw_dt

    def _fly(self, tk, calls, rows: "_Rows", progress, sink: TrajectoryFile | None) -> "_Flown":
        """Every block of FSW periods called in turn, its logged rows streamed to ``sink``; stops at the
        first non-finite state."""
        model, lay = self.model, self.model.layout
        x, x_dev, z = cs.DM(self.x0), cs.DM(self.x0[lay.devices]), cs.DM.zeros(3)
        sizes = log_sizes(lay.n)
        E0 = np.concatenate([np.ravel(np.array(v, dtype=float)) for v in model["energy"](self.x0, *model.extra_args())])
        fl = _Flown(logs={k: [] for k in (*LOG_NAMES, "z")}, E_last=E0)
        for first, c, hold_steps in calls:
            k = np.arange(first, first + c)
            t0, c0 = time.perf_counter(), time.process_time()
            out = self.block(hold_steps, c)(x, x_dev, z, cs.DM(self.feedback_dt(k)).T)
            fl.wall += time.perf_counter() - t0
            fl.cpu += time.process_time() - c0
            X = np.array(out[0], dtype=float)
            bad = ~np.all(np.isfinite(X), axis=0)
            if bad.any():
                j = int(np.argmax(bad))
                end = tk[k[j]].start + tk[k[j]].hold_steps
                raise NonFiniteState(end, end * self.dt, X[:, j], lay.state_names())
            logs = {name: np.array(v, dtype=float).reshape(sizes[name], c).T for name, v in zip(LOG_NAMES, out[3:])}
            logs["z"] = np.array(out[2], dtype=float).T
            for name, v in logs.items():
                fl.logs[name].append(v)
                if sink is not None:
                    sink.append(f"fsw_{name}", v)
            E_end = np.array(out[-1], dtype=float)  # (8, c): at the end of each call's hold
            starts = np.hstack([np.array(x, dtype=float), X[:, :-1]])  # (nx, c): at each hold's start
            E_start = np.hstack([fl.E_last[:, None], E_end[:, :-1]])
            integrating = [i for i, j in enumerate(k) if int(j) in rows.row_of_tick]
            if integrating:
                fl.peak_gammaDot = max(fl.peak_gammaDot, float(np.abs(starts[lay.gammaDot][:, integrating]).max()))
            fl.add_rows(rows, k, tk, starts, E_start, command_table(logs), self.dt, sink)
            fl.E_last = E_end[:, -1]
            x, x_dev, z = out[0][:, -1], out[1][:, -1], out[2][:, -1]
            if progress is not None:
                progress(c * hold_steps)
        fl.x_final = np.array(x, dtype=float).ravel()
        fl.fsw = {name: np.vstack(v) for name, v in fl.logs.items()}
        return fl

    def _final_row(self, tk, fl: "_Flown", n_steps: int, sink: TrajectoryFile | None) -> None:
        """The last row: the final state and figures, with the commands of the call at the end (computed,
        never integrated) where there is one."""
        final_tick = [j for j, t in enumerate(tk) if t.hold_steps == 0 and t.start == n_steps]
        j = final_tick[0] if final_tick else -1
        commands = command_table(fl.fsw)[j] if j >= 0 else np.full(3 * self.model.layout.n + 1, np.nan)
        fl.emit(Block(np.array([n_steps], dtype=float) * self.dt, fl.x_final[None, :], fl.E_last[None, :]),
                commands[None, :], [j], sink)
        fl.peak_gammaDot = max(fl.peak_gammaDot, float(np.abs(fl.x_final[self.model.layout.gammaDot]).max()))

    def _result(self, tk, fl: "_Flown", n_steps: int) -> ClosedLoopResult:
        """The logged rows (the start of every hold interval that integrates something, then the end,
        every ``log_every``-th kept) and every FSW call's outputs."""
        lay = self.model.layout
        s_BR = np.array(guidance()(fl.x_final[lay.sigma_BN], fl.x_final[lay.omega_BN_B], cs.DM(self.ctrl.sigma_RN),
                                   cs.DM.zeros(3), cs.DM.zeros(3))[0], dtype=float).ravel()
        res = ClosedLoopResult(lay, np.concatenate(fl.t), np.vstack(fl.x), energy_dict(np.vstack(fl.E)),
                               n_steps, self.dt, fl.wall, fsw_t=self._fsw_t(tk), fsw=fl.fsw,
                               row_tick=np.array(fl.row_tick), sigma_BR_final=s_BR, peak_gammaDot=fl.peak_gammaDot)
        res.meta["scenario"] = self.scenario.source
        res.meta["cpu_s"] = fl.cpu  # processor time of the same work as wall_s (a shared machine inflates wall_s)
        return res


def command_names(n: int) -> list[str]:
    """The columns of :func:`command_table`: u_g and u_s per device, the steering's delta, W_s per device."""
    return ([f"u_g[{i}]" for i in range(n)] + [f"u_s[{i}]" for i in range(n)] + ["delta"]
            + [f"W_s[{i}]" for i in range(n)])


def command_table(fsw: dict[str, np.ndarray]) -> np.ndarray:
    """Per FSW call (rows of ``fsw``'s u, delta, W_s), the outputs held from it: (calls, 3 n + 1)."""
    return np.hstack([fsw["u"], fsw["delta"], fsw["W_s"]])


@dataclass(frozen=True)
class _Rows:
    """Which FSW ticks give logged rows: the start of every hold interval that integrates something,
    then the end (its own row, the last); of those rows every ``log_every``-th and the last are kept."""

    row_of_tick: dict[int, int]  # tick index -> row index, for ticks whose hold integrates something
    count: int  # rows, the end's included
    log_every: int

    @classmethod
    def of(cls, tk, log_every: int) -> "_Rows":
        keep = [j for j, t in enumerate(tk) if t.hold_steps > 0]
        return cls({j: r for r, j in enumerate(keep)}, len(keep) + 1, log_every)

    @property
    def kept(self) -> int:
        return len(range(0, self.count - 1, self.log_every)) + 1

    def keeps(self, tick: int) -> bool:
        r = self.row_of_tick.get(tick)
        return r is not None and r % self.log_every == 0


@dataclass
class _Flown:
    """What :meth:`ClosedLoop._fly` collects: every FSW call's outputs, and the kept rows."""

    logs: dict[str, list[np.ndarray]]  # per block of calls, (c, size): the FSW outputs, mrpFeedback's integral z
    E_last: np.ndarray  # the energy figures (8) at the end of the last hold flown (x0's before the first)
    fsw: dict[str, np.ndarray] = field(default_factory=dict)  # LOG_NAMES and "z" -> (F, size), once flown
    t: list[np.ndarray] = field(default_factory=list)  # the kept rows' times, states, figures, ticks
    x: list[np.ndarray] = field(default_factory=list)
    E: list[np.ndarray] = field(default_factory=list)
    row_tick: list[int] = field(default_factory=list)
    peak_gammaDot: float = 0.0  # over every row, kept or not
    x_final: np.ndarray | None = None
    wall: float = 0.0
    cpu: float = 0.0

    def add_rows(self, rows: _Rows, k: np.ndarray, tk, starts: np.ndarray, E_start: np.ndarray,
                 commands: np.ndarray, dt: float, sink: TrajectoryFile | None) -> None:
        """The kept rows of one block of ticks ``k`` (their start states (nx, c), figures (8, c) and
        commands (c, 3 n + 1)), collected and streamed."""
        kept = [i for i, j in enumerate(k) if rows.keeps(int(j))]
        if kept:
            t = np.array([tk[int(k[i])].start for i in kept], dtype=float) * dt
            self.emit(Block(t, starts[:, kept].T, E_start[:, kept].T), commands[kept], [int(k[i]) for i in kept], sink)

    def emit(self, blk: Block, commands: np.ndarray, ticks: list[int], sink: TrajectoryFile | None) -> None:
        self.t.append(blk.t)
        self.x.append(blk.x)
        self.E.append(blk.E)
        self.row_tick.extend(ticks)
        if sink is not None:
            n = commands.shape[1] // 3  # the columns of command_table: 3 n + 1
            sink.write(blk, {"u": commands[:, :2 * n], "delta": commands[:, 2 * n], "W_s": commands[:, 2 * n + 1:]})


def _sources_digest() -> str:
    """Digest of the sources that write the closed loop's Functions: vscmg.control's and this module's."""
    from pathlib import Path

    import vscmg.control
    from vscmg.codegen.cache import sources_digest

    return sources_digest([*Path(vscmg.control.__file__).resolve().parent.glob("*.py"), Path(__file__).resolve()])


def simulate_closed_loop(scenario: Scenario, backend=None, log_every: int = 1, progress: bool | None = None,
                         model: Model | None = None, out: str | None = None,
                         notice=None) -> ClosedLoopResult:
    """Fly ``scenario``'s [control] chain (see :func:`vscmg.sim.simulate` for the arguments); ``out``
    is streamed while flying and moved into place once the run is complete (never on a non-finite
    state). ``model`` None and the compiled
    backend: the chain's periods are generated and compiled with the model inside (``notice`` is called
    before that compile); a model given runs through the CasADi VM on its Functions."""
    from vscmg.codegen import Backend

    from vscmg.codegen import resolve_backend
    from vscmg.model.build import build_model

    if out is not None:
        check_output_path(out)
    backend = resolve_backend(backend or Backend.AUTO)
    compiled = model is None and backend is Backend.COMPILED
    if model is not None:
        backend = Backend.COMPILED if model.runner is not None else Backend.CASADI
    if model is None:
        model = build_model(scenario.spacecraft)  # symbolic: the closed-loop C is generated from it
    n_steps = scenario.integrator.steps
    loop = ClosedLoop(model, scenario, compiled=compiled)
    if compiled:
        loop.compile(n_steps, notice=notice)
    with progress_bar(n_steps, progress) as bar:
        res = loop.run(log_every, progress=bar.update, out=out)
    res.backend = backend
    return res


__all__ = ["ClosedLoop", "ClosedLoopResult", "attitude_error_deg", "simulate_closed_loop"]
