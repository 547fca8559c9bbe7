"""Check 5: an independent derivation of the equations of motion by Kane's method.

Nothing here comes from ``model/eom.py``, ``model/bodies.py`` or the seed's equations: only the
parameter layout (``params``, ``pview``, ``layout``) and two small formulas of ``linalg`` (the MRP
direction cosine matrix and the MRP kinematics matrix) are shared. CasADi's differentiation does the
calculus:

* generalised coordinates  q = [r_BN_N, sigma_BN, gamma_i, theta_i]   (theta for every device, also
  balanced ones: the wheel turns whatever its mode),
* generalised speeds       z = [v_BN_N, omega_BN_B, gammaDot_i, Omega_i]  (omega in B: quasi-velocities),
* kinematic equations      qdot = [v_BN_N, 1/4 [B(sigma)] omega_BN_B, gammaDot_i, Omega_i].

For every body b (hub, each gimbal, each wheel) we write only its centre-of-mass position R_b(q) in N,
its orientation C_Nb(q) and its constant inertia in its own frame. Then
    V_b = jtimes(R_b, q, qdot)                     velocity of the centre of mass,
    [w_b~] = jtimes(C_Nb, q, qdot) C_Nb^T          angular velocity (in N),
    V_b,r = dV_b/dz_r,  w_b,r = dw_b/dz_r          partial velocities (Jacobians),
    A_b = jtimes(V_b, (q, z), (qdot, zdot)),   alpha_b likewise        accelerations,
and Kane's equations  F_r + F*_r = 0,  F*_r = -sum_b [m_b A_b . V_b,r + (I_b alpha_b + w_b x I_b w_b) . w_b,r],
with the active forces: the gimbal motor (+u_g ggHat on the gimbal, -u_g ggHat on the hub), the wheel
motor (+u_s gsHat on the wheel, -u_s gsHat on the gimbal), gravity, and in simple-jitter mode the
force U_s Omega^2 w2Hat at the hub point G and the torque U_d Omega^2 w2Hat on the hub.

Mass distribution per mode (docs/scenarios.md): fully coupled as the reference (gimbal centre at rGcG from G,
wheel centre at L gg + l gs + d w2, wheel inertia with J13 = U_d in W, gimbal products of inertia);
balanced and simple jitter with both centres at G and the diagonal inertias, the wheel's in W (a real
spinning rotor: the model's wheel inertia held in the gimbal frame is the same only when IW2 = IW3).

Gravity (``gravity``):
* ``"reference"`` - docs/scenarios.md, [gravity]: the point-mass field evaluated at the total centre of mass C,
  g_C = -mu r_CN / |r_CN|^3, acting on every body's mass at its own centre (a uniform field), except
  that the wheel's weight is left out of its own gimbal's equation (the reference torques the gimbal
  through the gimbal's mass lever rGcG only, and the wheel about gsHat through d w2Hat);
* ``"uniform"`` - the same uniform field g_C on every body, wheel weight included everywhere;
* ``"per_body"`` - the point-mass field at each body's own centre of mass (tidal forces included,
  no gravity-gradient torque on a body's own inertia).
"""

from __future__ import annotations

import casadi as cs

from vscmg.model.layout import Layout
from vscmg.model.linalg import dcm_BN, mrp_B
from vscmg.model.params import Mode, Shape
from vscmg.model.pview import ParamView

from .frames import gimbal_frame, jdot, vee, wheel_frame

GRAVITY_MODELS = ("reference", "uniform", "per_body")


class KaneLayout:
    """Kane's state: the model's x for the shape, then a wheel angle for every balanced device."""

    def __init__(self, shape: Shape):
        self.shape = shape
        self.model = Layout(shape)
        self.extra = tuple(i for i in range(shape.n) if shape.modes[i] is Mode.BALANCED)
        self.nx = self.model.nx + len(self.extra)

    def theta(self, xK, i: int):
        k = self.model.theta_index(i)
        return xK[k] if k is not None else xK[self.model.nx + self.extra.index(i)]



