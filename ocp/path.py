"""Path bounds inside each interval: the gimbal-rate bound, the wheel-speed band and the node
constraints (such as the manipulability floor) held between the nodes too, not only at them.

Between two nodes the state follows the interval's m RK4 steps (:mod:`vscmg.ocp.interval`): the
states y_1 .. y_{m-1} after the first m - 1 steps, and the slopes f_j = xdot(y_j, u) at every step
end y_0 = x_k .. y_m = F(x_k, u_k), are computed by the interval map anyway (``SF``; with their
sensitivities dy_j/dz, df_j/dz by ``JF``; the slopes are each step's first RK4 stage, and one more
xdot at the interval's end). Held only at the nodes, the bounds are broken between them: on the
reference slew the flown gimbal rate peaked mid-interval 4 % above its bound, and with a
manipulability floor of 1e-3 at every node the flown array dipped to 5e-7. Held only at the step
ends, a gimbal rate that peaks inside a step still passes its bound (2.5 % on a 150 deg slew). So
the NLP gets, for every interval, each bound at the step ends inside it and at samples inside every
RK4 step, on the step's cubic Hermite interpolant of the state,

    y(theta) = h00(theta) y_j + h10(theta) dt f_j + h01(theta) y_{j+1} + h11(theta) dt f_{j+1},

exact to O(dt^4) like the RK4 step itself:

* the gimbal-rate bound and the wheel-speed band (linear in y) at :data:`RATE_SAMPLES` - 1 points
  inside every step and at the step ends inside the interval;
* each node constraint c at :data:`HERMITE_SAMPLES` - 1 points inside every step and at the step
  ends (a gimbal path can graze a singular array and leave within a fraction of a step).

With a free duration the time is normalised (tau = t / T), the slopes are d y / d tau and dt a step
in tau: the same formula holds.

Every sample v is linear in the step ends and slopes, so the derivatives are exact and cheap: the
Jacobian rows are dc/dv V with V = sum (a_e dy_e/dz + b_e df_e/dz); the Lagrangian's Hessian gets
seeds on the step ends and slopes, a_e dc/dv' nu and b_e dc/dv' nu, which the interval Hessian
``HF`` carries through its one reverse sweep (the seed on y_m joins the shooting gap's multiplier),
plus V' (d^2 nu' c / dv^2) V (zero for the linear bounds).

The glue is MX, one Function per interval, mapped over the intervals like the interval Functions.
"""

from __future__ import annotations

import casadi as cs
import numpy as np

from .interval import IntervalFunctions, NodeFunctions

HERMITE_SAMPLES = 5
"""Sub-intervals of each RK4 step at whose inner points a node constraint is also held (the reference
slew's 0.1 s steps: every 0.02 s)."""
RATE_SAMPLES = 3
"""Sub-intervals of each RK4 step at whose inner points the gimbal-rate bound and the wheel-speed band
are also held (the reference slew: every 0.033 s)."""


def hermite(theta: float) -> tuple[float, float, float, float]:
    t = theta
    return 2 * t ** 3 - 3 * t ** 2 + 1, t ** 3 - 2 * t ** 2 + t, -2 * t ** 3 + 3 * t ** 2, t ** 3 - t ** 2


def sample_points(m: int, q: int) -> list[tuple[float, int]]:
    """(theta within step j, j): the step ends inside the interval (theta 0, j = 1 .. m - 1), then the
    q - 1 inner points of every step."""
    return [(0.0, j) for j in range(1, m)] + [(i / q, j) for j in range(m) for i in range(1, q)]


