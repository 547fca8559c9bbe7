"""The accelerations a = M^-1 f: the model's block elimination of the arrowhead M (devices first, then
the hub's 6x6 Schur complement, one reciprocal per pivot) against LAPACK's dense solve of the same M
and f (numpy, partial pivoting: an independent algorithm)."""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest

from vscmg.model import eom
from vscmg.model.build import build_model
from vscmg.model.layout import Layout
from vscmg.model.library import random_spacecraft
from vscmg.model.params import Mode

from states import random_states

TOL = 1e-12  # both solves are backward stable; M's condition number here is about 1e3-1e4


def _rel(p, q):
    p, q = np.asarray(p, float).ravel(), np.asarray(q, float).ravel()
    return np.abs(p - q).max() / max(np.abs(q).max(), 1e-300)


@pytest.mark.parametrize("mode", [None, *Mode], ids=lambda m: m.value if m else "mixed")
def test_accelerations_equal_a_dense_lapack_solve(mode):
    rng = np.random.default_rng(11)
    sc = random_spacecraft(rng, 4, mode, gravity=True)
    model = build_model(sc)
    for x, u in random_states(rng, sc, model.layout, 20):
        M = np.array(cs.densify(model.call("mass_matrix", x)))
        f = np.array(model.call("rhs", x, u)).ravel()
        cond = np.linalg.cond(M)
        assert _rel(model.call("accel", x, u), np.linalg.solve(M, f)) < TOL * max(1.0, cond / 1e4)


def _solve_of_symbols(shape_sc):
    lay = Layout(shape_sc.shape)
    sp = build_model(shape_sc)["mass_matrix"].sparsity_out(0)
    M, f = cs.SX.sym("M", sp), cs.SX.sym("f", lay.nq)
    return lay, M, f, eom.solve_accelerations(M, f, lay)


def test_one_division_per_pivot():
    """On a symbolic M of the fully coupled pattern: 2 pivots per device and 6 for the hub, each
    inverted once (casadi's ldl divides every entry of L and of the solution by its pivot: 62 here)."""
    sc = random_spacecraft(np.random.default_rng(3), 3, Mode.JITTER_FULLY_COUPLED)
    lay, M, f, a = _solve_of_symbols(sc)
    fn = cs.Function("solve", [M, f], [a])
    divisions = sum(fn.instruction_id(k) == cs.OP_DIV for k in range(fn.n_instructions()))
    assert divisions == 2 * lay.n + 6


def test_symbolic_solve_satisfies_M_a_equals_f():
    """The elimination on symbols, evaluated at a random SPD matrix of the arrowhead pattern."""
    sc = random_spacecraft(np.random.default_rng(4), 3, Mode.JITTER_FULLY_COUPLED)
    lay, M, f, a = _solve_of_symbols(sc)
    fn = cs.Function("solve", [M, f], [a])
    rng = np.random.default_rng(5)
    pattern = np.array(cs.DM(M.sparsity(), 1.0)) != 0
    for _ in range(10):
        B = rng.normal(size=(lay.nq, lay.nq)) * pattern
        A = B @ B.T * pattern + lay.nq * np.eye(lay.nq)  # SPD on the pattern (diagonally dominant)
        A = 0.5 * (A + A.T)
        fv = rng.normal(size=lay.nq)
        rows, cols = M.sparsity().get_triplet()
        x = np.array(fn(cs.DM(M.sparsity(), [A[r, c] for r, c in zip(rows, cols)]), fv)).ravel()
        assert _rel(A @ x, fv) < 1e-13  # backward error of a stable solve of a well-conditioned system


def test_a_matrix_coupling_two_devices_is_refused():
    sc = random_spacecraft(np.random.default_rng(6), 2, Mode.JITTER_FULLY_COUPLED)
    lay = Layout(sc.shape)
    M = cs.SX.sym("M", lay.nq, lay.nq)  # dense: device rows coupled directly
    with pytest.raises(ValueError, match="couples devices 0 and 1"):
        eom.solve_accelerations(M, cs.SX.sym("f", lay.nq), lay)