def kane_system(shape: Shape, xK: cs.SX, u: cs.SX, p: cs.SX, gravity: str = "reference"):
    """(M_K, f_K) with M_K zdot = f_K, zdot = [vDot_BN_N, omegaDot_BN_B, gammaDDot (N), OmegaDot (N)]."""
    if gravity not in GRAVITY_MODELS:
        raise ValueError(f"gravity must be one of {GRAVITY_MODELS}")
    pv = ParamView(shape, p)
    kl = KaneLayout(shape)
    lay = kl.model
    n = shape.n
    r, v = xK[lay.r_BN_N], xK[lay.v_BN_N]
    sigma, w = xK[lay.sigma_BN], xK[lay.omega_BN_B]
    gam, gd, Om = xK[lay.gamma], xK[lay.gammaDot], xK[lay.Omega]
    th = cs.vertcat(*[kl.theta(xK, i) for i in range(n)])
    q = cs.vertcat(r, sigma, gam, th)
    z = cs.vertcat(v, w, gd, Om)
    qdot = cs.vertcat(v, 0.25 * mrp_B(sigma) @ w, gd, Om)
    zdot = cs.SX.sym("zdot", z.numel())
    C_NB = dcm_BN(sigma).T

    bodies = [dict(name="hub", m=pv.mHub, R=r + C_NB @ pv.r_BcB_B, C=C_NB, I=pv.IHubPntBc_B, dev=None)]
    frames = []
    for i, mode in enumerate(shape.modes):
        D = lambda k: pv.dev(i, k)  # noqa: E731
        gs, gt, gg, C_BG = gimbal_frame(D("gsHat0_B"), D("gtHat0_B"), D("ggHat_B"), gam[i])
        w2, w3, C_BW = wheel_frame(C_BG, th[i])
        frames.append((gs, gg, w2))
        rGB = D("rGB_B")
        mW = D("massW")
        if mode is Mode.JITTER_FULLY_COUPLED:
            IG = cs.vertcat(cs.horzcat(D("IG1"), D("IG12"), D("IG13")),
                            cs.horzcat(D("IG12"), D("IG2"), D("IG23")),
                            cs.horzcat(D("IG13"), D("IG23"), D("IG3")))
            IW = cs.vertcat(cs.horzcat(D("IW1"), 0, D("U_d")), cs.horzcat(0, D("IW2"), 0),
                            cs.horzcat(D("U_d"), 0, D("IW3")))
            rGc = rGB + C_BG @ D("rGcG_G")
            rWc = rGB + C_BG @ cs.vertcat(D("l"), 0, D("L")) + D("U_s") / mW * w2
        else:
            IG = cs.diag(cs.vertcat(D("IG1"), D("IG2"), D("IG3")))
            IW = cs.diag(cs.vertcat(D("IW1"), D("IW2"), D("IW3")))
            rGc = rWc = rGB
        bodies.append(dict(name=f"gimbal[{i}]", m=D("massG"), R=r + C_NB @ rGc, C=C_NB @ C_BG, I=IG, dev=i))
        bodies.append(dict(name=f"wheel[{i}]", m=mW, R=r + C_NB @ rWc, C=C_NB @ C_BW, I=IW, dev=i))

    qz, qzdot = cs.vertcat(q, z), cs.vertcat(qdot, zdot)
    m_tot = sum(b["m"] for b in bodies)
    r_C = sum(b["m"] * b["R"] for b in bodies) / m_tot
    g_C = -pv.mu * r_C / cs.norm_2(r_C) ** 3 if shape.gravity else None
    lhs = cs.SX.zeros(z.numel())  # sum_b m A . V_r + (I alpha + w x I w) . w_r
    F = cs.SX.zeros(z.numel())  # generalised active forces
    Wr = {}
    for b in bodies:
        V = jdot(b["R"], q, qdot)
        om = vee(jdot(b["C"], q, qdot) @ b["C"].T)
        Vr, Wr[b["name"]] = cs.jacobian(V, z), cs.jacobian(om, z)
        A, alpha = jdot(V, qz, qzdot), jdot(om, qz, qzdot)
        I_N = b["C"] @ b["I"] @ b["C"].T
        lhs += Vr.T @ (b["m"] * A) + Wr[b["name"]].T @ (I_N @ alpha + cs.cross(om, I_N @ om))
        if shape.gravity:
            g = -pv.mu * b["R"] / cs.norm_2(b["R"]) ** 3 if gravity == "per_body" else g_C
            Fg = Vr.T @ (b["m"] * g)
            if gravity == "reference" and b["name"].startswith("wheel"):
                Fg[6 + b["dev"]] = 0  # the reference: no gimbal torque from the wheel's weight
            F += Fg
    for i, mode in enumerate(shape.modes):
        gs_B, gg_B, w2_B = frames[i]
        tg = C_NB @ (u[i] * gg_B)
        ts = C_NB @ (u[n + i] * gs_B)
        F += (Wr[f"gimbal[{i}]"] - Wr["hub"]).T @ tg + (Wr[f"wheel[{i}]"] - Wr[f"gimbal[{i}]"]).T @ ts
        if mode is Mode.JITTER_SIMPLE:
            W2 = Om[i] ** 2 * (C_NB @ w2_B)
            P = r + C_NB @ pv.dev(i, "rGB_B")  # the hub point at G
            F += cs.jacobian(jdot(P, q, qdot), z).T @ (pv.dev(i, "U_s") * W2) + Wr["hub"].T @ (pv.dev(i, "U_d") * W2)
    M_K = cs.jacobian(lhs, zdot)
    f_K = F - cs.substitute(lhs, zdot, cs.SX.zeros(zdot.shape))
    return M_K, f_K


def model_speeds_rates(layout: Layout, xdot: cs.SX) -> cs.SX:
    """zdot from the model's xdot: [vDot_BN_N, omegaDot_BN_B, gammaDDot, OmegaDot]."""
    return cs.vertcat(xdot[layout.v_BN_N], xdot[layout.omega_BN_B], xdot[layout.gammaDot], xdot[layout.Omega])
