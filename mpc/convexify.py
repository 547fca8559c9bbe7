"""Projection of a symmetric matrix onto the positive definite matrices, as CasADi Functions that generate
C (the exact-Hessian MPC's convexification, docs/mpc.md "Hessian").

P(H) = V diag(max(d_i, floor)) V' with H = V diag(d) V' its eigen-decomposition: the nearest matrix (in
the Frobenius norm) whose eigenvalues are all at least ``floor``. The eigen-decomposition is a cyclic
Jacobi method in the round-robin (tournament) order: each round rotates n / 2 disjoint index pairs at once,
n - 1 rounds visit every pair once (a sweep). A fixed number of sweeps, so the cost is fixed (a flight
computer's need); whatever the sweeps leave off the diagonal, V is orthogonal to rounding (a product of
rotations), so P(H) is positive definite with eigenvalues >= floor all the same: fewer sweeps only move it
further from the nearest such matrix. An odd n is padded with one decoupled zero row and column.

One round is an SX Function (the n / 2 rotations and the next round's reordering, no loops); a projection
is an MX Function of calls to it, so its C holds the round once.
"""

from __future__ import annotations

import casadi as cs


def _pairs_order(n: int) -> list[int]:
    """The reordering between two rounds of the circle method on n (even) indices: position 0 stays, the
    others rotate by one, so that pairing positions (0, 1), (2, 3), ... meets every pair once in n - 1
    rounds."""
    seats = list(range(n))
    # the circle: seats 0 .. n-1 hold the indices in the order 0, 1, 3, 5, ..., n-1, ..., 4, 2 around a
    # table of pairs (2i, 2i+1); one turn moves every index but the first one seat along the circle
    ring = [1] + [2 * i + 1 for i in range(1, n // 2)] + [2 * i for i in range(n // 2 - 1, 0, -1)]
    new = seats[:]
    for a, b in zip(ring, ring[1:] + ring[:1]):
        new[b] = seats[a]
    return new


def jacobi_round(n: int, name: str = "jacobi_round") -> cs.Function:
    """(A, V) -> (A', V'): the rotations of the pairs (0, 1), (2, 3), ... of the symmetric A (n x n, n even)
    that zero those entries, A' = J' A J and V' = V J, then both reordered for the next round."""
    A, V = cs.SX.sym("A", n, n), cs.SX.sym("V", n, n)
    J = cs.SX(n, n)
    for i in range(n // 2):
        p, q = 2 * i, 2 * i + 1
        apq, app, aqq = A[p, q], A[p, p], A[q, q]
        theta = (aqq - app) / (2 * apq)
        t = cs.if_else(theta >= 0, 1, -1) / (cs.fabs(theta) + cs.sqrt(theta * theta + 1))
        t = cs.if_else(apq == 0, 0, t)  # a zero entry: no rotation (theta is then inf or NaN, not taken)
        c = 1 / cs.sqrt(t * t + 1)
        s = t * c
        J[p, p], J[q, q], J[p, q], J[q, p] = c, c, s, -s
    An = cs.mtimes(J.T, cs.mtimes(A, J))
    An = cs.tril2symm(cs.tril(An))
    Vn = cs.mtimes(V, J)
    order = _pairs_order(n)
    An, Vn = An[order, order], Vn[:, order]
    return cs.Function(name, [cs.vec(A), cs.vec(V)], [cs.vec(An), cs.vec(Vn)], ["A", "V"], ["A_next", "V_next"],
                       {"cse": True})


def psd_projection(n: int, sweeps: int, floor: float, name: str = "psd_projection") -> cs.Function:
    """(H: n x n symmetric, column-major) -> P(H): eigenvalues clipped to at least ``floor`` after
    ``sweeps`` Jacobi sweeps (the module's doc)."""
    m = n + (n % 2)
    rnd = jacobi_round(m, f"{name}_round")
    H = cs.MX.sym("H", n * n)
    Hm = cs.reshape(H, n, n)
    if m > n:
        Hm = cs.diagcat(Hm, cs.MX(1, 1))
    Hm = cs.densify(Hm)
    A, V = cs.vec(Hm), cs.vec(cs.MX.eye(m))
    for _ in range(sweeps * (m - 1)):
        A, V = rnd(A, V)
    Am, Vm = cs.reshape(A, m, m), cs.reshape(V, m, m)
    d = cs.fmax(cs.diag(Am), floor)
    Vn = Vm[:n, :]  # a padded index's eigenvector is e_n exactly (its row and column stay zero): dropped
    P = cs.mtimes(Vn, cs.mtimes(cs.diag(d), Vn.T))
    return cs.Function(name, [H], [cs.vec((P + P.T) / 2)], ["H"], ["P"])
