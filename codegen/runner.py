"""The generated loop of RK4 steps (``<name>_rk4_run``, written by :mod:`vscmg.codegen.generate`),
called from Python: the simulator's compiled path.

The loop is not a CasADi Function (it takes a block size and a logging stride and returns how many
steps it took), so it is bound with ctypes, by the symbol codegen gave it (``Model.runner``), with the
argument types of the C signature :func:`vscmg.codegen.generate.runner_signature` writes.
"""

from __future__ import annotations

import ctypes

import numpy as np

from vscmg.model.build import Model
from vscmg.model.params import ParamMode

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


def _ptr(a: np.ndarray | None):
    return None if a is None else a.ctypes.data_as(_DOUBLE_P)


class Runner:
    """``model``'s generated loop, bound once; :meth:`run` calls it on one block."""

    def __init__(self, model: Model):
        if model.library is None or model.runner is None:
            raise ValueError("Runner needs a compiled model (vscmg.codegen.compile_model)")
        lib = ctypes.CDLL(model.library)  # the library casadi.external has loaded: the same handle
        fn = getattr(lib, model.runner)
        self._vector = model.param_mode is ParamMode.VECTOR
        # x, u[, p], dt, n_samples, log_every, X, E
        fn.argtypes = ([_DOUBLE_P, _DOUBLE_P] + ([_DOUBLE_P] if self._vector else [])
                       + [ctypes.c_double, ctypes.c_long, ctypes.c_long, _DOUBLE_P, _DOUBLE_P])
        fn.restype = ctypes.c_long
        self._fn, self._lib = fn, lib

    def run(self, model: Model, x: np.ndarray, u: np.ndarray, dt: float, n_samples: int, log_every: int,
            X: np.ndarray, E: np.ndarray | None) -> int:
        """Steps taken (n_samples * log_every unless a step was not finite); x updated in place. The
        parameter vector is ``model``'s at this call (a sweep sets each case's on the same simulator).
        ``E`` None: no energy figures (the generated loop skips them)."""
        p = [_ptr(np.ascontiguousarray(model.p, dtype=float))] if self._vector else []
        done = self._fn(_ptr(x), _ptr(u), *p, float(dt), n_samples, log_every, _ptr(X), _ptr(E))
        if done < 0:
            raise RuntimeError(f"a generated function failed in {model.runner}")
        return int(done)
