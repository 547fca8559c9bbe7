"""IPOPT's progress as one updating line (tqdm on stderr) instead of pages of log.

An ``iteration_callback`` of ``casadi.nlpsol`` receives the iterate after every IPOPT iteration; the
line shows the iteration count, the objective and the largest violation of the constraints g (the
shooting gaps and the node constraints; the variable bounds hold at every iterate of an interior-point
method). The callback object lives with the solver; what it reports to is set before each solve.
"""

from __future__ import annotations

import sys
from typing import Callable

import casadi as cs
import numpy as np


class IterationCallback(cs.Callback):
    """Calls ``report(iteration, objective, max_violation)`` after every IPOPT iteration, and asks IPOPT
    to stop (status ``User_Requested_Stop``) once ``stop`` (a ``threading.Event``) is set: how a
    multi-start's running starts end within an iteration of SIGINT or SIGTERM."""

    def __init__(self, name: str, nx: int, ng: int, np_: int):
        cs.Callback.__init__(self)
        self._sizes = {"x": nx, "f": 1, "g": ng, "lam_x": nx, "lam_g": ng, "lam_p": np_}
        self.report: Callable[[int, float, float], None] | None = None
        self.lbg = np.zeros(ng)
        self.ubg = np.zeros(ng)
        self.iterations = 0
        self.stop = None  # a threading.Event: set, the solve stops after the current iteration
        self.construct(name, {})

    def get_n_in(self):
        return cs.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return cs.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = cs.nlpsol_out(i)
        if name in ("f", "g"):
            return cs.Sparsity.dense(self._sizes[name])
        return cs.Sparsity(0, 0)  # x and the multipliers are not needed: not copied

    def eval(self, arg):
        self.iterations += 1
        if self.report is not None:
            f = float(arg[1])
            g = np.asarray(arg[2], dtype=float).ravel()
            viol = float(np.max(np.maximum(self.lbg - g, g - self.ubg), initial=0.0))
            self.report(self.iterations, f, viol)
        return [int(self.stop is not None and self.stop.is_set())]


class ProgressLine:
    """A tqdm line over IPOPT iterations: shown on a terminal only (``enabled=None``), never stored."""

    def __init__(self, enabled: bool | None = None, desc: str = "IPOPT"):
        from tqdm import tqdm

        if enabled is None:
            enabled = sys.stderr.isatty()
        self._bar = tqdm(total=None, unit="it", desc=desc, disable=not enabled, file=sys.stderr, leave=False,
                         bar_format="{desc}: iteration {n_fmt}{postfix} [{elapsed}]")

    def __call__(self, k: int, f: float, viol: float) -> None:
        self._bar.set_postfix_str(f"objective {f:.8g}, constraint violation {viol:.1e}", refresh=False)
        self._bar.update(k - self._bar.n)

    def close(self) -> None:
        self._bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class StartsLine:
    """A tqdm line over the starts of a multi-start (terminal only by default): done, best so far."""

    def __init__(self, total: int, enabled: bool | None = None):
        from tqdm import tqdm

        if enabled is None:
            enabled = sys.stderr.isatty()
        self.best = np.inf
        self._bar = tqdm(total=total, unit="start", desc="starts", disable=not enabled, file=sys.stderr,
                         leave=False, bar_format="{desc}: {n_fmt}/{total_fmt}{postfix} [{elapsed}]")

    def done(self, sol) -> None:
        if sol.success:
            self.best = min(self.best, sol.objective)
        self._bar.set_postfix_str(f"best objective {self.best:.8g}", refresh=False)
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()
