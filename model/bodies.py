"""Kinematics and inertias of the hub, each gimbal and each wheel, in the body frame B.

Everything the equations of motion and the mass properties need about one body: its mass, the
position of its centre of mass relative to B, the body-frame (Prime) rate of that position split into
the part that multiplies the generalised accelerations and the part that does not, its inertia about
its own centre of mass in B components and the rate of that inertia, and its angular velocity
relative to B. Notation: docs/notation.md; seed section "Model Description".

Frames (docs/notation.md, seed Figure 1):
  gsHat = cos(gamma) gsHat0 + sin(gamma) gtHat0,  gtHat = -sin(gamma) gsHat0 + cos(gamma) gtHat0,
  w2Hat = cos(theta) gtHat + sin(theta) ggHat,     w3Hat = -sin(theta) gtHat + cos(theta) ggHat.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as cs

from .linalg import symmetric, tilde
from .params import Mode
from .pview import ParamView


@dataclass(frozen=True)
class Body:
    """One rigid body of the system, all vectors in B components.

    r_cB_B:       centre of mass from B.
    dr_dgamma:    d r_cB_B / d gamma (multiplies gammaDot in r', gammaDDot in r'').
    dr_dtheta:    d r_cB_B / d theta (multiplies Omega in r', OmegaDot in r'').
    rPrime:       body-frame velocity of the centre of mass, r'_cB_B.
    rPPrime_vel:  the part of r''_cB_B that does not multiply an acceleration.
    frame_B:      columns of the frame E the inertia is constant in (B components).
    J_E:          inertia about the centre of mass in E components (I_c = E J E^T).
    frame_rate:   angular velocity of E relative to B.
    omega_rel:    angular velocity relative to B.
    omegaPrime_gdd, omegaPrime_odd: coefficients of gammaDDot and OmegaDot in omega_rel'.
    omegaPrime_vel: the rest of omega_rel'.
    device:       index of the device the body belongs to (None for the hub).
    """

    name: str
    mass: cs.SX
    r_cB_B: cs.SX
    dr_dgamma: cs.SX
    dr_dtheta: cs.SX
    rPrime: cs.SX
    rPPrime_vel: cs.SX
    frame_B: cs.SX
    J_E: cs.SX
    frame_rate: cs.SX
    omega_rel: cs.SX
    omegaPrime_gdd: cs.SX
    omegaPrime_odd: cs.SX
    omegaPrime_vel: cs.SX
    device: int | None
    fixed_third_axis: bool = False  # E's third column is fixed in B (ggHat of the gimbal frame)
    omegaPrime_gdd_E: tuple = (0, 0, 0)  # omegaPrime_gdd in E components (exact: the frames are known)
    omegaPrime_odd_E: tuple = (0, 0, 0)  # omegaPrime_odd in E components

    def inertia_times_E(self, c) -> cs.SX:
        """I_c v for v given by its E components c: E (J c) (no projection onto E needed)."""
        Jc = self.J_E @ cs.vertcat(*c)
        E = self.frame_B
        return sum((Jc[k] * E[:, k] for k in range(3)), cs.SX.zeros(3))

    @cached_property
    def I_omegaPrime_gdd(self) -> cs.SX:
        """[I_c] omegaPrime_gdd: the angular-momentum column of gammaDDot (seed eq. 27)."""
        return self.inertia_times_E(self.omegaPrime_gdd_E)

    @cached_property
    def I_omegaPrime_odd(self) -> cs.SX:
        """[I_c] omegaPrime_odd: the angular-momentum column of OmegaDot (seed eq. 27)."""
        return self.inertia_times_E(self.omegaPrime_odd_E)

    def inertia_times(self, v: cs.SX) -> cs.SX:
        """I_c v = E (J (E^T v)), without forming I_c in B (the same maths, fewer operations).

        For a J diagonal in a frame whose third axis is ggHat (the gimbal frame, fixed axis), with
        e1 e1^T + e2 e2^T = 1 - e3 e3^T: I v = J2 v + (J3 - J2) e3 (e3.v) + (J1 - J2) e1 (e1.v).
        """
        E, J = self.frame_B, self.J_E
        if self.device is None:
            return J @ v  # the hub: E = 1
        e1, e2, e3 = E[:, 0], E[:, 1], E[:, 2]
        off = [J[i, j] for i in range(3) for j in range(3) if i != j]
        if all(x.is_zero() for x in off):
            if self.fixed_third_axis:
                return J[1, 1] * v + (J[2, 2] - J[1, 1]) * cs.dot(e3, v) * e3 \
                    + (J[0, 0] - J[1, 1]) * cs.dot(e1, v) * e1
            return J[0, 0] * cs.dot(e1, v) * e1 + J[1, 1] * cs.dot(e2, v) * e2 + J[2, 2] * cs.dot(e3, v) * e3
        if (J[0, 1].is_zero() and J[1, 2].is_zero() and J[1, 1].is_constant() and J[2, 2].is_constant()
                and float(J[1, 1]) == float(J[2, 2])):
            # axisymmetric rotor with J13 (baked numbers): J2 v + (J1 - J2) e1 (e1.v) + J13 (e1 e3^T + e3 e1^T) v
            d1, d3 = cs.dot(e1, v), cs.dot(e3, v)
            return J[1, 1] * v + (J[0, 0] - J[1, 1]) * d1 * e1 + J[0, 2] * (d3 * e1 + d1 * e3)
        return E @ (J @ (E.T @ v))

    @property
    def I_c_B(self) -> cs.SX:
        """Inertia about the centre of mass, in B: E J E^T, its six distinct entries formed once.

        The same cases as :meth:`inertia_times`: for J diagonal, sum_k J_k e_k e_k^T, or, with the fixed
        third axis, J2 1 + (J3 - J2) e3 e3^T + (J1 - J2) e1 e1^T; for the axisymmetric rotor with J13,
        J2 1 + (J1 - J2) e1 e1^T + J13 (e1 e3^T + e3 e1^T).
        """
        E, J = self.frame_B, self.J_E
        if self.device is None:
            return J
        e1, e2, e3 = E[:, 0], E[:, 1], E[:, 2]
        off = [J[i, j] for i in range(3) for j in range(3) if i != j]
        if all(x.is_zero() for x in off):
            if self.fixed_third_axis:
                def entry(r, c):
                    return (J[1, 1] if r == c else 0) + (J[2, 2] - J[1, 1]) * e3[r] * e3[c] \
                        + (J[0, 0] - J[1, 1]) * e1[r] * e1[c]
            else:
                def entry(r, c):
                    return J[0, 0] * e1[r] * e1[c] + J[1, 1] * e2[r] * e2[c] + J[2, 2] * e3[r] * e3[c]
        elif (J[0, 1].is_zero() and J[1, 2].is_zero() and J[1, 1].is_constant() and J[2, 2].is_constant()
                and float(J[1, 1]) == float(J[2, 2])):
            def entry(r, c):
                return (J[1, 1] if r == c else 0) + (J[0, 0] - J[1, 1]) * e1[r] * e1[c] \
                    + J[0, 2] * (e1[r] * e3[c] + e3[r] * e1[c])
        else:
            return E @ J @ E.T
        return symmetric({(r, c): entry(r, c) for r in range(3) for c in range(r, 3)})

    @property
    def IPrime_c_B(self) -> cs.SX:
        """Body-frame derivative of I_c_B: [w_E~] I - I [w_E~] (J is constant in E)."""
        wt = tilde(self.frame_rate)
        I = self.I_c_B
        return wt @ I - I @ wt


@dataclass(frozen=True)
class DeviceFrame:
    """The gimbal and wheel frames of one device at the current state (B components)."""

    gsHat: cs.SX
    gtHat: cs.SX
    ggHat: cs.SX
    w2Hat: cs.SX
    w3Hat: cs.SX
    dcm_BG: cs.SX  # columns gsHat, gtHat, ggHat
    dcm_BW: cs.SX  # columns gsHat, w2Hat, w3Hat
    cos_theta: cs.SX
    sin_theta: cs.SX


def device_frame(pv: ParamView, i: int, gamma: cs.SX, theta: cs.SX) -> DeviceFrame:
    gs0, gt0, gg = pv.dev(i, "gsHat0_B"), pv.dev(i, "gtHat0_B"), pv.dev(i, "ggHat_B")
    cg, sg = cs.cos(gamma), cs.sin(gamma)
    gs = cg * gs0 + sg * gt0
    gt = -sg * gs0 + cg * gt0
    ct, st = cs.cos(theta), cs.sin(theta)
    w2 = ct * gt + st * gg
    w3 = -st * gt + ct * gg
    return DeviceFrame(gs, gt, gg, w2, w3, cs.horzcat(gs, gt, gg), cs.horzcat(gs, w2, w3), ct, st)


def gimbal_array(pv: ParamView, shape, gamma) -> tuple[cs.SX, cs.SX, cs.SX, cs.SX]:
    """(gsHat_B, gtHat_B, ggHat_B, manipulability) of the gimbal array at gimbal angles ``gamma`` (N):
    3 x N matrices whose column i is device i's axis in B, and det(A A^T) with A = gtHat_B, the
    directions of the gimbal-rate torques (0 at a singular array; always 0 for fewer than 3 devices).
    For the reference pyramid it is 1.185 at gamma = 0 and at most (N/3)^3."""
    frames = [device_frame(pv, i, gamma[i], 0) for i in range(shape.n)]
    gs, gt, gg = (cs.horzcat(*[getattr(f, k) for f in frames]) for k in ("gsHat", "gtHat", "ggHat"))
    return gs, gt, gg, cs.det(gt @ gt.T)


def hub_body(pv: ParamView) -> Body:
    z3 = cs.SX.zeros(3)
    return Body("hub", pv.mHub, pv.r_BcB_B, z3, z3, z3, z3, cs.SX.eye(3), pv.IHubPntBc_B, z3, z3, z3, z3, z3,
                None)


def device_bodies(pv: ParamView, i: int, mode: Mode, gamma, gammaDot, Omega, theta) -> tuple[Body, Body]:
    """The gimbal and the wheel of device ``i``.

    Balanced and simple jitter (seed eqs. 14-17, docs/scenarios.md, "The seed's scenarios"): gimbal and
    wheel masses both sit at G (rGB_B); the wheel inertia diag(IW1, IW2, IW3) is held in the gimbal
    frame (it does not turn with theta).
    Fully coupled (seed eqs. 25-37): gimbal centre at rGcG from G (in G), wheel centre at
    L ggHat + l gsHat + d w2Hat from G with d = U_s / massW; wheel inertia in W with J13 = U_d.
    """
    f = device_frame(pv, i, gamma, theta)
    gs, gt, gg, w2, w3 = f.gsHat, f.gtHat, f.ggHat, f.w2Hat, f.w3Hat
    rGB = pv.dev(i, "rGB_B")
    mG, mW = pv.dev(i, "massG"), pv.dev(i, "massW")
    IW1, IW2, IW3 = pv.dev(i, "IW1"), pv.dev(i, "IW2"), pv.dev(i, "IW3")
    IG1, IG2, IG3 = pv.dev(i, "IG1"), pv.dev(i, "IG2"), pv.dev(i, "IG3")
    z3 = cs.SX.zeros(3)
    ggt = tilde(gg)

    # gimbal angular velocity relative to B is gammaDot ggHat; ggHat is fixed in B
    if mode is Mode.JITTER_FULLY_COUPLED:
        IG12, IG13, IG23 = pv.dev(i, "IG12"), pv.dev(i, "IG13"), pv.dev(i, "IG23")
        IG_G = cs.vertcat(cs.horzcat(IG1, IG12, IG13), cs.horzcat(IG12, IG2, IG23),
                          cs.horzcat(IG13, IG23, IG3))
        rGcG_B = f.dcm_BG @ pv.dev(i, "rGcG_G")
    else:
        IG_G = cs.diag(cs.vertcat(IG1, IG2, IG3))
        rGcG_B = z3
    rGc = rGB + rGcG_B
    dGc_dgamma = ggt @ rGcG_B  # d(G rGcG_G)/d gamma = ggHat x rGcG_B
    rGcPrime = gammaDot * dGc_dgamma
    rGcPP = gammaDot * (ggt @ rGcPrime)  # seed: m_G gammaDot [gg~] r'_GcB
    gimbal = Body(f"gimbal[{i}]", mG, rGc, dGc_dgamma, z3,
                  rGcPrime, rGcPP, f.dcm_BG, IG_G, gammaDot * gg, gammaDot * gg, gg, z3, z3, i, True, (0, 0, 1))

    if mode is Mode.JITTER_FULLY_COUPLED:
        d, l, L, J13 = pv.dev(i, "U_s") / mW, pv.dev(i, "l"), pv.dev(i, "L"), pv.dev(i, "U_d")
        IW_E = cs.vertcat(cs.horzcat(IW1, 0, J13), cs.horzcat(0, IW2, 0), cs.horzcat(J13, 0, IW3))
        wheel_frame = f.dcm_BW
        rWcG = L * gg + l * gs + d * w2
        dW_dgamma = l * gt - d * f.cos_theta * gs  # = ggHat x r_WcG
        dW_dtheta = d * w3
        rWcPrime = gammaDot * dW_dgamma + Omega * dW_dtheta
        # seed eq. 25, k_r: m_W[(2 d gammaDot Omega s(theta) - l gammaDot^2) gs - d gammaDot^2 c(theta) gt
        #                       - d Omega^2 w2]
        rWcPP = ((2 * d * gammaDot * Omega * f.sin_theta - l * gammaDot ** 2) * gs
                 - d * gammaDot ** 2 * f.cos_theta * gt - d * Omega ** 2 * w2)
        frame_rate = gammaDot * gg + Omega * gs  # W turns relative to B
        gg_E = (0, f.sin_theta, f.cos_theta)  # ggHat = s(theta) w2Hat + c(theta) w3Hat
    else:
        IW_E = cs.diag(cs.vertcat(IW1, IW2, IW3))
        wheel_frame = f.dcm_BG
        rWcG = z3
        dW_dgamma, dW_dtheta, rWcPrime, rWcPP = z3, z3, z3, z3
        frame_rate = gammaDot * gg  # the axisymmetric wheel's inertia turns with the gimbal only
        gg_E = (0, 0, 1)
    omega_WB = gammaDot * gg + Omega * gs
    # (gammaDot gg + Omega gs)' = gammaDDot gg + OmegaDot gs + Omega gammaDot gt
    wheel = Body(f"wheel[{i}]", mW, rGB + rWcG, dW_dgamma, dW_dtheta, rWcPrime, rWcPP, wheel_frame, IW_E,
                 frame_rate, omega_WB, gg, gs, Omega * gammaDot * gt, i,
                 mode is not Mode.JITTER_FULLY_COUPLED, gg_E, (1, 0, 0))
    return gimbal, wheel


@dataclass(frozen=True)
class Bodies:
    """The spacecraft's rigid bodies: the hub and, per device, its (gimbal, wheel). Iterating gives
    every body, the hub first, then each device's gimbal and wheel in device order."""

    hub: Body
    devices: tuple[tuple[Body, Body], ...]

    def __iter__(self):
        yield self.hub
        for gimbal, wheel in self.devices:
            yield gimbal
            yield wheel

    def __len__(self) -> int:
        return 1 + 2 * len(self.devices)
