"""The exact-Hessian MPC (hessian = "exact", docs/mpc.md "Hessian"): its stage Hessian is the Hessian of
the interval's Lagrangian, its projection the nearest positive definite matrix, its multipliers the
NLP's, and its closed loop holds the bounds.

The references are independent of what they check: the stage Lagrangian's Hessian is differentiated by
CasADi from the Gauss-Newton stage's own outputs (the cost, the shooting gap and the rows the QP
linearises, built through the forward sensitivities, not through the exact Hessian's RK4 graph); the
projection is numpy's eigen-decomposition; stationarity is the gradient of the NLP's Lagrangian.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import casadi as cs
import numpy as np
import pytest

from vscmg.model.build import model_initial_state
from vscmg.model.mpc_table import Hessian
from vscmg.model.scenario import read_toml, scenario_from_dict
from vscmg.mpc.convexify import psd_projection
from vscmg.mpc.nlp import EIGEN_FLOOR, JACOBI_SWEEPS, MpcFunctions

ROOT = Path(__file__).resolve().parents[1]
RECEDING = ROOT / "examples" / "mpc" / "pyramid_slew60_receding.toml"


def receding(**mpc):
    """The reference receding MPC on a short horizon (8 intervals: the checks are per stage), with the
    manipulability floor on so that the nonlinear row is among the rows."""
    _, data = read_toml(RECEDING)
    data["mpc"].update({"hessian": "exact", "intervals": 8, "warmup_iterations": 10, "manipulability_min": 0.05,
                        **mpc})
    return scenario_from_dict(data, "receding.toml")


@pytest.fixture(scope="module")
def mpc():
    sc = receding()
    f = MpcFunctions(sc.spacecraft, sc.mpc)
    x0 = f.prediction_state(model_initial_state(f.model, f.spacecraft))
    X, U, Y = (np.array(v) for v in f.warm_up()(x0))
    return f, x0, X, U, Y


def _gauss_newton(f: MpcFunctions) -> MpcFunctions:
    """The same MPC with the Gauss-Newton Hessian: its stage and terminal Functions' cost, gap and rows
    are the same functions, differentiable (the exact one's projection has no derivative where the
    Jacobi rotations meet a zero)."""
    return MpcFunctions(f.spacecraft, dataclasses.replace(f.cfg, hessian=Hessian.GAUSS_NEWTON), name="gn")


def _stage_lagrangian_hessian(f: MpcFunctions) -> cs.Function:
    """(x, u, x_next, h, y) -> the Hessian in (x, u) of cost + pi' gap + nu' rows, from the Gauss-Newton
    stage Function of the same MPC (its outputs are the exact functions; only its H is Gauss-Newton)."""
    gn = _gauss_newton(f)
    sz = f.sizes
    x, u, xb, h = cs.MX.sym("x", sz.nx), cs.MX.sym("u", sz.nu), cs.MX.sym("xb", sz.nx), cs.MX.sym("h")
    y = cs.MX.sym("y", sz.ny)
    out = gn.stage(x, u, xb, h, cs.MX(0, 1))
    lag = out[7] + cs.dot(y[:sz.nx], out[4]) + cs.dot(y[sz.nx:], out[6])
    z = cs.vertcat(x, u)
    reg = 1e-9 * cs.vertcat(cs.DM.zeros(sz.nx), cs.DM.ones(sz.nu))  # TORQUE_REGULARISATION, as the stage adds it
    return cs.Function("ref", [x, u, xb, h, y], [cs.densify(cs.hessian(lag + cs.dot(reg, z * z), z)[0])])


def test_the_stage_hessian_is_the_lagrangians(mpc):
    """At the warm-up's plan, with its multipliers and at a random point with random multipliers, the
    exact stage Hessian (before its projection) equals CasADi's Hessian of the stage Lagrangian to 1e-9 of
    its largest entry (two differentiations of the same functions: rounding only)."""
    f, _, X, U, Y = mpc
    ref = _stage_lagrangian_hessian(f)
    nz = f.sizes.nx + f.sizes.nu
    rng = np.random.default_rng(3)
    cases = [(X[:, k], U[:, k], f.cfg.period, Y[:, k]) for k in (0, 3, 7)]
    cases.append((X[:, 2] + 0.01 * rng.standard_normal(f.sizes.nx), 0.1 * rng.standard_normal(f.sizes.nu),
                  f.cfg.period, rng.standard_normal(f.sizes.ny)))
    for x, u, h, y in cases:
        got = np.array(f.lagrangian_hessian(x, u, h, y)).reshape(nz, nz, order="F")
        want = np.array(ref(x, u, x, h, y))
        assert np.abs(got - want).max() <= 1e-9 * np.abs(want).max()


def test_the_hessian_check_fails_on_a_wrong_multiplier_sign(mpc):
    """The check above can fail: the shooting gaps' multipliers with the wrong sign (the Lagrangian
    f - pi' gap) give another Hessian, by far more than its tolerance."""
    f, _, X, U, Y = mpc
    ref = _stage_lagrangian_hessian(f)
    nz, nx = f.sizes.nx + f.sizes.nu, f.sizes.nx
    y = Y[:, 3].copy()
    flipped = np.concatenate([-y[:nx], y[nx:]])
    got = np.array(f.lagrangian_hessian(X[:, 3], U[:, 3], f.cfg.period, flipped)).reshape(nz, nz, order="F")
    want = np.array(ref(X[:, 3], U[:, 3], X[:, 3], f.cfg.period, y))
    assert np.abs(got - want).max() > 1e-3 * np.abs(want).max()


