"""Frames and small symbolic helpers of the verification, written independently of ``model/bodies.py``.

The gimbal frame is G0 turned by gamma about ggHat, by Rodrigues' formula
    R(a, t) = cos t I + sin t [a~] + (1 - cos t) a a^T,   gsHat = R(gg, gamma) gsHat0, ...
and the wheel frame W is G turned by theta about gsHat (w2Hat starts along gtHat0, w3Hat along ggHat,
docs/notation.md). On right-handed orthonormal frames these equal the model's ``cos gsHat0 + sin gtHat0``
forms; the formulas are different on purpose, so that a slip in one is not copied into the other.
"""

from __future__ import annotations

import casadi as cs

from vscmg.model.linalg import tilde


def rodrigues(axis, angle):
    """Rotation matrix about the unit vector ``axis`` by ``angle`` (acts on B components)."""
    c, s = cs.cos(angle), cs.sin(angle)
    return c * cs.SX.eye(3) + s * tilde(axis) + (1 - c) * (axis @ axis.T)


def vee(S):
    """The vector of the skew part of S: vee([a~]) = a."""
    return 0.5 * cs.vertcat(S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1])


def gimbal_frame(gs0, gt0, gg, gamma):
    """(gsHat, gtHat, ggHat, C_BG) at gimbal angle gamma; C_BG has columns gsHat, gtHat, ggHat."""
    R = rodrigues(gg, gamma)
    gs, gt = R @ gs0, R @ gt0
    return gs, gt, gg, cs.horzcat(gs, gt, gg)


def wheel_frame(C_BG, theta):
    """(w2Hat, w3Hat, C_BW): W is G turned by theta about its first axis gsHat."""
    gs = C_BG[:, 0]
    C_BW = rodrigues(gs, theta) @ C_BG
    return C_BW[:, 1], C_BW[:, 2], C_BW


def jdot(expr, coords, rates):
    """Time derivative of ``expr`` (any shape) along ``coords`` moving at ``rates`` (CasADi jtimes)."""
    if expr.numel() == 0:
        return expr
    v = cs.jtimes(cs.vec(expr), coords, rates)
    return cs.reshape(v, expr.shape[0], expr.shape[1])
