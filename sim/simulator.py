"""Fixed-step RK4 simulation on the model's Functions (symbolic VM or compiled C).

The simulator never builds physics: it asks the model for ``rk4_step`` (commands conditioned once
per step from the state at its start and held, MRP shadow switch after the step) and ``energy``, and
integrates blocks of steps per call, so Python runs once per block, not once per step:

* compiled model (``Model.runner`` set): the generated loop (:class:`vscmg.codegen.runner.Runner`), which
  steps, logs the state every ``log_every`` steps and evaluates the energy figures at the logged
  samples only, writing straight into the block's arrays;
* symbolic model: CasADi's ``fold`` for the steps between two logged samples and ``mapaccum`` over
  the samples of one block, the energy ``map``-ped over the block's samples.

Both produce the same states (the generated loop adds ``rk4_increment`` to x as ``rk4_step`` does).
:meth:`Simulator.blocks` yields the trajectory block by block (at most :attr:`Simulator.samples_per_call`
samples each), so a consumer can stream it to a file with bounded memory; :meth:`Simulator.run`
collects the blocks into a :class:`SimResult`. A step whose result is not finite stops the run with
:class:`NonFiniteState` (the step and its time named), before anything of it is logged.
"""

from __future__ import annotations

import functools
import itertools
import math
import sys
import time
from dataclasses import dataclass, field
from typing import Callable, Iterator

import casadi as cs
import numpy as np

from vscmg.codegen.backend import Backend
from vscmg.codegen.runner import Runner
from vscmg.model.build import Model
from vscmg.model.energy import ENERGY_COLUMNS, ENERGY_NAMES, N_ENERGY
from vscmg.model.layout import DEVICE_GROUPS, HUB_GROUPS, Layout

BLOCK_STEPS = 2000
"""Steps per block (about): Python runs once per block."""


class NonFiniteState(ArithmeticError):
    """A step produced NaN or inf: the run stops there (``step``: 1-based index, ``t`` its end time)."""

    def __init__(self, step: int, t: float, x: np.ndarray, names: list[str]):
        bad = [n for n, v in zip(names, x) if not math.isfinite(v)]
        more = f" and {len(bad) - 4} more" if len(bad) > 4 else ""
        super().__init__(f"the state is not finite after step {step} (t = {t:.9g} s)"
                         + (f": {', '.join(bad[:4])}{more}" if bad else ""))
        self.step, self.t = step, t


class NonFiniteFigure(NonFiniteState):
    """An energy or momentum figure of a finite state is NaN or inf (a wheel speed whose energy overflows
    a double): the run stops there, as for a state that is not finite (``step``: the sample's step)."""

    def __init__(self, step: int, t: float, E_row: np.ndarray):
        bad = [k for k, c in ENERGY_COLUMNS.items() if not np.isfinite(E_row[c]).all()]
        ArithmeticError.__init__(self, f"the {', '.join(bad) or 'energy and momentum'} figure"
                                       f"{'s are' if len(bad) > 1 else ' is'} not finite at step {step} "
                                       f"(t = {t:.9g} s)")
        self.step, self.t = step, t


def check_figures(E: np.ndarray | None, t: np.ndarray, dt: float) -> None:
    """Raise :class:`NonFiniteFigure` at the first sample of ``E`` (K, 8) that is not finite."""
    if E is None or not len(E):
        return
    ok = np.isfinite(E).all(axis=1)
    if not ok.all():
        k = int(np.argmin(ok))
        raise NonFiniteFigure(int(round(t[k] / dt)), float(t[k]), E[k])


def energy_dict(E: np.ndarray) -> dict[str, np.ndarray]:
    """The figures of an energy array (K, 8) by name: scalars (K,), vectors (K, 3)."""
    return {k: (E[:, c].ravel() if c.stop - c.start == 1 else E[:, c]) for k, c in ENERGY_COLUMNS.items()}


@dataclass
class SimResult:
    """A logged trajectory: samples at t[k] of the state and the four energy/momentum figures."""

    layout: Layout
    t: np.ndarray  # (K,)
    x: np.ndarray  # (K, nx)
    energy: dict[str, np.ndarray]  # name -> (K,) or (K, 3)
    steps: int  # RK4 steps of the run (the JSON's "steps")
    dt: float
    wall_s: float  # seconds spent integrating and logging (not building, compiling or writing files)
    backend: Backend = Backend.CASADI
    meta: dict = field(default_factory=dict)

    def state(self, name: str, k: int = -1) -> np.ndarray:
        """Entry ``name`` of the layout (e.g. "sigma_BN", "Omega") at sample k (default: final)."""
        return self.x[k, getattr(self.layout, name)]

    def series(self, name: str) -> np.ndarray:
        return self.x[:, getattr(self.layout, name)]

    def summary(self) -> dict:
        """The JSON contract of the command line (``vscmg simulate --json``)."""
        out = {k: self.state(k).tolist() for k in HUB_GROUPS + DEVICE_GROUPS}
        for k in ENERGY_NAMES:
            e = self.energy[k]
            first, last = e[0], e[-1]
            out[k] = {"initial": np.asarray(first).tolist(), "final": np.asarray(last).tolist()}
        out["steps"] = self.steps
        out["wall_s"] = self.wall_s
        return out

    def columns(self) -> tuple[list[str], np.ndarray]:
        """Flat table: t, every state entry, every energy component."""
        return column_names(self.layout), table(self.t, self.x, self.energy)


