"""Fixed-step RK4 simulation on the model's Functions (symbolic VM or compiled C).

The simulator never builds physics: it asks the model for ``rk4_step`` (commands conditioned once
per step from the state at its start and held, MRP shadow switch after the step) and ``energy``, and
integrates blocks of steps in one call (``fold`` for the steps between two logged samples,
``mapaccum`` over the samples of one block), so Python runs once per block, not once per step.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import Callable

import casadi as cs
import numpy as np

from vscmg.model.build import Model
from vscmg.model.layout import Layout

ENERGY_NAMES = ("totOrbEnergy", "totRotEnergy", "totOrbAngMomPntN_N", "totRotAngMomPntC_N")


@dataclass
class SimResult:
    """A logged trajectory: samples at t[k] of the state and the four energy/momentum figures."""

    layout: Layout
    t: np.ndarray  # (K,)
    x: np.ndarray  # (K, nx)
    energy: dict[str, np.ndarray]  # name -> (K,) or (K, 3)
    steps: int
    dt: float
    wall_s: float  # seconds spent integrating (not building or compiling)
    backend: str = "casadi"
    meta: dict = field(default_factory=dict)

    def state(self, name: str, k: int = -1) -> np.ndarray:
        """Entry ``name`` of the layout (e.g. "sigma_BN", "Omega") at sample k (default: final)."""
        return self.x[k, getattr(self.layout, name)]

    def series(self, name: str) -> np.ndarray:
        return self.x[:, getattr(self.layout, name)]

    def summary(self) -> dict:
        """The JSON contract of REFERENCE.md ("Command-line contract")."""
        out = {k: self.state(k).tolist() for k in ("r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B",
                                                   "gamma", "gammaDot", "Omega")}
        for k in ENERGY_NAMES:
            e = self.energy[k]
            first, last = e[0], e[-1]
            out[k] = {"initial": np.asarray(first).tolist(), "final": np.asarray(last).tolist()}
        out["steps"] = self.steps
        out["wall_s"] = self.wall_s
        return out

    def columns(self) -> tuple[list[str], np.ndarray]:
        """Flat table: t, every state entry, every energy component."""
        names = ["t"] + self.layout.state_names()
        cols = [self.t[:, None], self.x]
        for k in ENERGY_NAMES:
            e = self.energy[k]
            if e.ndim == 1:
                names.append(k)
                cols.append(e[:, None])
            else:
                names += [f"{k}[{j}]" for j in range(e.shape[1])]
                cols.append(e)
        return names, np.hstack(cols)


class Simulator:
    """Integrates a model's ``rk4_step`` with constant commands, logging every ``log_every`` steps."""

    def __init__(self, model: Model, log_every: int = 1, samples_per_call: int = 0):
        if log_every < 1:
            raise ValueError("log_every must be >= 1")
        self.model = model
        self.log_every = log_every
        step = model["rk4_step"]
        self._kstep = step.fold(log_every) if log_every > 1 else step
        # samples per Python call: about 2000 steps per call keeps the call overhead negligible
        self.samples_per_call = samples_per_call or max(1, 2000 // log_every)
        self._blocks: dict[int, cs.Function] = {}
        self._energy_maps: dict[int, cs.Function] = {}

    def _block(self, n: int) -> cs.Function:
        if n not in self._blocks:
            self._blocks[n] = self._kstep.mapaccum(n)
        return self._blocks[n]

    def _energy(self, X: np.ndarray) -> dict[str, np.ndarray]:
        n = X.shape[1]
        if n not in self._energy_maps:
            self._energy_maps[n] = self.model["energy"].map(n)
        out = self._energy_maps[n](X, *self.model.extra_args())
        res = {}
        for k, v in zip(ENERGY_NAMES, out):
            a = np.array(v, dtype=float)
            res[k] = a.ravel() if a.shape[0] == 1 else a.T
        return res

    def run(self, x0: np.ndarray, u: np.ndarray, dt: float, steps: int,
            progress: Callable[[int], None] | None = None) -> SimResult:
        """Integrate ``steps`` steps of ``dt`` from ``x0`` with commands ``u`` held throughout.

        ``steps`` need not be a multiple of ``log_every``: the last sample is at the final step.
        ``progress(n)`` is called with the number of steps done after each block.
        """
        lay = self.model.layout
        x0 = np.asarray(x0, dtype=float).ravel()
        u = np.asarray(u, dtype=float).ravel()
        if x0.size != lay.nx or u.size != lay.nu:
            raise ValueError(f"x0 has {x0.size} entries (expected {lay.nx}), u {u.size} (expected {lay.nu})")
        extra = self.model.extra_args()
        n_samples, rest = divmod(steps, self.log_every)
        cols = [x0[:, None]]
        t = [0.0]
        x = cs.DM(x0)
        done = 0
        wall = 0.0
        while done < n_samples:
            n = min(self.samples_per_call, n_samples - done)
            blk = self._block(n)
            t0 = time.perf_counter()
            X = blk(x, u, dt, *extra)
            wall += time.perf_counter() - t0
            Xn = np.array(X, dtype=float)
            cols.append(Xn)
            x = X[:, -1]
            t += [(done + j + 1) * self.log_every * dt for j in range(n)]
            done += n
            if progress is not None:
                progress(n * self.log_every)
        if rest:
            step = self.model["rk4_step"]
            t0 = time.perf_counter()
            for _ in range(rest):
                x = step(x, u, dt, *extra)
            wall += time.perf_counter() - t0
            cols.append(np.array(x, dtype=float))
            t.append(steps * dt)
            if progress is not None:
                progress(rest)
        Xall = np.hstack(cols)
        energy = self._energy(Xall)
        return SimResult(lay, np.asarray(t), Xall.T, energy, steps, dt, wall)


def progress_bar(total: int, enabled: bool | None = None):
    """A tqdm bar over steps that appears only if the run takes more than a second."""
    from tqdm import tqdm

    if enabled is None:
        enabled = sys.stderr.isatty()
    return tqdm(total=total, unit="step", unit_scale=True, delay=1.0, disable=not enabled,
                file=sys.stderr, leave=False)


def steps_of(duration: float, dt: float) -> int:
    return int(math.floor(duration / dt + 0.5))
