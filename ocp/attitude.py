"""Attitude helpers for slews (numbers, not symbols): MRPs, Euler parameters, the eigen-axis path.

Conventions are the model's (docs/notation.md): ``sigma_BN`` is the MRP set of B relative to N and
``dcm_BN`` maps N components to B. Euler parameters ``beta = (beta0, beta1, beta2, beta3)`` describe
the same rotation, with ``sigma = beta[1:] / (1 + beta0)``; ``-beta`` is the same attitude and gives the
shadow set ``-sigma / |sigma|^2``. MRPs are singular only at ``beta0 = -1`` (a full turn from N), so a
path is kept away from the singularity by choosing, once, on which of the two covers it runs
(:func:`eigen_axis_path`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vscmg.model.initial import dcm_BN_numeric


def tilde(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def dcm_from_mrp(sigma) -> np.ndarray:
    """[BN] from sigma_BN (the model's own formula)."""
    return dcm_BN_numeric(sigma)


def ep_from_dcm(C: np.ndarray) -> np.ndarray:
    """Euler parameters of a DCM by Sheppard's method, with beta0 >= 0."""
    C = np.asarray(C, dtype=float)
    tr = np.trace(C)
    b2 = np.array([(1 + tr) / 4, (1 + 2 * C[0, 0] - tr) / 4, (1 + 2 * C[1, 1] - tr) / 4,
                   (1 + 2 * C[2, 2] - tr) / 4])
    i = int(np.argmax(b2))
    b = np.empty(4)
    b[i] = math.sqrt(b2[i])
    if i == 0:
        b[1] = (C[1, 2] - C[2, 1]) / (4 * b[0])
        b[2] = (C[2, 0] - C[0, 2]) / (4 * b[0])
        b[3] = (C[0, 1] - C[1, 0]) / (4 * b[0])
    elif i == 1:
        b[0] = (C[1, 2] - C[2, 1]) / (4 * b[1])
        b[2] = (C[0, 1] + C[1, 0]) / (4 * b[1])
        b[3] = (C[2, 0] + C[0, 2]) / (4 * b[1])
    elif i == 2:
        b[0] = (C[2, 0] - C[0, 2]) / (4 * b[2])
        b[1] = (C[0, 1] + C[1, 0]) / (4 * b[2])
        b[3] = (C[1, 2] + C[2, 1]) / (4 * b[2])
    else:
        b[0] = (C[0, 1] - C[1, 0]) / (4 * b[3])
        b[1] = (C[2, 0] + C[0, 2]) / (4 * b[3])
        b[2] = (C[1, 2] + C[2, 1]) / (4 * b[3])
    return b if b[0] >= 0 else -b


def mrp_from_ep(beta) -> np.ndarray:
    b = np.asarray(beta, dtype=float)
    return b[1:] / (1 + b[0])


def shadow(sigma) -> np.ndarray:
    """The shadow set -sigma / |sigma|^2 (the same attitude)."""
    s = np.asarray(sigma, dtype=float)
    return -s / float(s @ s)


def axis_angle_dcm(axis, angle: float) -> np.ndarray:
    """DCM of a rotation by ``angle`` about the unit ``axis``: [B N] when B is N turned by angle."""
    e = np.asarray(axis, dtype=float)
    c, s = math.cos(angle), math.sin(angle)
    return c * np.eye(3) + (1 - c) * np.outer(e, e) - s * tilde(e)


def principal_rotation(C: np.ndarray) -> tuple[np.ndarray, float]:
    """(axis, angle) of a DCM, angle in [0, pi]; the axis is arbitrary for the identity."""
    b = ep_from_dcm(C)
    sv = float(np.linalg.norm(b[1:]))
    angle = 2 * math.atan2(sv, b[0])
    axis = b[1:] / sv if sv > 0 else np.array([1.0, 0.0, 0.0])
    return axis, angle


def attitude_error(sigma_a, sigma_b) -> float:
    """Principal angle [rad] between two attitudes (either MRP set of either)."""
    return principal_rotation(dcm_from_mrp(sigma_a) @ dcm_from_mrp(sigma_b).T)[1]


def attitude_errors(sigmas, sigma_target) -> np.ndarray:
    """[rad] principal angle between each row of ``sigmas`` and ``sigma_target``, numerically: one
    CasADi Function of the model's dcm_BN mapped over the samples (atan2 of the relative DCM's sine
    and cosine parts: accurate near 0 and near 180 deg)."""
    import casadi as cs

    from vscmg.model.linalg import dcm_BN

    S = np.atleast_2d(np.asarray(sigmas, dtype=float))
    if S.shape[0] == 0:
        return np.zeros(0)
    s = cs.SX.sym("sigma", 3)
    C = cs.mtimes(dcm_BN(s), cs.DM(dcm_from_mrp(sigma_target)).T)
    sin = cs.norm_2(cs.vertcat(C[1, 2] - C[2, 1], C[2, 0] - C[0, 2], C[0, 1] - C[1, 0])) / 2
    cos = (C[0, 0] + C[1, 1] + C[2, 2] - 1) / 2
    f = cs.Function("attitude_error", [s], [cs.atan2(sin, cos)])
    return np.array(f.map(S.shape[0])(S.T), dtype=float).ravel()


@dataclass(frozen=True)
class EigenAxisPath:
    """The rotation from a start attitude to a target about one fixed axis, the short way round.

    ``axis`` has the same components in the start and in the target body frame; ``angle`` is in
    [0, pi]. ``sigma_start`` and ``sigma_final`` are the MRP sets the path runs on (possibly shadow
    sets of the given start and target): along the whole path the MRPs are continuous and as far from
    their singularity as the two covers allow (|sigma| <= tan(67.5 deg) = 2.414 at worst, <= 1 when
    the start is N itself).
    """

    axis: np.ndarray
    angle: float
    dcm_start: np.ndarray
    flip: bool  # True: the path runs on the cover beta0 < 0 side (shadow sets of the beta0 >= 0 lift)

    def betas(self, s: np.ndarray) -> np.ndarray:
        """Euler parameters along the path at fractions s in [0, 1], continuous in s."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        b_start = ep_from_dcm(self.dcm_start)
        out = np.empty((s.size, 4))
        prev = b_start
        for k, sk in enumerate(s):
            b = ep_from_dcm(axis_angle_dcm(self.axis, self.angle * sk) @ self.dcm_start)
            if b @ prev < 0:
                b = -b
            out[k] = b
            prev = b
        return -out if self.flip else out

    def sigma(self, s: np.ndarray) -> np.ndarray:
        """sigma_BN along the path, (len(s), 3)."""
        b = self.betas(s)
        return b[:, 1:] / (1 + b[:, 0:1])

    def omega(self, ds_dt: np.ndarray) -> np.ndarray:
        """omega_BN_B along the path for a path-fraction rate ds/dt [1/s], (len, 3)."""
        return np.outer(np.asarray(ds_dt, dtype=float) * self.angle, self.axis)

    @property
    def sigma_start(self) -> np.ndarray:
        return self.sigma(np.array([0.0]))[0]

    @property
    def sigma_final(self) -> np.ndarray:
        return self.sigma(np.linspace(0.0, 1.0, 9))[-1]  # steps of at most 45 deg: the cover is followed


def eigen_axis_path(sigma_start, sigma_target, samples: int = 721) -> EigenAxisPath:
    """The eigen-axis path from ``sigma_start`` to ``sigma_target`` (either MRP set of either).

    The path is the shortest rotation (at most 180 deg). Of the two Euler-parameter covers the path can
    run on, the one whose smallest beta0 along the path is largest is kept: beta0 = -1 is where MRPs
    are singular.
    """
    C0 = dcm_from_mrp(sigma_start)
    Cf = dcm_from_mrp(sigma_target)
    axis, angle = principal_rotation(Cf @ C0.T)
    path = EigenAxisPath(axis=axis, angle=angle, dcm_start=C0, flip=False)
    b0 = path.betas(np.linspace(0.0, 1.0, samples))[:, 0]
    if b0.min() + b0.max() < 0:  # the other cover stays farther from beta0 = -1
        path = EigenAxisPath(axis=axis, angle=angle, dcm_start=C0, flip=True)
    return path


def long_way(path: EigenAxisPath) -> EigenAxisPath:
    """The same slew the long way round: about the opposite axis through 360 deg - angle, on the cover
    of the same start set (it ends on the other MRP set of the target)."""
    return EigenAxisPath(axis=-path.axis, angle=2 * math.pi - path.angle, dcm_start=path.dcm_start, flip=path.flip)
