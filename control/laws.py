"""Basilisk's VSCMG flight-software laws as CasADi Functions with named inputs and outputs.

One Function per Basilisk module, in Basilisk's names (docs/control.md has the equations and the
quirks, each stated):

=====================  =============================================  ==========================================
Function               inputs                                         outputs
=====================  =============================================  ==========================================
guidance               sigma_BN, omega_BN_B, sigma_RN, omega_RN_N,    sigma_BR, omega_BR_B, omega_RN_B,
                       domega_RN_N                                    domega_RN_B
mrpFeedback            sigma_BR, omega_BR_B, omega_RN_B, domega_RN_B, torqueRequestBody, z_next,
                       ISCPntB_B, z, dt, K, P, Ki, integralLimit,     intFeedbackTorque
                       controlLawType, knownTorquePntB_B,
                       rwMomentum_B
vscmgVelocitySteering  omega_BN_B, omega_RN_B, torqueRequestBody,     wheelAccels, gimbalRates, delta, W_s
                       gamma, Omega, h_bar2, mu, W0_s, W_g
vscmgGimbalRateServo   gimbalRates_ref, wheelAccels_ref, omega_BN_B,  u_g, u_s
                       gamma, gammaDot, Omega, K_gammaDot
=====================  =============================================  ==========================================

``guidance`` is ``inertial3D`` followed by ``attTrackingError`` (sigma_R0R = 0). ``mrpFeedback`` holds
the integral as its own state: ``z`` in, ``z_next`` out (Basilisk's accumulated ``K dt sigma_BR``),
and takes the step ``dt`` since its previous call (0 on the first two calls of a run that starts at
t = 0: Basilisk's ``priorTime == 0`` test). The steering law and the servo take each device's
gimbal frame (gsHat, gtHat, ggHat as functions of gamma) from the model (``vscmg.model.bodies``), and
its inertias Js = IG1 + IW1, Jt = IG2 + IW2, Jg = IG3 + IW3, Iws = IW1 from the spacecraft's numbers
(Basilisk's ``fswSetupVSCMGs``).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs

from vscmg.model.bodies import device_frame
from vscmg.model.linalg import dcm_BN, mrp_shadow
from vscmg.model.params import Spacecraft, pack
from vscmg.model.pview import ParamView

SX = cs.SX


def sub_mrp(sigma_1: SX, sigma_2: SX) -> SX:
    """The MRP of the rotation sigma_1 relative to sigma_2 (sigma_BR from sigma_BN and sigma_RN), on the
    set with |sigma| <= 1.

    The composition formula's denominator 1 + |s1|^2 |s2|^2 - 2 s1.s2 (for the relative rotation)
    vanishes when the two attitudes are 360 deg apart on the MRP sets used; there sigma_1's shadow set
    (the same attitude) is used instead. The result is mapped to its shadow set when |sigma| > 1.
    """
    def compose(s1):
        s11, s22 = cs.dot(s1, s1), cs.dot(sigma_2, sigma_2)
        den = 1 + s11 * s22 + 2 * cs.dot(s1, sigma_2)
        num = (1 - s22) * s1 - (1 - s11) * sigma_2 + 2 * cs.cross(s1, sigma_2)
        return num, den

    num, den = compose(sigma_1)
    num_s, den_s = compose(mrp_shadow(sigma_1)[1])
    use_shadow = cs.fabs(den) < 0.1
    s = cs.if_else(use_shadow, num_s / den_s, num / den)
    s2, shadow = mrp_shadow(s)
    return cs.if_else(s2 > 1, shadow, s)


def guidance() -> cs.Function:
    """inertial3D + attTrackingError: the tracking errors of B relative to the reference R."""
    sigma_BN, omega_BN_B = SX.sym("sigma_BN", 3), SX.sym("omega_BN_B", 3)
    sigma_RN, omega_RN_N, domega_RN_N = SX.sym("sigma_RN", 3), SX.sym("omega_RN_N", 3), SX.sym("domega_RN_N", 3)
    BN = dcm_BN(sigma_BN)
    sigma_BR = sub_mrp(sigma_BN, sigma_RN)
    omega_RN_B = BN @ omega_RN_N
    omega_BR_B = omega_BN_B - omega_RN_B
    domega_RN_B = BN @ domega_RN_N
    return cs.Function("guidance", [sigma_BN, omega_BN_B, sigma_RN, omega_RN_N, domega_RN_N],
                       [sigma_BR, omega_BR_B, omega_RN_B, domega_RN_B],
                       ["sigma_BN", "omega_BN_B", "sigma_RN", "omega_RN_N", "domega_RN_N"],
                       ["sigma_BR", "omega_BR_B", "omega_RN_B", "domega_RN_B"])


def mrp_feedback() -> cs.Function:
    """mrpFeedback: the torque requested on the body, the integral state and the integral feedback.

    ``z`` is the integral state (Basilisk's K * integral of sigma_BR dt, clipped per component to
    integralLimit); it is used only when Ki > 0 and passes unchanged otherwise. ``knownTorquePntB_B`` is
    the known external torque the law cancels (added to Lr before the sign change). ``rwMomentum_B`` is
    the momentum Basilisk's mrpFeedback adds to [I] omega_BN_B in its gyroscopic term: its reaction
    wheels' sum of Js (gsHat . omega_BN_B + Omega) gsHat. The model has no reaction wheels, and
    Basilisk's mrpFeedback has no VSCMG input, so the chain passes zero; the input is there so that the
    law is Basilisk's whole law. ``intFeedbackTorque`` is Basilisk's ``intFeedbackTorqueOutMsg``:
    -P Ki z_used (zero with the integral off).
    """
    sigma_BR, omega_BR_B = SX.sym("sigma_BR", 3), SX.sym("omega_BR_B", 3)
    omega_RN_B, domega_RN_B = SX.sym("omega_RN_B", 3), SX.sym("domega_RN_B", 3)
    I = SX.sym("ISCPntB_B", 3, 3)
    z, dt = SX.sym("z", 3), SX.sym("dt")
    K, P, Ki, lim, law = SX.sym("K"), SX.sym("P"), SX.sym("Ki"), SX.sym("integralLimit"), SX.sym("controlLawType")
    known, h_rw = SX.sym("knownTorquePntB_B", 3), SX.sym("rwMomentum_B", 3)
    on = Ki > 0
    acc = z + K * dt * sigma_BR
    clipped = cs.vertcat(*[cs.if_else(cs.fabs(acc[j]) > lim, cs.sign(acc[j]) * lim, acc[j]) for j in range(3)])
    z_next = cs.if_else(on, clipped, z)
    zz = cs.if_else(on, z_next + I @ omega_BR_B, SX.zeros(3))
    w = omega_BR_B + omega_RN_B
    Lr = K * sigma_BR + P * omega_BR_B + P * Ki * zz
    v = cs.if_else(law == 1, w, omega_RN_B + Ki * zz)
    Lr = Lr - cs.cross(v, I @ w + h_rw)
    Lr = Lr + I @ (cs.cross(w, omega_RN_B) - domega_RN_B)
    Lr = Lr + known
    names_in = ["sigma_BR", "omega_BR_B", "omega_RN_B", "domega_RN_B", "ISCPntB_B", "z", "dt", "K", "P", "Ki",
                "integralLimit", "controlLawType", "knownTorquePntB_B", "rwMomentum_B"]
    return cs.Function("mrpFeedback", [sigma_BR, omega_BR_B, omega_RN_B, domega_RN_B, I, z, dt, K, P, Ki, lim, law,
                                       known, h_rw],
                       [-Lr, z_next, -P * Ki * zz], names_in, ["torqueRequestBody", "z_next", "intFeedbackTorque"])


@dataclass(frozen=True)
class DeviceInertias:
    """The FSW's view of the devices (Basilisk's VSCMGArrayConfigMsgPayload), symbolic or numbers."""

    Js: list
    Jt: list
    Jg: list
    Iws: list


def fsw_inertias(pv: ParamView, n: int) -> DeviceInertias:
    """Js = IG1 + IW1, Jt = IG2 + IW2, Jg = IG3 + IW3, Iws = IW1 (fswSetupVSCMGs)."""
    def d(i, k):
        return pv.dev(i, k)

    return DeviceInertias([d(i, "IG1") + d(i, "IW1") for i in range(n)], [d(i, "IG2") + d(i, "IW2") for i in range(n)],
                          [d(i, "IG3") + d(i, "IW3") for i in range(n)], [d(i, "IW1") for i in range(n)])


def _frames(pv: ParamView, n: int, gamma: SX):
    """(gsHat, gtHat) of each device from the model's device frame (theta does not enter them)."""
    out = []
    for i in range(n):
        f = device_frame(pv, i, gamma[i], SX(0))
        out.append((f.gsHat, f.gtHat))
    return out