def test_the_projection_is_the_nearest_positive_definite_matrix(mpc):
    """The stage's projected Hessian equals numpy's eigen-decomposition with the eigenvalues clipped at
    EIGEN_FLOOR to 1e-3 of its largest entry (what JACOBI_SWEEPS = 3 sweeps leave on these 26 x 26
    matrices: at most 2e-4 on the reference receding MPC's stages; a wrong rotation or a missing pair
    leaves errors of the order of the entries), its eigenvalues are at least the floor whatever the
    sweeps leave, and the stage Hessian the QP receives is that projection. The stage Hessians are
    indefinite here (the check would pass trivially on positive definite ones)."""
    f, _, X, U, Y = mpc
    nz = f.sizes.nx + f.sizes.nu
    proj = psd_projection(nz, JACOBI_SWEEPS, EIGEN_FLOOR)
    indefinite = 0
    for k in range(f.cfg.intervals):
        H = np.array(f.lagrangian_hessian(X[:, k], U[:, k], f.cfg.period, Y[:, k])).reshape(nz, nz, order="F")
        w, V = np.linalg.eigh(H)
        indefinite += w.min() < -1e-6 * np.abs(w).max()
        want = (V * np.maximum(w, EIGEN_FLOOR)) @ V.T
        got = np.array(proj(H.ravel(order="F"))).reshape(nz, nz, order="F")
        assert np.abs(got - want).max() <= 1e-3 * np.abs(want).max()
        # eigenvalues to rounding relative to the matrix (numpy's and the reconstruction V D V')
        assert np.linalg.eigvalsh(got).min() >= EIGEN_FLOOR - 1e-12 * np.abs(got).max()
        stage = f.stage(X[:, k], U[:, k], X[:, k + 1], f.cfg.period, Y[:, k])
        H_qp = np.array(cs.DM(f.patterns["H"], stage[0]).full())
        assert np.abs(H_qp - got).max() <= 1e-12 * np.abs(got).max()
    assert indefinite >= 1


def test_a_positive_definite_matrix_is_left_as_it_is():
    """The method converges to the projection: with 10 sweeps (to rounding: the error after a sweep is
    about the square of the one before; random dense matrices need more sweeps than the stage Hessians'
    JACOBI_SWEEPS), a matrix whose eigenvalues are all above the floor is the matrix to 1e-9, and a
    negative definite one becomes the floor's multiple of the identity; an odd size (padded inside)
    too."""
    rng = np.random.default_rng(5)
    for n in (7, 26):
        proj = psd_projection(n, 10, 1e-6)
        M = rng.standard_normal((n, n))
        A = M @ M.T + 0.1 * np.eye(n)
        got = np.array(proj(A.ravel(order="F"))).reshape(n, n, order="F")
        assert np.abs(got - A).max() <= 1e-9 * np.abs(A).max()
        got = np.array(proj(-A.ravel(order="F"))).reshape(n, n, order="F")
        assert np.abs(got - 1e-6 * np.eye(n)).max() <= 1e-12