class SubstepBounds:
    """The path constraints inside every interval (module docstring).

    ``gd``, ``om``: positions of gammaDot and Omega in a node's NLP state (of size ``nx``; the carried
    model states come first, ``n_model_states`` of them, which the node constraints take).
    """

    def __init__(self, fns: IntervalFunctions, nodes: NodeFunctions | None, nx: int, nu: int, n_model_states: int,
                 gd: list[int], om: list[int]):
        self.fns, self.nodes = fns, nodes
        self.S = fns.substeps
        self.m = self.S + 1
        self.nx, self.nu, self.nz, self.n_model_states = nx, nu, nx + nu, n_model_states
        self.n = len(gd)
        self.rows = list(gd) + list(om)
        self.nc = nodes.size if nodes is not None else 0
        self.E = cs.DM(cs.Sparsity.triplet(len(self.rows), nx, list(range(len(self.rows))), self.rows),
                       np.ones(len(self.rows)))
        self.lin_samples = sample_points(self.m, RATE_SAMPLES)
        self.samples = sample_points(self.m, HERMITE_SAMPLES) if nodes is not None else []
        self.n_lin = len(self.rows) * len(self.lin_samples)
        self.size = self.n_lin + self.nc * len(self.samples)  # constraints per interval

    def bounds(self, gammaDot_max: float, Omega_min: float, Omega_max: float, lo_c: np.ndarray,
               hi_c: np.ndarray, intervals: int) -> tuple[np.ndarray, np.ndarray]:
        n, k = self.n, len(self.lin_samples)
        lo = np.concatenate([np.tile(np.concatenate([np.full(n, -gammaDot_max), np.full(n, Omega_min)]), k),
                             np.tile(lo_c, len(self.samples))])
        hi = np.concatenate([np.tile(np.concatenate([np.full(n, gammaDot_max), np.full(n, Omega_max)]), k),
                             np.tile(hi_c, len(self.samples))])
        return np.tile(lo, intervals), np.tile(hi, intervals)

    def _coefficients(self, samples, h) -> list[tuple[dict, dict]]:
        """Per sample, ({step end e: a_e}, {slope e: b_e}): v = sum_e a_e y_e + sum_e b_e f_e."""
        dt = h / self.m
        out = []
        for theta, j in samples:
            if theta == 0.0:
                out.append(({j: 1.0}, {}))
                continue
            h00, h10, h01, h11 = hermite(theta)
            out.append(({j: h00, j + 1: h01}, {j: dt * h10, j + 1: dt * h11}))
        return out

    def _symbols(self, jac: bool):
        nx, S, nz = self.nx, self.S, self.nz
        syms = [cs.MX.sym("x", nx), cs.MX.sym("x_next", nx), cs.MX.sym("y_sub", nx, S),
                cs.MX.sym("slopes", nx, S + 2)]
        if jac:
            syms += [cs.MX.sym("jac", nx, nz), cs.MX.sym("jac_sub", nx, S * nz), cs.MX.sym("jac_slopes", nx, (S + 2) * nz)]
        return syms

    def _ends(self, x, xn, ys, fs) -> tuple[list, list]:
        return [x] + [ys[:, j] for j in range(self.S)] + [xn], [fs[:, j] for j in range(self.S + 2)]

    def _sensitivities(self, Yn, Ys, Fs) -> tuple[list, list]:
        nx, nz = self.nx, self.nz
        Y0 = cs.DM(cs.Sparsity.triplet(nx, nz, list(range(nx)), list(range(nx))), np.ones(nx))
        return ([cs.MX(Y0)] + [Ys[:, j * nz:(j + 1) * nz] for j in range(self.S)] + [Yn],
                [Fs[:, j * nz:(j + 1) * nz] for j in range(self.S + 2)])

    @staticmethod
    def _combine(coef, ends, slopes):
        a, b = coef
        return sum([a_e * ends[e] for e, a_e in a.items()] + [b_e * slopes[e] for e, b_e in b.items()])

    def _values(self, ends, slopes, h) -> cs.MX:
        parts = [cs.mtimes(self.E, self._combine(c, ends, slopes)) for c in self._coefficients(self.lin_samples, h)]
        for c in self._coefficients(self.samples, h):
            parts.append(self.nodes.C(self._combine(c, ends, slopes)[:self.n_model_states]))
        return cs.vertcat(*parts)

    def value_function(self) -> cs.Function:
        """(x, x_next, y_sub, slopes, h) -> g of one interval."""
        x, xn, ys, fs = self._symbols(False)
        h = cs.MX.sym("h")
        ends, slopes = self._ends(x, xn, ys, fs)
        return cs.Function("path_g", [x, xn, ys, fs, h], [self._values(ends, slopes, h)])

    def jacobian_function(self) -> cs.Function:
        """(x, x_next, y_sub, slopes, jac, jac_sub, jac_slopes, h) -> (g, dg/dz) of one interval
        (dg/dz: size x nz)."""
        x, xn, ys, fs, Yn, Ys, Fs = self._symbols(True)
        h = cs.MX.sym("h")
        ends, slopes = self._ends(x, xn, ys, fs)
        dends, dslopes = self._sensitivities(Yn, Ys, Fs)
        rows = [cs.mtimes(self.E, self._combine(c, dends, dslopes)) for c in self._coefficients(self.lin_samples, h)]
        for c in self._coefficients(self.samples, h):
            _, jc = self.nodes.JC(self._combine(c, ends, slopes)[:self.n_model_states])
            rows.append(cs.mtimes(jc, self._combine(c, dends, dslopes)[:self.n_model_states, :]))
        return cs.Function("path_jac", [x, xn, ys, fs, Yn, Ys, Fs, h],
                           [self._values(ends, slopes, h), cs.vertcat(*rows)])

    def _seed(self, coef, dv, end_seeds, slope_seeds) -> None:
        a, b = coef
        for e, a_e in a.items():
            end_seeds[e] = end_seeds[e] + a_e * dv
        for e, b_e in b.items():
            slope_seeds[e] = slope_seeds[e] + b_e * dv

    def _linear_seeds(self, mu, h) -> tuple[list, list]:
        nx, r = self.nx, len(self.rows)
        end_seeds = [cs.MX(nx, 1) for _ in range(self.m + 1)]
        slope_seeds = [cs.MX(nx, 1) for _ in range(self.m + 1)]
        for k, c in enumerate(self._coefficients(self.lin_samples, h)):
            self._seed(c, cs.mtimes(self.E.T, mu[k * r:(k + 1) * r]), end_seeds, slope_seeds)
        return end_seeds, slope_seeds

    def _pack(self, end_seeds, slope_seeds) -> list:
        # the seed on y_0 = x_k is not needed: x_k is a variable (no second derivative of its own)
        return [end_seeds[self.m], cs.horzcat(cs.MX(self.nx, 0), *end_seeds[1:self.m]), cs.horzcat(*slope_seeds)]

    def linear_seeds_function(self) -> cs.Function:
        """(mu, h) -> (seed on x_next, seeds on y_sub, seeds on the slopes) of one interval without node
        constraints (the bounds are linear in the states and slopes: no state needed)."""
        mu, h = cs.MX.sym("mu", self.size), cs.MX.sym("h")
        return cs.Function("path_linear_seeds", [mu, h], self._pack(*self._linear_seeds(mu, h)))

    def seeds_function(self) -> cs.Function:
        """(x, x_next, y_sub, slopes, jac, jac_sub, jac_slopes, h, mu) -> (seed on x_next, seeds on y_sub,
        seeds on the slopes, the node constraints' own Hessian share (nz x nz, upper triangle)) of one
        interval; mu its multipliers."""
        x, xn, ys, fs, Yn, Ys, Fs = self._symbols(True)
        h, mu = cs.MX.sym("h"), cs.MX.sym("mu", self.size)
        ends, slopes = self._ends(x, xn, ys, fs)
        dends, dslopes = self._sensitivities(Yn, Ys, Fs)
        end_seeds, slope_seeds = self._linear_seeds(mu, h)
        H = cs.MX(self.nz, self.nz)
        for k, c in enumerate(self._coefficients(self.samples, h)):
            nu_c = mu[self.n_lin + k * self.nc:self.n_lin + (k + 1) * self.nc]
            v = self._combine(c, ends, slopes)[:self.n_model_states]
            _, jc = self.nodes.JC(v)
            self._seed(c, cs.vertcat(cs.mtimes(jc.T, nu_c), cs.MX(self.nx - self.n_model_states, 1)), end_seeds,
                       slope_seeds)
            Ht = self.nodes.HC(v, nu_c)
            Hs = Ht + Ht.T - cs.diag(cs.diag(Ht))
            V = self._combine(c, dends, dslopes)[:self.n_model_states, :]
            H = H + cs.mtimes([V.T, Hs, V])
        return cs.Function("path_seeds", [x, xn, ys, fs, Yn, Ys, Fs, h, mu],
                           [*self._pack(end_seeds, slope_seeds), cs.triu(H)])