def baked_view(sc: Spacecraft) -> ParamView:
    """The model's parameter view of ``sc`` with its numbers as constants (the BAKED build's)."""
    return ParamView(sc.shape, SX(cs.DM(pack(sc))))


def velocity_steering(sc: Spacecraft, pv: ParamView | None = None) -> cs.Function:
    """vscmgVelocitySteering: the desired wheel accelerations and gimbal rates of every device.

    Q eta_dot = -torqueRequestBody with the weighted minimum-norm solution
    eta_dot = W Q^T (Q W Q^T)^-1 (-torqueRequestBody), W = diag(W0_s exp(-mu delta), W_g),
    delta = det(D1 D1^T / h_bar^2). omega_RN_B (the guidance's) enters the D4 term; omega_BN_B the rest.
    With one device the torque about ggHat cannot be produced: the solution is the minimum-norm one in
    the plane normal to ggHat (what Basilisk gives when ggHat is a body axis).
    """
    n = sc.n
    pv = pv or baked_view(sc)
    J = fsw_inertias(pv, n)
    w, wRN, L = SX.sym("omega_BN_B", 3), SX.sym("omega_RN_B", 3), SX.sym("torqueRequestBody", 3)
    gamma, Omega = SX.sym("gamma", n), SX.sym("Omega", n)
    h_bar2, mu, W0_s, W_g = SX.sym("h_bar2"), SX.sym("mu"), SX.sym("W0_s", n), SX.sym("W_g", n)
    D0, D1, D = [], [], []
    frames = _frames(pv, n, gamma)
    for i, (gs, gt) in enumerate(frames):
        ws, wt = cs.dot(gs, w), cs.dot(gt, w)
        Js, Jt, Jg, Iws = J.Js[i], J.Jt[i], J.Jg[i], J.Iws[i]
        d1 = (Iws * Omega[i] + Js / 2 * ws) * gt + Js / 2 * wt * gs
        d2 = Jt / 2 * (wt * gs + ws * gt)
        d3 = Jg * (wt * gs - ws * gt)
        d4 = (Js - Jt) / 2 * (cs.dot(gt, wRN) * gs + cs.dot(gs, wRN) * gt)
        D0.append(Iws * gs)
        D1.append(d1)
        D.append(d1 - d2 + d3 + d4)
    Q = cs.horzcat(*D0, *D)
    D1m = cs.horzcat(*D1)
    delta = cs.det(D1m @ D1m.T / h_bar2)
    W_s = W0_s * cs.exp(-mu * delta)
    Wd = cs.vertcat(W_s, W_g)
    QW = Q @ cs.diag(Wd)
    A = QW @ Q.T
    if n == 1:
        # one device: every column of Q lies in the plane normal to ggHat, so Q W Q^T is singular (rank
        # 2). Basilisk's LDL^T zeroes an exactly zero pivot, which (ggHat along a body axis, the one case
        # where the pivot is exactly zero) gives the minimum-norm solution in that plane; adding
        # ggHat ggHat^T gives that solution for any ggHat (Q^T ggHat = 0: nothing else changes).
        gg = pv.dev(0, "ggHat_B")
        A = A + gg @ gg.T
    eta = QW.T @ cs.solve(A, -L)
    return cs.Function("vscmgVelocitySteering", [w, wRN, L, gamma, Omega, h_bar2, mu, W0_s, W_g],
                       [eta[:n], eta[n:], delta, W_s],
                       ["omega_BN_B", "omega_RN_B", "torqueRequestBody", "gamma", "Omega", "h_bar2", "mu", "W0_s",
                        "W_g"],
                       ["wheelAccels", "gimbalRates", "delta", "W_s"])


