"""Symbolic access to a spacecraft's numbers by name, from the parameter vector ``p``.

The symbolic model is always written against a :class:`ParamView`. In the parameter-vector build
(``ParamMode.VECTOR``) ``p`` is a symbol; in the baked build it is the spacecraft's numbers as SX
constants from the start, so that CasADi folds them as the graph is built (see
:func:`vscmg.model.build.build_model`).
"""

from __future__ import annotations

import casadi as cs

from .params import CONDITIONING_FIELDS, DEVICE_FIELDS, HUB_FIELDS, Shape, field_size, n_params


class ParamView:
    """Named slices of the symbolic parameter vector ``p`` (order: ``params.param_names``)."""

    def __init__(self, shape: Shape, p: cs.SX):
        if p.numel() != n_params(shape):
            raise ValueError(f"parameter vector has {p.numel()} entries, expected {n_params(shape)}")
        self.shape, self.p = shape, p
        self._hub: dict[str, cs.SX] = {}
        k = 0
        for f in HUB_FIELDS:
            s = field_size(f)
            self._hub[f] = p[k:k + s]
            k += s
        self.mu = None
        if shape.gravity:
            self.mu = p[k]
            k += 1
        self._dev: list[dict[str, cs.SX]] = []
        for _ in range(shape.n):
            d: dict[str, cs.SX] = {}
            for f in DEVICE_FIELDS + CONDITIONING_FIELDS:
                s = field_size(f)
                d[f] = p[k:k + s]
                k += s
            self._dev.append(d)

    @property
    def mHub(self) -> cs.SX:
        return self._hub["mHub"]

    @property
    def r_BcB_B(self) -> cs.SX:
        return self._hub["r_BcB_B"]

    @property
    def IHubPntBc_B(self) -> cs.SX:
        # stored row-major in the file order; reshape column-major then transpose
        return cs.reshape(self._hub["IHubPntBc_B"], 3, 3).T

    def dev(self, i: int, name: str) -> cs.SX:
        """Field ``name`` of device ``i`` (a scalar or a 3-vector)."""
        return self._dev[i][name]

    @classmethod
    def symbolic(cls, shape: Shape) -> "ParamView":
        return cls(shape, cs.SX.sym("p", n_params(shape)))
