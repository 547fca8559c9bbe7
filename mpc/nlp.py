"""The MPC's optimal-control problem on the model, and one real-time SQP step of it (docs/mpc.md).

The prediction is the balanced model of the spacecraft (``vscmg.model``; its xdot from
``vscmg.ocp.interval.ode_functions``, the states the slew carries), discretised as the slew is:
``steps_per_interval`` RK4 steps per interval, the torques u = [u_g; u_s] held over each interval.
Multiple shooting over w = (X, U): X the states at the N + 1 nodes (columns), U the torques.

Stage k (interval length h_k, data of the call, so one Function serves every call):

* cost h_k |r(x_k, u_k)|^2, with r = [u_g; sqrt(w) u_s] (shrinking: the slew's torque integral) or
  r = [sqrt(Q_sigma) sigma_BR; sqrt(Q_omega) omega_BN_B; sqrt(R_g) u_g; sqrt(R_s) u_s] (receding);
* terminal cost |r_N(x_N)|^2: shrinking, sqrt(terminal_weight) [sigma_BR; omega_BN_B; gammaDot] (the
  slew's end conditions as a stiff penalty); receding, [sqrt(Q_sigma_N) sigma_BR; sqrt(Q_omega_N) omega];
* bounds, as ``vscmg slew`` states them: |u_g| <= u_g_max, |u_s| <= u_s_max, |gammaDot| <= gammaDot_max and
  Omega_min <= Omega <= Omega_max at the nodes x_1..x_N, at the RK4 step ends inside each interval and on
  each step's Hermite interpolant (:mod:`vscmg.ocp.path`'s samples), det(A A^T) >= manipulability_min
  there too when it is given (the band at the nodes only where :meth:`MpcFunctions.band_at_samples`
  shows the samples cannot matter); the state bounds tightened by ``bound_margin`` (m): |gammaDot| <=
  (1 - m) gammaDot_max, the band narrowed by m of its width, the floor raised to (1 + m) times.

sigma_BR is the MRP of the attitude relative to the target (``vscmg.control.laws.sub_mrp``).

The shrinking horizon keeps N intervals: at call k < N the first N - k have the period's length and the
rest none (h = 0: the state is carried unchanged, the torques cost nothing and are held at zero by a
small regularisation), so the slew's end time stays fixed to the last period; from the end time on, the
end conditions are held ``hold_intervals`` periods ahead (a receding hold at the target).

A step (:meth:`MpcFunctions.step`) linearises every stage at the warm start (the previous plan, shifted),
solves the QP with :mod:`vscmg.mpc.qp` and takes the full step (real-time iteration). The stage Hessians
are the cost's Gauss-Newton ones, or (``hessian = "exact"``) the Hessians of the stages' Lagrangians with
the previous QP's multipliers, which the plan then carries (Y), projected onto the positive definite
matrices (:mod:`vscmg.mpc.convexify`). Its status:
0 converged, 1 the QP's iteration cap reached with a usable (finite, feasible) step, 2 failed. On 2
the torque applied is the previous plan's for this period and the next warm start is that plan shifted:
the fallback, counted by the caller; never a NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as cs
import numpy as np

from vscmg.control.laws import sub_mrp
from vscmg.model.build import Model, build_model, rk4_sum
from vscmg.model.layout import Layout
from vscmg.model.mpc_table import Form, Hessian, MpcConfig
from vscmg.model.params import Mode, Spacecraft
from vscmg.ocp.interval import carried_states, embed, ode_functions
from vscmg.ocp.path import HERMITE_SAMPLES, RATE_SAMPLES, hermite, sample_points
from vscmg.ocp.problem import manipulability

from .convexify import psd_projection
from .qp import MU_STOP, QPShape, RiccatiIPM

BIG = 1e9
"""Stand-in for an absent bound (the start node's state bounds: the measured state is what it is)."""
TORQUE_REGULARISATION = 1e-9
"""[1/(N^2 m^2 s)] added to the torque block of every stage's Hessian (times 2): keeps the QP strictly
convex in the torques of intervals of zero length and where the cost leaves them free."""
CONVERGED_MU = 100 * MU_STOP
"""The QP's mean complementarity at or below which its solution counts as converged (status 0)."""
USABLE_INFEASIBILITY = 1e-3
"""Largest violation of a linearised bound (in its units: N m, rad/s, -) of a QP solution still applied;
the step's own nonlinearity moves the bounds by more."""
STATUS = ("converged", "iteration cap", "fallback")
EIGEN_FLOOR = 1e-6
"""Smallest eigenvalue the exact-Hessian MPC leaves in a stage's (and the terminal's) Hessian of the
Lagrangian (:mod:`vscmg.mpc.convexify`), in the QP's units (N^2 m^2 s per squared step): far below the
torque block's 2 h of the cost, far above the torque regularisation (which the Gauss-Newton Hessian
relies on)."""
JACOBI_SWEEPS = 3
"""Jacobi sweeps of the exact Hessian's projection. Measured on the reference receding MPC's stage
Hessians (26 x 26, after its warm-up), the largest error against the nearest positive definite matrix
(relative to the largest entry) after 2, 3, 4, 5 and 6 sweeps: 7e-3, 1.8e-4, 1.5e-5, 2.6e-6, 3.4e-7; the
projection is positive definite after any number. Flown (docs/mpc.md), 3 and 5 sweeps give torque
integrals within 0.6 % of each other; 3 take 40 % fewer instructions."""
WARMUP_STEP = 0.5
"""Fraction of its step each warm-up SQP iteration after the first takes. The Gauss-Newton SQP's full steps
overshoot on these slews: measured on the 10 deg test slew, an oscillating mode grows by about -2.2 per
iteration once the plan is near the optimum (the plan's defects grow from 1e-6 to 0.3 by the 24th
iteration); half steps turn it into -0.6, and the warm-up converges (torque integral 7.34915, defects
5e-8 after 40 iterations)."""


def prediction_spacecraft(sc: Spacecraft) -> Spacecraft:
    """The spacecraft the MPC predicts with: every device balanced (the imbalance turns at wheel speed,
    far faster than the MPC's period)."""
    return sc.with_devices(mode=Mode.BALANCED)


@dataclass(frozen=True)
class Sizes:
    nx: int  # prediction states (the carried ones)
    nu: int
    n: int  # devices
    N: int  # intervals
    m: int  # constraint rows per stage
    mN: int  # terminal constraint rows
    ny: int  # rows of the plan's multipliers Y (nx + m with the exact Hessian, 0 with Gauss-Newton)


class MpcFunctions:
    """The MPC of one scenario: its stage Functions, the QP solver and the step, as CasADi Functions."""

    def __init__(self, sc: Spacecraft, cfg: MpcConfig, name: str = "mpc"):
        self.cfg, self.name = cfg, name
        self.spacecraft = prediction_spacecraft(sc)
        self.model: Model = build_model(self.spacecraft)
        self.layout: Layout = self.model.layout
        self.states = carried_states(self.model)
        lay = self.layout
        self.pos = {i: j for j, i in enumerate(self.states)}
        nx, nu, n = len(self.states), lay.nu, lay.n
        self._ode, self._ode_jac = ode_functions(self.model, f"{name}_pred", states=self.states)[:2]
        self.exact = cfg.hessian is Hessian.EXACT
        self.lagrangian_hessian: cs.Function | None = None  # the exact Hessian's, before its projection
        self._build_stages(nx, nu, n)
        m = self.stage.size1_out(6)
        self.sizes = Sizes(nx, nu, n, cfg.intervals, m, self.terminal.size1_out(3), nx + m if self.exact else 0)
        pt = self.patterns
        shape = QPShape(nx, nu, cfg.intervals, pt["H"], pt["C"], pt["HN"], pt["CN"], pt["A"])
        self.qp = RiccatiIPM(shape, cfg.qp_iterations, f"{name}_qp").function()
        self.lo, self.up, self.loN, self.upN = self._bounds()
        self._sqp: cs.Function | None = None

    # ------------------------------------------------------------------ layout of the prediction state

    def index(self, group: slice) -> list[int]:
        """Positions in the prediction state of a group of the balanced model's layout (a Layout slice)."""
        return [self.pos[i] for i in range(self.layout.nx)[group]]

    def prediction_state(self, x_model: np.ndarray) -> np.ndarray:
        """The prediction state from a state in the balanced model's full layout."""
        return np.asarray(x_model, dtype=float).ravel()[list(self.states)]

    # ------------------------------------------------------------------ stages (SX)

    def _build_stages(self, nx: int, nu: int, n: int) -> None:
        """The stage and terminal Functions: MX graphs of calls to small SX Functions (the ODE and its
        Jacobian, the cost residual, the bound rows), so the generated C holds each of them once and the
        RK4 steps and the chain rule as loops, not the unrolled expression of every stage."""
        cfg, lay = self.cfg, self.layout
        sig, om = self.index(lay.sigma_BN), self.index(lay.omega_BN_B)
        gd, Om = self.index(lay.gammaDot), self.index(lay.Omega)
        self.slices = {"sigma_BN": sig, "omega_BN_B": om, "gamma": self.index(lay.gamma), "gammaDot": gd, "Omega": Om}
        sigma_R = cs.DM(cfg.sigma_RN)
        # SX pieces
        xs, us = cs.SX.sym("x", nx), cs.SX.sym("u", nu)
        node_rows = [xs[gd], xs[Om]]
        if cfg.manipulability_min is not None:
            node_rows.append(manipulability(embed(xs, self.states, lay.nx), self.spacecraft))
        rows = cs.vertcat(*node_rows)
        self.bound_rows = cs.Function(f"{self.name}_bound_rows", [xs], [rows, cs.jacobian(rows, xs)], ["x"],
                                      ["rows", "jac"], {"cse": True})
        sigma_BR = sub_mrp(xs[sig], sigma_R)
        if cfg.form is Form.SHRINKING:
            r = cs.vertcat(us[:n], math.sqrt(cfg.wheel_torque_weight) * us[n:])
            rN = math.sqrt(cfg.terminal_weight) * cs.vertcat(sigma_BR, xs[om], xs[gd])
        else:
            r = cs.vertcat(math.sqrt(cfg.Q_sigma) * sigma_BR, math.sqrt(cfg.Q_omega) * xs[om],
                           math.sqrt(cfg.R_g) * us[:n], math.sqrt(cfg.R_s) * us[n:])
            rN = cs.vertcat(math.sqrt(cfg.terminal_sigma) * sigma_BR, math.sqrt(cfg.terminal_omega) * xs[om])
        zs = cs.vertcat(xs, us)
        self.residual = cs.Function(f"{self.name}_residual", [xs, us], [r, cs.jacobian(r, zs)], ["x", "u"],
                                    ["r", "jac"], {"cse": True})
        self.residual_N = cs.Function(f"{self.name}_residual_N", [xs], [rN, cs.jacobian(rN, xs)], ["x"],
                                      ["r", "jac"], {"cse": True})
        # the interval: steps_per_interval RK4 steps of the ODE with their forward sensitivities (one SX
        # Function per step, called, not inlined), and the bound rows at vscmg slew's path samples
        # (vscmg.ocp.path): the node, the step ends inside the interval and the points of each step's cubic
        # Hermite interpolant, their Jacobians from the same sensitivities
        x, u, xb, h = cs.MX.sym("x", nx), cs.MX.sym("u", nu), cs.MX.sym("x_next", nx), cs.MX.sym("h")
        M = cfg.steps_per_interval
        step, slope = self._sensitivity_functions(nx, nu)
        S0 = cs.DM(cs.Sparsity.diag(nx, nx + nu), 1.0)  # d x / d (x, u) at the start of the interval
        ends, sens, slopes, dslopes = [x], [cs.MX(S0)], [], []
        for _ in range(M):
            xn, Sn, k1, K1 = step(ends[-1], sens[-1], u, h / M)
            slopes.append(k1)
            dslopes.append(K1)
            ends.append(xn)
            sens.append(Sn)
        fM, KM = slope(ends[-1], sens[-1], u)
        slopes.append(fM)
        dslopes.append(KM)
        y, J = ends[-1], sens[-1]
        z = cs.vertcat(x, u)
        nrows = self.bound_rows.size1_out(0)
        lin = nrows - (1 if cfg.manipulability_min is not None else 0)
        rows_lin = gd + Om
        row_vals, row_jacs = [], []
        samples = [((x, cs.MX(S0)), list(range(nrows)))]
        rate_rows = list(range(lin)) if self.band_at_samples() else list(range(n))  # gammaDot [and Omega]
        samples += _path_samples(list(zip(ends, sens)), list(zip(slopes, dslopes)), h / M, M, rate_rows,
                                 list(range(lin, nrows)))
        for (v, dv), which in samples:
            rv, rj = self.bound_rows(v)
            row_vals.append(rv[which])
            parts = [dv[[rows_lin[i] for i in which if i < lin], :]]
            if which[-1] >= lin:
                parts.append(cs.mtimes(rj[lin:, :], dv))
            row_jacs.append(cs.vertcat(*parts))
        cons = cs.vertcat(u, *row_vals)
        C = cs.vertcat(cs.horzcat(cs.MX(nu, nx), cs.MX.eye(nu)), *row_jacs)
        self._row_kinds = [which for _, which in samples[1:]]
        rr, Jr = self.residual(x, u)
        reg = cs.DM(np.concatenate([np.zeros(nx), np.ones(nu)])) * TORQUE_REGULARISATION
        m = cons.numel()
        yv = cs.MX.sym("y", nx + m if self.exact else 0)  # the stage's multipliers [pi_k; nu_k] (exact)
        if self.exact:
            self.lagrangian_hessian = self._lagrangian_hessian(nx, nu, m)
            proj = psd_projection(nx + nu, JACOBI_SWEEPS, EIGEN_FLOOR, f"{self.name}_project")
            H = cs.reshape(proj(self.lagrangian_hessian(x, u, h, yv)), nx + nu, nx + nu)
        else:
            H = 2 * h * cs.mtimes(Jr.T, Jr) + 2 * cs.diag(reg)
        g = 2 * h * cs.mtimes(Jr.T, rr) + 2 * reg * z
        cost = h * cs.sumsqr(rr)
        self.patterns = {"H": H.sparsity(), "C": C.sparsity(), "A": J[:, :nx].sparsity()}
        self.stage = cs.Function(f"{self.name}_stage", [x, u, xb, h, yv],
                                 [_nonzeros(H), g, _nonzeros(J[:, :nx]), cs.vec(cs.densify(J[:, nx:])),
                                  y - xb, _nonzeros(C), cons, cost],
                                 ["x", "u", "x_next", "h", "y"], ["H", "g", "A", "B", "c", "C", "cons", "cost"])
        xN = cs.MX.sym("x", nx)
        rNv, JN = self.residual_N(xN)
        consN, CN = self.bound_rows(xN)
        yN = cs.MX.sym("y", consN.numel() if self.exact else 0)  # the terminal rows' multipliers (exact)
        if self.exact:
            lagN = cs.sumsqr(rNv) + cs.dot(yN, consN)
            HN = psd_projection(nx, JACOBI_SWEEPS, EIGEN_FLOOR, f"{self.name}_project_N")(
                cs.vec(cs.densify(cs.hessian(lagN, xN)[0])))
            HN = cs.reshape(HN, nx, nx)
        else:
            HN = 2 * cs.mtimes(JN.T, JN)
        self.patterns.update({"HN": HN.sparsity(), "CN": CN.sparsity()})
        self.terminal = cs.Function(f"{self.name}_terminal", [xN, yN],
                                    [_nonzeros(HN), 2 * cs.mtimes(JN.T, rNv), _nonzeros(CN), consN, cs.sumsqr(rNv)],
                                    ["x", "y"], ["HN", "gN", "CN", "cons", "cost"])

    def _lagrangian_hessian(self, nx: int, nu: int, m: int) -> cs.Function:
        """(x, u, h, y) -> the stage's Hessian of the Lagrangian in (x, u) (nz x nz, column-major); the
        stage Function projects it onto the positive definite matrices (:mod:`vscmg.mpc.convexify`,
        eigenvalues >= EIGEN_FLOOR).

        The Lagrangian of stage k: h |r(x, u)|^2 + pi' F(x, u) + nu' c(x, u) + the torque regularisation,
        with F the interval's RK4 steps (the state at its end), c the stage's rows (the torques, the state
        bounds at the node and at the path samples, as the stage Function holds them) and y = [pi; nu]
        the multipliers of the interval's shooting gap and of the rows (the plan's Y). An MX graph of
        calls to the ODE, the bound rows and the residual (SX Functions), differentiated by CasADi
        (forward over reverse), so the C holds each derivative once."""
        cfg, M = self.cfg, self.cfg.steps_per_interval
        x, u, h = cs.MX.sym("x", nx), cs.MX.sym("u", nu), cs.MX.sym("h")
        yv = cs.MX.sym("y", nx + m)
        pi, nu_rows = yv[:nx], yv[nx:]
        ode = self._ode
        ends = [x]
        for _ in range(M):
            ends.append(ends[-1] + rk4_sum(ode, ends[-1], u, h / M, []))
        slopes = [ode(e, u) for e in ends]
        nrows = self.bound_rows.size1_out(0)
        lin = nrows - (1 if cfg.manipulability_min is not None else 0)
        rate_rows = list(range(lin)) if self.band_at_samples() else list(range(self.layout.n))
        zero = cs.MX(1, 1)
        samples = [((x, zero), list(range(nrows)))]
        samples += _path_samples([(e, zero) for e in ends], [(f, zero) for f in slopes], h / M, M, rate_rows,
                                 list(range(lin, nrows)))
        # the rows and the residual without their Jacobians (CasADi would differentiate those too)
        xs, us = cs.SX.sym("x", nx), cs.SX.sym("u", nu)
        row_values = cs.Function(f"{self.name}_bound_rows_values", [xs], [self.bound_rows(xs)[0]], {"cse": True})
        residual = cs.Function(f"{self.name}_residual_values", [xs, us], [self.residual(xs, us)[0]], {"cse": True})
        rows = cs.vertcat(u, *[row_values(v)[which] for (v, _), which in samples])
        assert rows.numel() == m, (rows.numel(), m)
        z = cs.vertcat(x, u)
        reg = cs.DM(np.concatenate([np.zeros(nx), np.ones(nu)])) * TORQUE_REGULARISATION
        lag = h * cs.sumsqr(residual(x, u)) + cs.dot(pi, ends[-1]) + cs.dot(nu_rows, rows) + cs.dot(reg, z * z)
        Hx = cs.densify(cs.hessian(lag, z)[0])
        return cs.Function(f"{self.name}_lagrangian_hessian", [x, u, h, yv], [cs.vec(Hx)], ["x", "u", "h", "y"],
                           ["H"])

    def band_at_samples(self) -> bool:
        """Whether the wheel-speed band is held at the path samples inside the intervals (as ``vscmg slew``
        holds it) or at the nodes only. At the nodes only when the prediction's margin, m (Omega_max -
        Omega_min) / 2, is at least twice the most a wheel's speed can change over one interval at the
        wheel-torque bound, u_s_max / IW1 period: a speed inside the narrowed band at both ends of an
        interval then stays inside the band between them. The factor 2 covers the hub's coupling terms,
        g_s . omegaDot and gammaDot g_t . omega: on the reference spacecraft at most about 0.4 rad/s^2 (the
        wheels' gyroscopic torque at the gimbal-rate bound over the hub's smallest inertia, and
        gammaDot_max |omega|) against u_s_max / IW1 = 3.1 rad/s^2. The band's rows at every path sample
        would cost 40 % of the QP's work for nothing."""
        cfg = self.cfg
        margin = cfg.bound_margin * (cfg.Omega_max - cfg.Omega_min) / 2
        reach = max(cfg.u_s_max / v.IW1 for v in self.spacecraft.vscmgs) * cfg.period
        return margin < 2 * reach

    def _sensitivity_functions(self, nx: int, nu: int) -> tuple[cs.Function, cs.Function]:
        """One RK4 step with its forward sensitivities, (x, S, u, dt) -> (x_next, S_next, k1, K1), and the
        rates with theirs, (x, S, u) -> (xdot, d xdot / d (x, u)), as SX Functions: S = d x / d (x_0, u)
        (nx x (nx + nu)), K = J_x S + [0, J_u] the sensitivity of a rate, J the ODE's Jacobian. S keeps the
        structural pattern it has after any number of steps (the fixed point of S -> S + J_x S + [0, J_u]:
        no attitude enters the dynamics, so most rows have no sigma column)."""
        jac = self._ode_jac
        Jp = jac.sparsity_out(1)
        Jx, Ju = cs.DM(Jp, 1.0)[:, :nx], cs.DM(Jp, 1.0)[:, nx:]
        Ju_full = cs.horzcat(cs.DM(nx, nx), Ju)
        P = cs.DM(cs.Sparsity.diag(nx, nx + nu), 1.0)
        while True:
            Pn = P + cs.mtimes(Jx, P) + Ju_full
            Pn = cs.DM(Pn.sparsity(), 1.0)
            if Pn.nnz() == P.nnz():
                break
            P = Pn
        P = P.sparsity()
        xs, us, dt = cs.SX.sym("x", nx), cs.SX.sym("u", nu), cs.SX.sym("dt")
        S = cs.SX.sym("S", P)

        def rate(xv, Sv):
            fv, Jv = jac(xv, us)
            return fv, cs.project(cs.mtimes(Jv[:, :nx], Sv) + cs.horzcat(cs.SX(nx, nx), Jv[:, nx:]), P)

        k1, K1 = rate(xs, S)
        k2, K2 = rate(xs + dt / 2 * k1, S + dt / 2 * K1)
        k3, K3 = rate(xs + dt / 2 * k2, S + dt / 2 * K2)
        k4, K4 = rate(xs + dt * k3, S + dt * K3)
        xn = xs + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        Sn = cs.project(S + dt / 6 * (K1 + 2 * K2 + 2 * K3 + K4), P)
        opts = {"cse": True}
        step = cs.Function(f"{self.name}_rk4_sens", [xs, S, us, dt], [xn, Sn, k1, K1], ["x", "S", "u", "dt"],
                           ["x_next", "S_next", "k1", "K1"], opts)
        slope = cs.Function(f"{self.name}_rate_sens", [xs, S, us], list(rate(xs, S)), ["x", "S", "u"],
                            ["xdot", "K"], opts)
        return step, slope

    def _bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Lower and upper bounds of every stage's rows (m x N) and of the terminal rows."""
        cfg, s = self.cfg, self
        n, N, m = self.layout.n, cfg.intervals, cfg.bound_margin
        gd = (1 - m) * cfg.gammaDot_max
        band = cfg.Omega_max - cfg.Omega_min
        node_lo = [-gd] * n + [cfg.Omega_min + m * band / 2] * n
        node_up = [gd] * n + [cfg.Omega_max - m * band / 2] * n
        if cfg.manipulability_min is not None:
            node_lo, node_up = node_lo + [(1 + m) * cfg.manipulability_min], node_up + [BIG]
        u_up = [cfg.u_g_max] * n + [cfg.u_s_max] * n
        u_lo = [-v for v in u_up]
        lo, up = list(u_lo) + list(node_lo), list(u_up) + list(node_up)
        for which in self._row_kinds:
            lo += [node_lo[i] for i in which]
            up += [node_up[i] for i in which]
        lo, up = np.array(lo, dtype=float), np.array(up, dtype=float)
        LO, UP = np.tile(lo[:, None], (1, N)), np.tile(up[:, None], (1, N))
        k = len(node_lo)
        LO[2 * n:2 * n + k, 0], UP[2 * n:2 * n + k, 0] = -BIG, BIG  # x_0 is measured, not chosen
        del s
        return LO, UP, np.array(node_lo, dtype=float), np.array(node_up, dtype=float)

    # ------------------------------------------------------------------ the step (MX)

    def lengths(self, k) -> cs.MX:
        """The interval lengths of call ``k`` (1 x N): all the period (receding); the shrinking horizon's
        first N - k the period and the rest 0 while k < N, then the first ``hold_intervals``."""
        cfg, N = self.cfg, self.cfg.intervals
        if cfg.form is Form.RECEDING:
            return cs.DM.ones(1, N) * cfg.period
        active = cs.if_else(k < N, N - k, cfg.hold_intervals)
        return cfg.period * (cs.DM(np.arange(N)).T < active)

    def sqp_update(self) -> cs.Function:
        """One SQP iteration: (x, X, U, k) -> (X_new, U_new, status, mu, infeasibility, cost) at call ``k``
        (one Function, built once: the step and the warm-up call the same, so its C is written once)."""
        if self._sqp is None:
            self._sqp = self._sqp_update()
        return self._sqp

    def _inputs(self) -> tuple[cs.MX, cs.MX, cs.MX, cs.MX, cs.MX]:
        """The symbols of a call: the sample x, the plan (X, U), the call's index k, the plan's
        multipliers Y (ny x (N + 1): column k < N [pi_k; nu_k], the multipliers of interval k's shooting
        gap and of its rows; column N the terminal rows' in its first mN; no rows with Gauss-Newton)."""
        sz, N = self.sizes, self.cfg.intervals
        return (cs.MX.sym("x", sz.nx), cs.MX.sym("X", sz.nx, N + 1), cs.MX.sym("U", sz.nu, N), cs.MX.sym("k"),
                cs.MX.sym("Y", sz.ny, N + 1))

    def _sqp_update(self) -> cs.Function:
        sz, N = self.sizes, self.cfg.intervals
        x0, X, U, k, Y = self._inputs()
        h = self.lengths(k)
        H, g, A, B, c, C, cons, cost = self.stage.map(N)(X[:, :N], U, X[:, 1:], h, Y[:, :N])
        HN, gN, CN, consN, costN = self.terminal(X[:, N], Y[:sz.mN if self.exact else 0, N])
        sol = self.qp(H=H, g=g, A=A, B=B, c=c, C=C, lo=self.lo - cons, up=self.up - cons, HN=HN, gN=gN, CN=CN,
                      loN=self.loN - consN, upN=self.upN - consN, e0=x0 - X[:, 0])
        dZ, dxN = sol["z"], sol["xN"]
        Xn = X + cs.horzcat(dZ[:sz.nx, :], dxN)
        Un = U + dZ[sz.nx:, :]
        mu, infeas, qp_iterations = sol["mu"], sol["infeasibility"], sol["iterations"]
        total = cs.sum1(cs.vec(Xn)) + cs.sum1(cs.vec(Un)) + mu
        finite = (total - total) == 0  # false for a NaN or an infinity anywhere (no fast-math in the C)
        usable = cs.logic_and(finite, infeas <= USABLE_INFEASIBILITY)
        status = cs.if_else(usable, cs.if_else(mu <= CONVERGED_MU, 0, 1), 2)
        keep = status < 2
        Xn = cs.if_else(keep, Xn, X)
        Un = cs.if_else(keep, Un, U)
        Yn = Y
        if self.exact:
            Yn = cs.if_else(keep, self._multipliers(sol, H, g, A, C, HN, gN, CN), Y)
        return cs.Function(f"{self.name}_sqp", [x0, X, U, k, Y],
                           [Xn, Un, status, mu, infeas, cs.sum2(cost) + costN, qp_iterations, Yn],
                           ["x", "X", "U", "k", "Y"],
                           ["X_new", "U_new", "status", "mu", "infeasibility", "cost", "qp_iterations", "Y_new"])

    def _multipliers(self, sol, H, g, A, C, HN, gN, CN) -> cs.MX:
        """The QP's multipliers as the next plan's Y: the rows' nu = lambda_up - lambda_lo from the QP, the
        shooting gaps' pi from its stationarity in the states, backwards from the end:
        pi_{N-1} = H_N dx_N + g_N + C_N' nu_N and pi_{k-1} = [H_k dz_k + g_k + C_k' nu_k]_x + A_k' pi_k (the
        Lagrangian f + sum pi_k' (F_k(z_k) - x_{k+1}) + nu' c, the convention of the exact Hessian)."""
        sz, N, pt = self.sizes, self.cfg.intervals, self.patterns
        nx, nz, m, mN = sz.nx, sz.nx + sz.nu, sz.m, sz.mN
        lam, lamN = sol["lam"], sol["lamN"]
        nu, nuN = lam[:m, :] - lam[m:, :], lamN[:mN] - lamN[mN:]
        # SX pieces
        hv, Hs = _sx(pt["H"], "H")
        cv, Cs = _sx(pt["C"], "C")
        av, As = _sx(pt["A"], "A")
        hNv, HNs = _sx(pt["HN"], "HN")
        cNv, CNs = _sx(pt["CN"], "CN")
        p_next, gs, zs, ns = cs.SX.sym("pi", nx), cs.SX.sym("g", nz), cs.SX.sym("z", nz), cs.SX.sym("nu", m)
        grad = cs.mtimes(Hs, zs) + gs + cs.mtimes(Cs.T, ns)
        back = cs.Function(f"{self.name}_costate", [p_next, hv, gs, zs, cv, ns, av],
                           [grad[:nx] + cs.mtimes(As.T, p_next)], {"cse": True})
        gNs, xNs, nNs = cs.SX.sym("g", nx), cs.SX.sym("x", nx), cs.SX.sym("nu", mN)
        last = cs.Function(f"{self.name}_costate_N", [hNv, gNs, xNs, cNv, nNs],
                           [cs.mtimes(HNs, xNs) + gNs + cs.mtimes(CNs.T, nNs)], {"cse": True})
        pi_last = last(HN, gN, sol["xN"], CN, nuN)
        rev = list(range(N - 1, 0, -1))  # stages N-1 .. 1 give pi_{N-2} .. pi_0
        Z = sol["z"]
        if N > 1:
            pis = back.mapaccum(f"{self.name}_costate_pass", N - 1)(pi_last, H[:, rev], g[:, rev], Z[:, rev], C[:, rev],
                                                                    nu[:, rev], A[:, rev])
            Pi = cs.horzcat(pis[:, list(range(N - 2, -1, -1))], pi_last)
        else:
            Pi = pi_last
        terminal = cs.vertcat(nuN, cs.MX.zeros(sz.ny - mN))
        return cs.horzcat(cs.vertcat(Pi, nu), terminal)

    def step(self) -> cs.Function:
        """One MPC call: (x, X, U, k, Y) -> (u, X_next, U_next, status, mu, infeasibility, cost, X_plan,
        U_plan, qp_iterations, Y_next, Y_plan).

        x: the sampled prediction state; (X, U, Y): the warm start (the last call's X_next, U_next,
        Y_next; Y the multipliers, no rows with the Gauss-Newton Hessian); k: the call's index (0 at the
        first). u: the torques to hold over the period, within their bounds; (X_next, U_next, Y_next): the
        plan shifted by one interval, the next call's warm start; (X_plan, U_plan, Y_plan): this call's
        plan; qp_iterations: the QP iterations the call took (over its SQP iterations; each QP stops at
        convergence or at ``qp_iterations`` of the table). ``sqp_iterations`` SQP iterations (the status
        and numbers of the last)."""
        cfg, sz, N = self.cfg, self.sizes, self.cfg.intervals
        x0, X, U, k, Y = self._inputs()
        upd = self.sqp_update()
        Xi, Ui, Yi = cs.horzcat(x0, X[:, 1:]), U, Y
        worst, qp_iterations = cs.MX(0), cs.MX(0)
        for _ in range(cfg.sqp_iterations):
            Xi, Ui, status, mu, infeas, cost, taken, Yi = upd(x0, Xi, Ui, k, Yi)
            worst = cs.fmax(worst, status)
            qp_iterations = qp_iterations + taken
        status = cs.if_else(worst >= 2, 2, status)
        fell_back = status >= 2
        previous = U[:, 0]
        previous = cs.if_else(cs.sum1(previous) - cs.sum1(previous) == 0, previous, 0)  # a NaN plan: no torque
        u = cs.if_else(fell_back, previous, Ui[:, 0])
        n = sz.n
        umax = cs.DM([cfg.u_g_max] * n + [cfg.u_s_max] * n)
        u = cs.fmin(cs.fmax(u, -umax), umax)
        Xs = cs.horzcat(Xi[:, 1:], Xi[:, N])
        Us = cs.horzcat(Ui[:, 1:], cs.DM.zeros(sz.nu, 1))
        Ys = cs.horzcat(Yi[:, 1:N], Yi[:, N - 1], Yi[:, N])  # the last interval's repeated, the terminal's kept
        return cs.Function(f"{self.name}_step", [x0, X, U, k, Y],
                           [u, Xs, Us, status, mu, infeas, cost, Xi, Ui, qp_iterations, Ys, Yi],
                           ["x", "X", "U", "k", "Y"],
                           ["u", "X_next", "U_next", "status", "mu", "infeasibility", "cost", "X_plan", "U_plan",
                            "qp_iterations", "Y_next", "Y_plan"])

    def warm_up(self) -> cs.Function:
        """The first call's start: (x) -> (X, U, Y), ``warmup_iterations`` SQP iterations at k = 0 from
        the constant guess (every node at x, no torque, no multipliers), the first a full step. With the
        Gauss-Newton Hessian, and with the exact one on the shrinking horizon, the others take
        ``WARMUP_STEP`` of theirs and no multipliers (the exact Hessian's iterations are then on the
        cost's Hessian: far from the optimum the shooting gaps' multipliers, which the shrinking
        horizon's stiff end penalty makes large, give Hessians whose projection stalls the SQP: measured
        in docs/mpc.md). With the exact Hessian on the receding horizon they take full steps with the
        multipliers (its projected Hessian does not overshoot; it converges from the constant guess).
        Its last plan, with the last QP's multipliers, is the first call's warm start."""
        cfg, sz, N = self.cfg, self.sizes, self.cfg.intervals
        x0 = cs.MX.sym("x", sz.nx)
        X = cs.repmat(x0, 1, N + 1)
        U = cs.MX.zeros(sz.nu, N)
        Y = cs.MX.zeros(sz.ny, N + 1)
        if cfg.warmup_iterations > 0:
            upd = self.sqp_update()
            w = cs.MX.sym("w", self._pack(X, U, Y).numel())
            Xw, Uw, Yw = self._unpack(w)
            if self.exact and cfg.form is Form.RECEDING:  # full steps with the multipliers
                out = upd(x0, Xw, Uw, 0, Yw)
                damped = cs.Function("warm", [w, x0], [self._pack(out[0], out[1], out[7])])
            else:  # WARMUP_STEP of each step, no multipliers (the exact Hessian's with Y = 0: the cost's)
                out = upd(x0, Xw, Uw, 0, Y)
                Xn, Un = Xw + WARMUP_STEP * (out[0] - Xw), Uw + WARMUP_STEP * (out[1] - Uw)
                damped = cs.Function("warm", [w, x0], [self._pack(Xn, Un, out[7])])
            out = upd(x0, X, U, 0, Y)
            w = self._pack(out[0], out[1], out[7])
            if cfg.warmup_iterations > 1:
                w = damped.fold(cfg.warmup_iterations - 1)(w, x0)
            X, U, Y = self._unpack(w)
        return cs.Function(f"{self.name}_warm_up", [x0], [X, U, Y], ["x"], ["X_plan", "U_plan", "Y_plan"])

    def _pack(self, X, U, Y):
        return cs.vertcat(cs.vec(X), cs.vec(U), cs.vec(Y))

    def _unpack(self, w):
        sz, N = self.sizes, self.cfg.intervals
        k, j = sz.nx * (N + 1), sz.nu * N
        return (cs.reshape(w[:k], sz.nx, N + 1), cs.reshape(w[k:k + j], sz.nu, N),
                cs.reshape(w[k + j:], sz.ny, N + 1))


def _path_samples(ends: list, slopes: list, dt, M: int, rate_rows: list, floor_rows: list) -> list:
    """((the state at a path sample, its Jacobian in (x, u)), which bound rows hold there), where
    ``vscmg slew`` holds them (:mod:`vscmg.ocp.path`): ``rate_rows`` (the gimbal-rate rows, and the
    wheel-speed ones unless :meth:`MpcFunctions.band_at_samples` says the nodes suffice) at the step ends
    inside the interval and at the inner points of every RK4 step's cubic Hermite interpolant
    (``RATE_SAMPLES``), ``floor_rows`` (the manipulability floor, when there) the same way at
    ``HERMITE_SAMPLES``. ``ends`` and ``slopes``: (value, Jacobian) pairs of the step ends and of the
    ODE's rates there."""
    out = []
    groups = [(RATE_SAMPLES, rate_rows)]
    if floor_rows:
        groups.append((HERMITE_SAMPLES, floor_rows))
    for q, rows in groups:
        for theta, j in sample_points(M, q):
            if theta == 0.0:
                out.append((ends[j], rows))
                continue
            c = hermite(theta)
            terms = (ends[j], (slopes[j][0] * dt, slopes[j][1] * dt), ends[j + 1],
                     (slopes[j + 1][0] * dt, slopes[j + 1][1] * dt))
            out.append((tuple(sum(ci * t[i] for ci, t in zip(c, terms)) for i in range(2)), rows))
    return out


def _sx(sp: cs.Sparsity, name: str) -> tuple[cs.SX, cs.SX]:
    """A column of nonzeros and the SX matrix of pattern ``sp`` made of them."""
    v = cs.SX.sym(name, sp.nnz())
    return v, cs.SX(sp, v)


def _nonzeros(M):
    """The structural nonzeros of M, column by column (the QP solver's stage input)."""
    if M.nnz() == 0:
        return type(M)(0, 1)
    return M.nz[:] if isinstance(M, cs.MX) else cs.vertcat(*M.nonzeros())