def gimbal_rate_servo(sc: Spacecraft, pv: ParamView | None = None) -> cs.Function:
    """vscmgGimbalRateServo: the gimbal and wheel torques that track the steering's references,
    cancelling the gyroscopic terms of the balanced device at the sample instant."""
    n = sc.n
    pv = pv or baked_view(sc)
    J = fsw_inertias(pv, n)
    gd_ref, Od_ref = SX.sym("gimbalRates_ref", n), SX.sym("wheelAccels_ref", n)
    w = SX.sym("omega_BN_B", 3)
    gamma, gammaDot, Omega, K = SX.sym("gamma", n), SX.sym("gammaDot", n), SX.sym("Omega", n), SX.sym("K_gammaDot")
    ug, us = [], []
    for i, (gs, gt) in enumerate(_frames(pv, n, gamma)):
        ws, wt = cs.dot(gs, w), cs.dot(gt, w)
        gdd = -K * (gammaDot[i] - gd_ref[i])
        us.append(J.Iws[i] * (Od_ref[i] + gammaDot[i] * wt))
        ug.append(J.Jg[i] * gdd - (J.Js[i] - J.Jt[i]) * ws * wt - J.Iws[i] * Omega[i] * wt)
    return cs.Function("vscmgGimbalRateServo", [gd_ref, Od_ref, w, gamma, gammaDot, Omega, K],
                       [cs.vertcat(*ug), cs.vertcat(*us)],
                       ["gimbalRates_ref", "wheelAccels_ref", "omega_BN_B", "gamma", "gammaDot", "Omega",
                        "K_gammaDot"], ["u_g", "u_s"])