def test_the_steps_multipliers_are_the_qps(mpc):
    """One SQP iteration from the warm-up's plan (w, Y) gives the step dz and the multipliers Y+ with the
    QP's stationarity written in the NLP's terms: grad_w L(w, Y+) + H dz = 0, L the NLP's Lagrangian
    (cost + pi' gaps + nu' rows, differentiated by CasADi from the Gauss-Newton stages' outputs), H the
    block-diagonal Hessian the QP had (the projected stage and terminal Hessians). To 1e-9 of |grad f|
    (2e-11 measured): the interior-point iterates keep the QP's stationarity to rounding (its stop is on
    complementarity). The shooting gaps' multipliers with the wrong sign leave a residual of the order
    of |grad f|."""
    f, x0, X, U, Y = mpc
    gn = _gauss_newton(f)
    sz, N = f.sizes, f.cfg.intervals
    nx = sz.nx
    out = f.sqp_update()(x0, X, U, 0, Y)
    X1, U1, Y1 = (np.array(out[i]) for i in (0, 1, 7))
    w = cs.MX.sym("w", nx * N + sz.nu * N)
    Ys, xs0 = cs.MX.sym("Y", sz.ny, N + 1), cs.MX.sym("x0", nx)
    Xs = cs.horzcat(xs0, cs.reshape(w[:nx * N], nx, N))
    Us = cs.reshape(w[nx * N:], sz.nu, N)
    h = f.lengths(0)
    cost, lag = 0, 0
    for k in range(N):
        o = gn.stage(Xs[:, k], Us[:, k], Xs[:, k + 1], h[k], cs.MX(0, 1))
        cost += o[7]
        lag += o[7] + cs.dot(Ys[:nx, k], o[4]) + cs.dot(Ys[nx:, k], o[6])
    oN = gn.terminal(Xs[:, N], cs.MX(0, 1))
    cost += oN[4]
    lag += oN[4] + cs.dot(Ys[:sz.mN, N], oN[3])
    grads = cs.Function("g", [xs0, w, Ys], [cs.gradient(lag, w), cs.gradient(cost, w)])
    # H dz in w's order (x_1 .. x_N, then u_0 .. u_{N-1}); the QP's H of each stage at (X, U, Y)
    Hdz_x, Hdz_u = np.zeros((nx, N)), np.zeros((sz.nu, N))
    for k in range(N):
        Hk = np.array(cs.DM(f.patterns["H"], f.stage(X[:, k], U[:, k], X[:, k + 1], f.cfg.period, Y[:, k])[0]).full())
        dz = np.concatenate([X1[:, k] - X[:, k], U1[:, k] - U[:, k]])
        r = Hk @ dz
        if k > 0:
            Hdz_x[:, k - 1] += r[:nx]
        Hdz_u[:, k] += r[nx:]
    HN = np.array(cs.DM(f.patterns["HN"], f.terminal(X[:, N], Y[:sz.mN, N])[0]).full())
    Hdz_x[:, N - 1] += HN @ (X1[:, N] - X[:, N])
    Hdz = np.concatenate([Hdz_x.ravel(order="F"), Hdz_u.ravel(order="F")])
    wv = np.concatenate([X[:, 1:].ravel(order="F"), U.ravel(order="F")])
    gl, gf = (np.array(v).ravel() for v in grads(x0, wv, Y1))
    assert np.abs(gl + Hdz).max() <= 1e-9 * np.abs(gf).max()
    wrong = Y1.copy()
    wrong[:nx, :] *= -1
    gl, _ = (np.array(v).ravel() for v in grads(x0, wv, wrong))
    assert np.abs(gl + Hdz).max() > 0.5 * np.abs(gf).max()
