"""Path bounds inside each interval: the gimbal-rate bound, the wheel-speed band and the node
constraints (such as the manipulability floor) held between the nodes too, not only at them.

Between two nodes the state follows the interval's m RK4 steps (:mod:`vscmg.ocp.interval`): the
states y_1 .. y_{m-1} after the first m - 1 steps are computed by the interval map anyway (``SF``,
and with their sensitivities dy_j/dz by ``JF``; y_0 is the node x_k, y_m = F(x_k, u_k)). Held only at
the nodes, the bounds are broken between them: on the reference slew the gimbal rate peaked
mid-interval 4 % above its bound, and with a manipulability floor of 1e-3 at every node the flown
array dipped to 5e-7. So the NLP gets, for every interval:

* at every step end inside it (y_1 .. y_{m-1}): -gammaDot_max <= gammaDot <= gammaDot_max and
  Omega_min <= Omega <= Omega_max (linear in y_j);
* each node constraint c at those step ends and, when c depends on the gimbal angles alone (the
  manipulability does; decided structurally, ``casadi.depends_on``), at :data:`HERMITE_SAMPLES` - 1
  points inside every RK4 step, on the cubic Hermite interpolant of the gimbal angles between the
  step ends (their rates, gammaDot, are states: gamma(theta) = h00 gamma_j + h10 dt gammaDot_j +
  h01 gamma_{j+1} + h11 dt gammaDot_{j+1}, exact to O(dt^4)). A gimbal path can graze a singular
  array and leave in a fraction of a step: the samples (every dt / HERMITE_SAMPLES) are what holds
  the floor in flight. (With a free duration the steps' length in seconds is a decision, so the
  Hermite samples are not used: the step ends only.)

Every sample is linear in the step-end states, v = sum_e (a_e 1 + b_e D) y_e (D moves gammaDot onto
gamma), so the derivatives are exact and cheap: the Jacobian rows are dc/dv sum_e (a_e 1 + b_e D) dy_e/dz;
the Lagrangian's Hessian gets seeds on the step-end states, (a_e 1 + b_e D)' dc/dv' nu (and E' mu for
the linear bounds), which the interval Hessian ``HF`` carries through its one reverse sweep (the
seed on y_m joins the shooting gap's multiplier), plus V' (d^2 nu' c / dv^2) V.

The glue is MX, one Function per interval, mapped over the intervals like the interval Functions.
"""

from __future__ import annotations

import casadi as cs
import numpy as np

from .interval import IntervalFunctions, NodeFunctions

HERMITE_SAMPLES = 5
"""Sub-intervals of each RK4 step at whose inner points a gimbal-angle constraint is also held (the
reference slew's 0.1 s steps: every 0.02 s)."""


def _hermite(theta: float) -> tuple[float, float, float, float]:
    t = theta
    return 2 * t ** 3 - 3 * t ** 2 + 1, t ** 3 - 2 * t ** 2 + t, -2 * t ** 3 + 3 * t ** 2, t ** 3 - t ** 2