def column_names(lay: Layout) -> list[str]:
    """Names of the columns of :func:`table`: t, every state entry, every energy component."""
    names = ["t"] + lay.state_names()
    for k in ENERGY_NAMES:
        c = ENERGY_COLUMNS[k]
        names += [k] if c.stop - c.start == 1 else [f"{k}[{j}]" for j in range(c.stop - c.start)]
    return names


def table(t: np.ndarray, x: np.ndarray, energy: dict[str, np.ndarray]) -> np.ndarray:
    cols = [np.asarray(t)[:, None], x]
    for k in ENERGY_NAMES:
        e = energy[k]
        cols.append(e[:, None] if e.ndim == 1 else e)
    return np.hstack(cols)


@dataclass(frozen=True)
class Block:
    """Consecutive logged samples: times (n,), states (n, nx), energy figures (n, 8; None when the
    blocks were asked for without them, :meth:`Simulator.blocks`)."""

    t: np.ndarray
    x: np.ndarray
    E: np.ndarray | None

    @property
    def energy(self) -> dict[str, np.ndarray]:
        return energy_dict(self.E)


class Simulator:
    """Integrates a model's ``rk4_step`` with constant commands, logging every ``log_every`` steps."""

    def __init__(self, model: Model, log_every: int = 1, samples_per_call: int = 0):
        if log_every < 1:
            raise ValueError("log_every must be >= 1")
        self.model = model
        self.log_every = log_every
        # samples per block: about BLOCK_STEPS steps per call keeps the call overhead negligible
        self.samples_per_call = samples_per_call or max(1, BLOCK_STEPS // log_every)
        self._loop = Runner(model) if model.runner is not None else None
        self._blocks: dict[tuple[int, int], cs.Function] = {}
        self._energy_maps: dict[int, cs.Function] = {}

    # -- the symbolic path ------------------------------------------------------------------------
    def _block(self, n: int, every: int) -> cs.Function:
        if (n, every) not in self._blocks:
            step = self.model["rk4_step"]
            self._blocks[n, every] = (step.fold(every) if every > 1 else step).mapaccum(n)
        return self._blocks[n, every]

    def energy(self, X: np.ndarray) -> np.ndarray:
        """The energy figures (K, 8) of states X (K, nx)."""
        n = X.shape[0]
        if n not in self._energy_maps:
            self._energy_maps[n] = self.model["energy"].map(n)
        out = self._energy_maps[n](X.T, *self.model.extra_args())
        return np.hstack([np.array(v, dtype=float).reshape(-1, n).T for v in out])

    def _casadi_run(self, x: np.ndarray, u: np.ndarray, dt: float, n: int, every: int,
                    X: np.ndarray, E: np.ndarray | None) -> int:
        """The generated loop's contract on the symbolic Functions."""
        Xn = np.array(self._block(n, every)(x, u, dt, *self.model.extra_args()), dtype=float).T
        ok = np.isfinite(Xn).all(axis=1)
        good = n if ok.all() else int(np.argmin(ok))
        X[:good] = Xn[:good]
        if good:
            x[:] = Xn[good - 1]  # the next block (or the search below) starts from the last good sample
            if E is not None:
                E[:good] = self.energy(Xn[:good])
        if good == n:
            return n * every
        # the first sample that is not finite: find its step one step at a time
        step = self.model["rk4_step"]
        done = good * every
        for _ in range(every):
            xn = np.array(step(x, u, dt, *self.model.extra_args()), dtype=float).ravel()
            if not np.isfinite(xn).all():
                break
            x[:] = xn
            done += 1
        return done

    # -- both -----------------------------------------------------------------------------------
    def blocks(self, x0: np.ndarray, u: np.ndarray, dt: float, n_steps: int,
               progress: Callable[[int], None] | None = None, energy: bool = True) -> Iterator[Block]:
        """The trajectory block by block: the first block starts with the sample at t = 0; then one
        sample every ``log_every`` steps and, when ``n_steps`` is not a multiple of it, one at the final
        step. Each block holds at most ``samples_per_call`` samples (plus t = 0 in the first).

        Raises :class:`NonFiniteState` at the first step whose state is not finite (the blocks before
        it have been yielded). ``progress(n)`` is called with the steps done after each block.
        ``self.wall_s`` accumulates the seconds spent integrating and logging.

        ``energy`` False: the blocks carry no energy figures (``E`` None), for a consumer that needs
        them at a few samples only (:meth:`energy` of those; the command line keeps 2 of 100001).
        """
        lay = self.model.layout
        x = np.array(x0, dtype=float).ravel()
        u = np.ascontiguousarray(np.asarray(u, dtype=float).ravel())
        if x.size != lay.nx or u.size != lay.nu:
            raise ValueError(f"x0 has {x.size} entries (expected {lay.nx}), u {u.size} (expected {lay.nu})")
        if not np.isfinite(x).all():
            raise NonFiniteState(0, 0.0, x, lay.state_names())
        self.wall_s = 0.0
        t0 = time.perf_counter()
        E0 = self.energy(x[None, :]) if energy else None
        self.wall_s += time.perf_counter() - t0
        first = (np.zeros(1), x[None, :].copy(), E0)
        n_samples, rest = divmod(n_steps, self.log_every)
        # the blocks' (samples, steps per sample), made as they are run: a list of them held 5e6 tuples
        # (400 MB) for a run at the 1e10-step limit before its first step
        plan = itertools.chain(((min(self.samples_per_call, n_samples - k), self.log_every)
                                for k in range(0, n_samples, self.samples_per_call)),
                               [(1, rest)] if rest else [])
        run = functools.partial(self._loop.run, self.model) if self._loop is not None else self._casadi_run
        run = functools.partial(_in_chunks, run, lay.nx)
        done = 0
        for n, every in plan:
            X = np.empty((n, lay.nx))
            E = np.empty((n, N_ENERGY)) if energy else None
            t0 = time.perf_counter()
            taken = run(x, u, dt, n, every, X, E)
            self.wall_s += time.perf_counter() - t0
            good = taken // every
            t = (done + every * np.arange(1, good + 1)) * dt
            blk = Block(t, X[:good], E[:good] if energy else None)
            if first is not None:
                blk = Block(np.concatenate([first[0], blk.t]), np.vstack([first[1], blk.x]),
                            np.vstack([first[2], blk.E]) if energy else None)
                first = None
            if energy:
                check_figures(blk.E, blk.t, dt)
            if taken < n * every:
                if len(blk.t):
                    yield blk
                bad = done + taken + 1
                raise NonFiniteState(bad, bad * dt, self._bad_state(x, u, dt), lay.state_names())
            done += taken
            yield blk
            if progress is not None:
                progress(taken)
        if first is not None:  # no steps
            if energy:
                check_figures(first[2], first[0], dt)
            yield Block(*first)

    def _bad_state(self, x, u, dt) -> np.ndarray:
        return np.array(self.model["rk4_step"](x, u, dt, *self.model.extra_args()), dtype=float).ravel()

    def run(self, x0: np.ndarray, u: np.ndarray, dt: float, n_steps: int,
            progress: Callable[[int], None] | None = None) -> SimResult:
        """Integrate ``n_steps`` steps of ``dt`` from ``x0`` with commands ``u`` held throughout, every
        logged sample kept (see :meth:`blocks`)."""
        blocks = list(self.blocks(x0, u, dt, n_steps, progress))
        E = np.vstack([b.E for b in blocks])
        return SimResult(self.model.layout, np.concatenate([b.t for b in blocks]), np.vstack([b.x for b in blocks]),
                         energy_dict(E), n_steps, dt, self.wall_s)


def _in_chunks(run, nx: int, x, u, dt: float, n: int, every: int, X: np.ndarray, E: np.ndarray | None) -> int:
    """``run`` (the loop's contract: ``n`` samples ``every`` steps apart from ``x``, updated in place; the
    steps taken returned) with no call longer than :data:`BLOCK_STEPS` steps: a sample a billion steps
    apart (``--log-every 1000000000``) was one call of minutes, during which SIGINT and SIGTERM wait (a
    signal is handled between calls). Each sample's steps are then run in chunks, the last one logging it."""
    if every <= BLOCK_STEPS:
        return run(x, u, dt, n, every, X, E)
    scratch = np.empty((1, nx))
    done = 0
    for i in range(n):
        left = every
        while left:
            c = min(BLOCK_STEPS, left)
            last = c == left
            taken = run(x, u, dt, 1, c, X[i:i + 1] if last else scratch,
                        E[i:i + 1] if last and E is not None else None)
            done += taken
            if taken < c:
                return done
            left -= c
    return done


def progress_bar(total: int, enabled: bool | None = None):
    """A tqdm bar over steps that appears only if the run takes more than a second."""
    from tqdm import tqdm

    if enabled is None:
        enabled = sys.stderr.isatty()
    return tqdm(total=total, unit="step", unit_scale=True, delay=1.0, disable=not enabled,
                file=sys.stderr, leave=False)
