"""Small symbolic helpers: skew matrices and MRP kinematics (CasADi SX)."""

from __future__ import annotations

import casadi as cs


def tilde(v):
    """Skew-symmetric cross-product matrix: tilde(a) @ b = a x b."""
    return cs.vertcat(
        cs.horzcat(0, -v[2], v[1]),
        cs.horzcat(v[2], 0, -v[0]),
        cs.horzcat(-v[1], v[0], 0),
    )


def symmetric(upper: dict) -> cs.SX:
    """The symmetric matrix with the entries ``upper[(r, c)]``, r <= c (each expression used twice)."""
    n = 1 + max(c for _, c in upper)
    return cs.vertcat(*[cs.horzcat(*[upper[min(r, c), max(r, c)] for c in range(n)]) for r in range(n)])


def reciprocal(y):
    """1 / y as a value to multiply by (one division, then products instead of divisions).

    Written 2 / (2 y), which is exactly 1 / y (scaling by 2 is exact): CasADi rewrites x * (1 / y) into
    x / y as the graph is built, which would bring every division back."""
    return 2 / (2 * y)


def dcm_BN(sigma):
    """Direction cosine matrix [BN] from the MRP sigma_BN (maps N components to B)."""
    s2 = cs.dot(sigma, sigma)
    st = tilde(sigma)
    return cs.SX.eye(3) + (8 * st @ st - 4 * (1 - s2) * st) * reciprocal((1 + s2) ** 2)


def mrp_B(sigma):
    """[B(sigma)] with sigma_dot = 1/4 [B(sigma)] omega."""
    s2 = cs.dot(sigma, sigma)
    return (1 - s2) * cs.SX.eye(3) + 2 * tilde(sigma) + 2 * sigma @ sigma.T


def mrp_shadow(sigma):
    """(|sigma|^2, -sigma / |sigma|^2): an MRP set's squared norm and its shadow set, the other MRP set
    of the same attitude (SX or MX). The one place the MRP switch's map is written: the model's
    ``rk4_step`` and ``rk4_increment`` take it when |sigma| > 1 after the step and its ``mrp_switch``
    Function is it (the FMU's state event calls that Function's generated C); the FSW chain's
    ``sub_mrp`` maps its result with it."""
    s2 = cs.dot(sigma, sigma)
    return s2, -sigma / s2