class SubstepBounds:
    """The path constraints inside every interval (module docstring).

    ``gd``, ``om``, ``gm``: positions of gammaDot, Omega and gamma in a node's NLP state (of size
    ``nx``; the carried model states come first, ``nxl`` of them, which the node constraints take).
    ``steps``: RK4 steps per interval; ``hermite``: whether the node constraints get the Hermite
    samples inside each step (they depend on gamma alone, and the duration is fixed).
    """

    def __init__(self, fns: IntervalFunctions, nodes: NodeFunctions | None, nx: int, nu: int, nxl: int,
                 gd: list[int], om: list[int], gm: list[int], hermite: bool):
        self.fns, self.nodes = fns, nodes
        self.m = fns.substeps + 1
        self.S = fns.substeps
        self.nx, self.nu, self.nz, self.nxl = nx, nu, nx + nu, nxl
        self.rows = list(gd) + list(om)
        self.nc = nodes.size if nodes is not None else 0
        self.E = cs.DM(cs.Sparsity.triplet(len(self.rows), nx, list(range(len(self.rows))), self.rows),
                       np.ones(len(self.rows)))
        self.D = cs.DM(cs.Sparsity.triplet(nx, nx, list(gm), list(gd)), np.ones(len(gm)))
        # the node constraints' samples: (theta within step j, j); theta 0 is the step end y_j itself
        self.samples: list[tuple[float, int]] = [(0.0, j) for j in range(1, self.m)]
        if nodes is not None and hermite:
            q = HERMITE_SAMPLES
            self.samples += [(i / q, j) for j in range(self.m) for i in range(1, q)]
        if nodes is None:
            self.samples = []
        self.n_lin = len(self.rows) * self.S
        self.size = self.n_lin + self.nc * len(self.samples)  # constraints per interval

    def bounds(self, gammaDot_max: float, Omega_min: float, Omega_max: float, lo_c: np.ndarray,
               hi_c: np.ndarray, intervals: int) -> tuple[np.ndarray, np.ndarray]:
        n = len(self.rows) // 2
        lo = np.concatenate([np.tile(np.concatenate([np.full(n, -gammaDot_max), np.full(n, Omega_min)]), self.S),
                             np.tile(lo_c, len(self.samples))])
        hi = np.concatenate([np.tile(np.concatenate([np.full(n, gammaDot_max), np.full(n, Omega_max)]), self.S),
                             np.tile(hi_c, len(self.samples))])
        return np.tile(lo, intervals), np.tile(hi, intervals)

    def _coefficients(self, h) -> list[dict[int, tuple]]:
        """Per sample, {step end e: (a_e, b_e)}: v = sum_e a_e y_e + b_e D y_e."""
        dt = h / self.m
        out = []
        for theta, j in self.samples:
            if theta == 0.0:
                out.append({j: (1.0, 0.0)})
                continue
            h00, h10, h01, h11 = _hermite(theta)
            out.append({j: (h00, dt * h10), j + 1: (h01, dt * h11)})
        return out

    def _symbols(self):
        x = cs.MX.sym("x", self.nx)
        ys = cs.MX.sym("y_sub", self.nx, self.S)
        xn = cs.MX.sym("x_next", self.nx)
        h = cs.MX.sym("h")
        return x, ys, xn, h

    def _ends(self, x, ys, xn) -> list:
        return [x] + [ys[:, j] for j in range(self.S)] + [xn]

    def _values(self, ends, h) -> cs.MX:
        parts = [cs.mtimes(self.E, ends[j]) for j in range(1, self.m)]
        for coef in self._coefficients(h):
            v = sum(a * ends[e] + b * cs.mtimes(self.D, ends[e]) for e, (a, b) in coef.items())
            parts.append(self.nodes.C(v[:self.nxl]))
        return cs.vertcat(*parts)

    def value_function(self) -> cs.Function:
        """(x, y_sub, x_next, h) -> g of one interval."""
        x, ys, xn, h = self._symbols()
        return cs.Function("path_g", [x, ys, xn, h], [self._values(self._ends(x, ys, xn), h)])

    def _sensitivities(self, Ys, Yn) -> list:
        Y0 = cs.DM(cs.Sparsity.triplet(self.nx, self.nz, list(range(self.nx)), list(range(self.nx))),
                   np.ones(self.nx))
        return [cs.MX(Y0)] + [Ys[:, j * self.nz:(j + 1) * self.nz] for j in range(self.S)] + [Yn]

    def jacobian_function(self) -> cs.Function:
        """(x, y_sub, x_next, jac_sub, jac, h) -> (g, dg/dz) of one interval (dg/dz: size x nz)."""
        x, ys, xn, h = self._symbols()
        Ys = cs.MX.sym("jac_sub", self.nx, self.S * self.nz)
        Yn = cs.MX.sym("jac", self.nx, self.nz)
        ends, sens = self._ends(x, ys, xn), self._sensitivities(Ys, Yn)
        rows = [cs.mtimes(self.E, sens[j]) for j in range(1, self.m)]
        for coef in self._coefficients(h):
            v = sum(a * ends[e] + b * cs.mtimes(self.D, ends[e]) for e, (a, b) in coef.items())
            V = sum(a * sens[e] + b * cs.mtimes(self.D, sens[e]) for e, (a, b) in coef.items())
            _, jc = self.nodes.JC(v[:self.nxl])
            rows.append(cs.mtimes(jc, V[:self.nxl, :]))
        return cs.Function("path_jac", [x, ys, xn, Ys, Yn, h], [self._values(ends, h), cs.vertcat(*rows)])

    def seeds_function(self) -> cs.Function:
        """(x, y_sub, x_next, jac_sub, jac, h, mu) -> (seed on x_next (nx), seeds on y_sub (nx x S), the
        constraints' own Hessian share (nz x nz, upper triangle)) of one interval; mu its multipliers."""
        x, ys, xn, h = self._symbols()
        Ys = cs.MX.sym("jac_sub", self.nx, self.S * self.nz)
        Yn = cs.MX.sym("jac", self.nx, self.nz)
        mu = cs.MX.sym("mu", self.size)
        ends, sens = self._ends(x, ys, xn), self._sensitivities(Ys, Yn)
        seeds = [cs.MX(self.nx, 1) for _ in range(self.m + 1)]
        r = len(self.rows)
        for j in range(1, self.m):
            seeds[j] = seeds[j] + cs.mtimes(self.E.T, mu[(j - 1) * r:j * r])
        H = cs.MX(self.nz, self.nz)
        for k, coef in enumerate(self._coefficients(h)):
            nu_c = mu[self.n_lin + k * self.nc:self.n_lin + (k + 1) * self.nc]
            v = sum(a * ends[e] + b * cs.mtimes(self.D, ends[e]) for e, (a, b) in coef.items())
            V = sum(a * sens[e] + b * cs.mtimes(self.D, sens[e]) for e, (a, b) in coef.items())
            _, jc = self.nodes.JC(v[:self.nxl])
            dv = cs.vertcat(cs.mtimes(jc.T, nu_c), cs.MX(self.nx - self.nxl, 1))
            for e, (a, b) in coef.items():
                seeds[e] = seeds[e] + a * dv + b * cs.mtimes(self.D.T, dv)
            Ht = self.nodes.HC(v[:self.nxl], nu_c)
            Hs = Ht + Ht.T - cs.diag(cs.diag(Ht))
            Vl = V[:self.nxl, :]
            H = H + cs.mtimes([Vl.T, Hs, Vl])
        # the seed on y_0 = x_k is not needed: x_k is a variable (no second derivative of its own)
        return cs.Function("path_seeds", [x, ys, xn, Ys, Yn, h, mu],
                           [seeds[self.m], cs.horzcat(*seeds[1:self.m]), cs.triu(H)])

    def linear_seeds(self, mu: cs.MX, intervals: int) -> cs.MX:
        """The seeds on y_sub of every interval, (nx x S N), when there is no node constraint (the
        bounds are linear in the state: no state needed)."""
        M = cs.reshape(mu, len(self.rows), self.S * intervals)
        return cs.mtimes(self.E.T, M)
