"""Equations of motion in the seed's form: mass matrix, right-hand side, the linear solve, kinematics.

The generalised accelerations are a = [rDDot_BN_B, omegaDot_BN_B, gammaDDot_i, OmegaDot_i]. The four
groups of equations are those of the seed, each the balance of one subsystem written with the
seed's terms (all vectors in B components):

* translation of the whole spacecraft (seed eq. 25; eq. 14 for balanced devices):
  m_sc rDDot - m_sc [c~] omegaDot + sum u_r gammaDDot + sum v_r OmegaDot
      = F - 2 m_sc [w~] c' - m_sc [w~]^2 c - sum k_r
* rotation about B (seed eq. 27; eq. 15):
  m_sc [c~] rDDot + [I_sc,B] omegaDot + sum u_w gammaDDot + sum v_w OmegaDot
      = L_B - [I_sc,B]' w - [w~][I_sc,B] w - sum k_w
* each gimbal, moments of gimbal and wheel about G along ggHat (seed eq. 29; eq. 16),
* each wheel, moments of the wheel about its spin axis along gsHat (seed eq. 37; eq. 17).

This module is the production form (``ModelForm.SEED``) and the linear solve:

* :func:`mass_matrix_and_rhs`: M written out entry by entry (:func:`mass_matrix_seed_form`: hub block
  from m_sc, c and [I_sc,B], each device's columns from its partial velocities) and f at zero
  accelerations (:func:`rhs_seed_form`): the hub and the balanced devices lumped as the seed does
  (eqs. 14-17), each fully coupled device worked in its gimbal frame's components
  (:class:`CoupledDevice`, :func:`coupled_device_mass`, :func:`coupled_device_bias`);
* :func:`solve_accelerations`: a = M^-1 f by block elimination of the arrowhead M;
* :func:`kinematics`: xdot from the accelerations.

The same equations written per body (Newton-Euler, every term named for the verification's fault
hooks) are :mod:`vscmg.model.per_body`; the seed's back-substitution (eqs. 39-62) is
:mod:`vscmg.model.backsub`. tests/test_model_forms.py shows the forms agree to round-off.

Rows are scaled so that M is symmetric: the translational row is the force balance (not divided by
m_sc as in seed eq. 19), so M = [[m I, -m c~, U_r, V_r], [m c~, I_sc, U_w, V_w], ...].
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as cs

from .bodies import Bodies, Body, DeviceFrame, device_bodies, device_frame, hub_body
from .layout import Layout
from .linalg import dcm_BN, mrp_B, reciprocal, symmetric, tilde
from .params import Mode, Shape
from .pview import ParamView


@dataclass(frozen=True)
class State:
    """Symbolic views of the entries of x (names: docs/notation.md)."""

    r_BN_N: cs.SX
    v_BN_N: cs.SX
    sigma_BN: cs.SX
    omega_BN_B: cs.SX
    gamma: cs.SX
    gammaDot: cs.SX
    Omega: cs.SX
    theta: list  # per device: SX (jitter modes) or 0 (balanced)


def unpack(layout: Layout, x: cs.SX) -> State:
    theta = []
    for i in range(layout.n):
        k = layout.theta_index(i)
        theta.append(x[k] if k is not None else cs.SX(0))
    return State(x[layout.r_BN_N], x[layout.v_BN_N], x[layout.sigma_BN], x[layout.omega_BN_B],
                 x[layout.gamma], x[layout.gammaDot], x[layout.Omega], theta)


def bodies(pv: ParamView, shape: Shape, s: State) -> Bodies:
    """The hub and each device's (gimbal, wheel) at the state."""
    return Bodies(hub_body(pv), tuple(device_bodies(pv, i, mode, s.gamma[i], s.gammaDot[i], s.Omega[i], s.theta[i])
                                      for i, mode in enumerate(shape.modes)))


@dataclass(frozen=True)
class External:
    """External force and torque on the spacecraft and the gravity field at C (all in B)."""

    F_B: cs.SX  # total external force
    L_B: cs.SX  # total external torque about B
    g_B: cs.SX  # gravitational acceleration at C (zero without gravity)


def mass_properties(bl: Bodies | list[Body]) -> dict[str, cs.SX]:
    """m_sc, c_B, cPrime_B, ISCPntB_B, ISCPntBPrime_B (seed eqs. 3-6 with the reference's additions)."""
    m = sum(b.mass for b in bl)
    mc = sum(b.mass * b.r_cB_B for b in bl)
    mcp = sum(b.mass * b.rPrime for b in bl)
    I = composite_inertia(bl)
    Ip = cs.SX.zeros(3, 3)
    for b in bl:
        rt, rpt = tilde(b.r_cB_B), tilde(b.rPrime)
        Ip += b.IPrime_c_B + b.mass * (rpt @ rt.T + rt @ rpt.T)
    return {"m_sc": m, "c_B": mc / m, "cPrime_B": mcp / m, "ISCPntB_B": I, "ISCPntBPrime_B": Ip}


def composite_inertia(bl: Bodies | list[Body]) -> cs.SX:
    """[I_sc,B] = sum of I_c + m [r~][r~]^T over the bodies (seed eq. 5), [r~][r~]^T = |r|^2 1 - r r^T."""
    I = sum(b.I_c_B for b in bl)
    par = {}
    for r in range(3):
        for c in range(r, 3):
            par[r, c] = sum(b.mass * ((cs.dot(b.r_cB_B, b.r_cB_B) if r == c else 0) - b.r_cB_B[r] * b.r_cB_B[c])
                            for b in bl)
    return I + symmetric(par)


def jitter_force_torque(pv: ParamView, i: int, s: State) -> tuple[cs.SX, cs.SX]:
    """Device i's simple-jitter force U_s Omega^2 w2Hat (at G) and torque U_d Omega^2 w2Hat, in B."""
    f = device_frame(pv, i, s.gamma[i], s.theta[i])
    W2 = s.Omega[i] ** 2 * f.w2Hat
    return pv.dev(i, "U_s") * W2, pv.dev(i, "U_d") * W2


def external(pv: ParamView, shape: Shape, s: State, mp: dict[str, cs.SX], jitter=None) -> External:
    """Gravity at C (docs/scenarios.md, [gravity]) and the simple-jitter force and torque.

    ``jitter(i, force, moment, torque) -> (force, moment, torque)``: what the verification's per-body
    form (:mod:`vscmg.model.per_body`) makes of device i's jitter terms; None: as they are."""
    dcm = dcm_BN(s.sigma_BN)
    c = mp["c_B"]
    F = cs.SX.zeros(3)
    L = cs.SX.zeros(3)
    g_B = cs.SX.zeros(3)
    if shape.gravity:
        r_CN_N = s.r_BN_N + dcm.T @ c
        g_N = -pv.mu * r_CN_N / cs.norm_2(r_CN_N) ** 3
        g_B = dcm @ g_N
        F += mp["m_sc"] * g_B
        L += mp["m_sc"] * cs.cross(c, g_B)
    for i, mode in enumerate(shape.modes):
        if mode is Mode.JITTER_SIMPLE:
            Fj, Tj = jitter_force_torque(pv, i, s)
            terms = (Fj, cs.cross(pv.dev(i, "rGB_B"), Fj), Tj)
            Fj, Mj, Tj = terms if jitter is None else jitter(i, *terms)
            F += Fj
            L += Mj + Tj
    return External(F, L, g_B)


def _balanced_device(pv: ParamView, i: int, s: State, u: cs.SX, a: dict, n: int):
    """Seed eqs. 15-17 of one balanced (or simple-jitter) device, in the seed's own explicit form.

    Returns (hdot, ([I_V]'s part fixed in B, the rest of [I_V] w), gimbal row, wheel row): hdot is the
    rate of the gimbal-and-wheel angular momentum about their common centre (at G) without its
    gyroscopic part [w~] [I_V] w, which the rotational row adds for the whole spacecraft at once:
      hdot = [I_V] omegaDot + I_Vg gg gammaDDot + I_Ws gs OmegaDot
             + w_t gammaDot (I_Vs - I_Vt + I_Vg) gs
             + (w_s gammaDot (I_Vs - I_Vt - I_Vg) + I_Ws Omega (gammaDot + w_g)) gt - w_t I_Ws Omega gg
    gimbal (eq. 16): I_Vg (gg.omegaDot + gammaDDot) - u_g - (I_Vs - I_Vt) w_s w_t - I_Ws Omega w_t
    wheel  (eq. 17): I_Ws (gs.omegaDot + OmegaDot) + I_Ws w_t gammaDot - u_s
    """
    f = device_frame(pv, i, s.gamma[i], s.theta[i])
    gs, gt, gg = f.gsHat, f.gtHat, f.ggHat
    d = lambda k: pv.dev(i, k)  # noqa: E731
    IVs, IVt, IVg = d("IG1") + d("IW1"), d("IG2") + d("IW2"), d("IG3") + d("IW3")
    IWs = d("IW1")
    w = s.omega_BN_B
    ws, wt_, wg = cs.dot(gs, w), cs.dot(gt, w), cs.dot(gg, w)
    gd, Om = s.gammaDot[i], s.Omega[i]
    wd, gdd, Odd = a["omegaDot"], a["gammaDDot"][i], a["OmegaDot"][i]
    IV_wd = IVt * wd + (IVg - IVt) * cs.dot(gg, wd) * gg + (IVs - IVt) * cs.dot(gs, wd) * gs
    hdot = IV_wd + IVg * gdd * gg + IWs * Odd * gs + (wt_ * gd * (IVs - IVt + IVg)) * gs \
        + (ws * gd * (IVs - IVt - IVg) + IWs * Om * (gd + wg)) * gt - (wt_ * IWs * Om) * gg
    # [I_V] w = IVt w + (IVg - IVt) (gg.w) gg + (IVs - IVt) (gs.w) gs: the first two terms are fixed in
    # B (gg is), the caller sums them with the hub's and the point masses' as one matrix
    IV_rigid = IVt * cs.SX.eye(3) + (IVg - IVt) * (gg @ gg.T)
    IV_turning = (IVs - IVt) * ws * gs
    gim = IVg * (cs.dot(gg, wd) + gdd) - u[i] - (IVs - IVt) * ws * wt_ - IWs * Om * wt_
    whl = IWs * (cs.dot(gs, wd) + Odd) + IWs * wt_ * gd - u[n + i]
    return hdot, (IV_rigid, IV_turning), gim, whl


@dataclass(frozen=True)
class CoupledDevice:
    """One fully coupled device in its gimbal frame's components (gsHat, gtHat, ggHat), the seed's
    w_s, w_t, w_g: there the gimbal's offset and inertia are constant and the wheel's depend on theta
    only. rho_* are centres of mass from G, j_* their partial velocities d rho / d gamma (= e3 x rho)
    and d rho / d theta, J_* the inertias applied in their own frames (G, and W = (gs, w2, w3))."""

    frame: DeviceFrame
    mG: cs.SX
    mW: cs.SX
    d: cs.SX
    rGB_B: cs.SX
    rho_G: cs.SX
    j_G: cs.SX
    rho_W: cs.SX
    j_Wg: cs.SX
    j_Wo: cs.SX
    JG: cs.SX  # gimbal inertia about its centre, G components (constant)
    JW: tuple  # (IW1, IW2, IW3, IW13): wheel inertia about its centre, W components

    def toG(self, v: cs.SX) -> cs.SX:
        """G components of a vector given in B: [BG]^T v."""
        return self.frame.dcm_BG.T @ v

    def toB(self, v: cs.SX) -> cs.SX:
        """B components of a vector given in G: [BG] v."""
        return self.frame.dcm_BG @ v

    def IW_times(self, v: cs.SX) -> cs.SX:
        """[I_W] v, v and the result in G components (through W: a rotation by theta about gsHat)."""
        ct, st = self.frame.cos_theta, self.frame.sin_theta
        I1, I2, I3, I13 = self.JW
        vW = cs.vertcat(v[0], ct * v[1] + st * v[2], -st * v[1] + ct * v[2])
        hW = cs.vertcat(I1 * vW[0] + I13 * vW[2], I2 * vW[1], I13 * vW[0] + I3 * vW[2])
        return cs.vertcat(hW[0], ct * hW[1] - st * hW[2], st * hW[1] + ct * hW[2])


def coupled_device(pv: ParamView, i: int, s: State) -> CoupledDevice:
    """Device ``i`` (fully coupled) at the state: wheel centre l gs + d w2 + L gg from G, with
    w2 = (0, c(theta), s(theta)) and w3 = (0, -s(theta), c(theta)) in G components (seed eq. 25)."""
    f = device_frame(pv, i, s.gamma[i], s.theta[i])
    ct, st = f.cos_theta, f.sin_theta
    d_ = lambda k: pv.dev(i, k)  # noqa: E731
    mW = d_("massW")
    d, l, L = d_("U_s") / mW, d_("l"), d_("L")
    rho = d_("rGcG_G")
    JG = cs.vertcat(cs.horzcat(d_("IG1"), d_("IG12"), d_("IG13")), cs.horzcat(d_("IG12"), d_("IG2"), d_("IG23")),
                    cs.horzcat(d_("IG13"), d_("IG23"), d_("IG3")))
    return CoupledDevice(f, d_("massG"), mW, d, d_("rGB_B"), rho, cs.vertcat(-rho[1], rho[0], 0),
                         cs.vertcat(l, d * ct, L + d * st), cs.vertcat(-d * ct, l, 0), cs.vertcat(0, -d * st, d * ct),
                         JG, (d_("IW1"), d_("IW2"), d_("IW3"), d_("U_d")))


def coupled_device_mass(c: CoupledDevice) -> tuple:
    """The device's columns of M (in B; eqs. 25 and 27's coefficients of gammaDDot and OmegaDot) and its
    2x2 block (eqs. 29 and 37): (col_g, col_O, M_gg, M_gO, M_OO), each column [translation; rotation
    about B]. In G components, about G: translation m j, rotation [I] e + m rho x j, with e = e3 (ggHat)
    for gammaDDot and e1 (gsHat) for OmegaDot; about B add r_GB x the translation."""
    e1, e3 = cs.vertcat(1, 0, 0), cs.vertcat(0, 0, 1)
    IWe3, IWe1 = c.IW_times(e3), c.IW_times(e1)
    t_g = c.mG * c.j_G + c.mW * c.j_Wg
    r_g = c.JG @ e3 + IWe3 + c.mG * cs.cross(c.rho_G, c.j_G) + c.mW * cs.cross(c.rho_W, c.j_Wg)
    t_o = c.mW * c.j_Wo
    r_o = IWe1 + c.mW * cs.cross(c.rho_W, c.j_Wo)
    M_gg = c.mG * cs.dot(c.j_G, c.j_G) + c.JG[2, 2] + c.mW * cs.dot(c.j_Wg, c.j_Wg) + IWe3[2]
    M_go = c.mW * cs.dot(c.j_Wg, c.j_Wo) + IWe1[2]
    M_oo = c.mW * cs.dot(c.j_Wo, c.j_Wo) + IWe1[0]
    cols = []
    for t, r in ((t_g, r_g), (t_o, r_o)):
        tB = c.toB(t)
        cols.append(cs.vertcat(tB, c.toB(r) + cs.cross(c.rGB_B, tB)))
    return cols[0], cols[1], M_gg, M_go, M_oo


def coupled_device_bias(c: CoupledDevice, i: int, s: State, u: cs.SX, g_B: cs.SX, n: int, gravity: bool,
                        gimbal_gravity_of_wheel: bool):
    """The velocity terms of one fully coupled device (seed eqs. 25, 27, 29, 37 at zero accelerations),
    in G components. Per body, with r = r_GB + rho and the partial velocities j:
      acc0  = w x (w x r) + 2 w x r' + r''_vel                 (seed eq. 25's k_r terms),
      hdot0 = w_b x ([I] w_b) + [I] (w_rel'_vel - w_rel x w)   (eq. 27's [I]' w, [w~][I] w terms).
    Returns the device's force and moment about B in B (the translational and rotational rows subtract
    them), and the right-hand sides of its gimbal row (u_g - ggHat . moments about G, eq. 29) and wheel
    row (u_s - gsHat . moments about the spin axis, eq. 37).
    """
    f = c.frame
    ct, st = f.cos_theta, f.sin_theta
    gd, Om = s.gammaDot[i], s.Omega[i]
    w = c.toG(s.omega_BN_B)
    rGB_G = c.toG(c.rGB_B)
    e3 = cs.vertcat(0, 0, 1)
    rho, rhoW = c.rho_G, c.rho_W
    # gimbal: r' = gammaDot j, r''_vel = gammaDot^2 e3 x j; w_rel = gammaDot e3
    acc_G = cs.cross(w, cs.cross(w, rGB_G + rho)) + 2 * gd * cs.cross(w, c.j_G) - gd ** 2 * cs.vertcat(rho[0], rho[1], 0)
    wb = w + gd * e3
    mom = cs.cross(wb, c.JG @ wb) - gd * (c.JG @ cs.vertcat(-w[1], w[0], 0)) + c.mG * cs.cross(rho, acc_G)
    # wheel: r' = gammaDot j_g + Omega j_O; w_rel = Omega e1 + gammaDot e3, w_rel'_vel = Omega gammaDot gtHat
    d, l = c.d, rhoW[0]
    ppW = cs.vertcat(2 * d * gd * Om * st - l * gd ** 2, -d * (gd ** 2 + Om ** 2) * ct, -d * Om ** 2 * st)
    acc_W = cs.cross(w, cs.cross(w, rGB_G + rhoW)) + 2 * cs.cross(w, gd * c.j_Wg + Om * c.j_Wo) + ppW
    wrel = cs.vertcat(Om, 0, gd)
    wbW = w + wrel
    h_W = cs.cross(wbW, c.IW_times(wbW)) + c.IW_times(cs.vertcat(0, Om * gd, 0) - cs.cross(wrel, w))
    mom += h_W + c.mW * cs.cross(rhoW, acc_W)
    force = c.mG * acc_G + c.mW * acc_W
    tq, tqw = u[i], u[n + i]
    if gravity:
        g_G = c.toG(g_B)
        tq += c.mG * (rho[0] * g_G[1] - rho[1] * g_G[0])  # ggHat . (rho_G x m_G g)
        if gimbal_gravity_of_wheel:
            tq += c.mW * (rhoW[0] * g_G[1] - rhoW[1] * g_G[0])
        tqw += c.mW * d * (ct * g_G[2] - st * g_G[1])  # gsHat . (d w2 x m_W g)
    gim = tq - mom[2]
    whl = tqw - (h_W[0] + c.mW * d * (ct * acc_W[2] - st * acc_W[1]))  # gsHat . (h_W + d w2 x m_W acc)
    force_B = c.toB(force)
    return force_B, c.toB(mom) + cs.cross(c.rGB_B, force_B), gim, whl


def rhs_seed_form(pv: ParamView, shape: Shape, s: State, u: cs.SX, bl: Bodies,
                  coupled: dict[int, CoupledDevice], mass_moments: tuple,
                  gimbal_gravity_of_wheel: bool = False) -> cs.SX:
    """f of M a = f in the seed's lumped form (the production build; the same equations as
    :func:`vscmg.model.per_body.residual`, whose value at a = 0 is -f).

    The point-mass parts of the hub and the balanced devices are summed once, as the seed does with
    m_sc, c and [I_sc,B]:
      translation (eq. 25): f_r = F - w x (w x S) - sum (fully coupled device forces)
      rotation (eq. 27):    f_w = L - w x (I_par w + sum I w_b) - sum (hdot without gyro)
                                  - sum (fully coupled device moments about B)
    with S = sum m r, I_par = sum m (|r|^2 1 - r r^T) over those point masses (I_par v = sum m r x (v x r)).
    What of I_par + sum I is fixed in B (the hub's inertia, each balanced device's IVt 1 + (IVg - IVt)
    gg gg^T) is summed as one matrix and applied to w once. Balanced and simple-jitter
    devices use the seed's explicit eqs. 15-17 (:func:`_balanced_device`), fully coupled devices the
    terms of eqs. 25, 27, 29 and 37 in their gimbal frame (:func:`coupled_device_bias`).
    """
    n = shape.n
    lay = Layout(shape)
    a0 = accelerations(lay, cs.SX.zeros(lay.nq))
    m_sc, S_sc, _ = mass_moments
    ext = external(pv, shape, s, {"m_sc": m_sc, "c_B": S_sc / m_sc})
    w = s.omega_BN_B
    hub = bl.hub
    pts = [(hub.mass, hub.r_cB_B)]  # point masses fixed in B; a balanced device's gimbal and wheel lump at G
    rigid = hub.J_E  # the inertia fixed in B (the hub's, E = 1), then each balanced device's fixed part
    turning = cs.SX.zeros(3)  # the rest of sum I w_b: the balanced devices' parts that turn with gamma
    rot = ext.L_B
    trans = ext.F_B
    gim, whl = [], []
    for i, (mode, (bg, bw)) in enumerate(zip(shape.modes, bl.devices)):
        if mode is Mode.JITTER_FULLY_COUPLED:
            force, moment, g_row, w_row = coupled_device_bias(coupled[i], i, s, u, ext.g_B, n, shape.gravity,
                                                              gimbal_gravity_of_wheel)
            trans -= force
            rot -= moment
        else:
            pts.append((bg.mass + bw.mass, pv.dev(i, "rGB_B")))
            hdot, (IV_rigid, IV_turning), g_row, w_row = _balanced_device(pv, i, s, u, a0, n)
            rot -= hdot
            rigid = rigid + IV_rigid
            turning += IV_turning
            g_row, w_row = -g_row, -w_row
        gim.append(g_row)
        whl.append(w_row)
    S = sum(mm * r for mm, r in pts)
    trans -= cs.cross(w, cs.cross(w, S))
    # I_par = sum m (|r|^2 1 - r r^T) over the point masses: fixed in B too, so the rigid inertia is one
    # matrix (constants, in a baked build) applied to w once
    rigid = rigid + sum(mm * (cs.dot(r, r) * cs.SX.eye(3) - r @ r.T) for mm, r in pts)
    rot -= cs.cross(w, rigid @ w + turning)
    return cs.vertcat(trans, rot, *gim, *whl)


def _lumped(shape: Shape, bl: Bodies) -> list[Body]:
    """The bodies with each balanced or simple-jitter device's gimbal and wheel as one: both sit at G
    with their inertias diagonal in the gimbal frame, so [I_V] = [I_G] + [I_W] (seed eq. 15)."""
    out = [bl.hub]
    for mode, (bg, bw) in zip(shape.modes, bl.devices):
        if mode is Mode.JITTER_FULLY_COUPLED:
            out += [bg, bw]
        else:
            out.append(replace(bg, mass=bg.mass + bw.mass, J_E=bg.J_E + bw.J_E))
    return out


def mass_moments_seed_form(shape: Shape, bl: Bodies) -> tuple:
    """m_sc, m_sc c_B and [I_sc,B] (seed eqs. 3-5, :func:`composite_inertia`), each balanced device's
    gimbal and wheel lumped at G."""
    point = _lumped(shape, bl)
    return sum(b.mass for b in point), sum(b.mass * b.r_cB_B for b in point), composite_inertia(point)


def mass_matrix_seed_form(shape: Shape, bl: Bodies, coupled: dict[int, CoupledDevice],
                          mass_moments: tuple) -> cs.SX:
    """M written out: the coefficients of the accelerations in seed eqs. 25, 27, 29 and 37 (14-17).

    Hub block (eqs. 25, 27): [[m_sc 1, -[(m_sc c)~]], [[(m_sc c)~], [I_sc,B]]]. Each body b of device i
    moves with gammaDDot_i along the partial velocities (j_g = dr/dgamma, e_g = ggHat) and with
    OmegaDot_i along (j_O = dr/dtheta, e_O = gsHat); its columns are
      translation m j, rotation [I_c] e + m [r~] j,
    and its share of the device block is m j_k . j_l + e_k . [I_c] e_l. For the fully coupled wheel these
    are eq. 25's m_W (l gt - d c(theta) gs) and m_W d w3, eq. 27's [I_W] gg + m_W [r~_Wc/B] (l gt - d
    c(theta) gs) and [I_W] gs + m_W d [r~_Wc/B] w3, and eqs. 29/37's diagonal; for balanced devices
    (j = 0) eq. 15's I_Vg gg and I_Ws gs, eqs. 16/17's I_Vg and I_Ws. M is symmetric by construction:
    each entry is one expression, used in both triangles.
    """
    lay = Layout(shape)
    M = cs.SX(lay.nq, lay.nq)
    m, S, I = mass_moments
    St = tilde(S)
    r, w, hub = lay.rDDot, lay.omegaDot, slice(lay.rDDot.start, lay.omegaDot.stop)
    M[r, r] = m * cs.SX.eye(3)
    M[r, w] = St.T
    M[w, r] = St
    M[w, w] = I
    for i, bodies_i in enumerate(bl.devices):
        k = {"g": lay.gimbal_row(i), "O": lay.wheel_row(i)}
        if i in coupled:  # in the gimbal frame (coupled_device_mass), same entries
            col_g, col_o, M_gg, M_go, M_oo = coupled_device_mass(coupled[i])
            M[hub, k["g"]], M[hub, k["O"]] = col_g, col_o
            M[k["g"], hub], M[k["O"], hub] = col_g.T, col_o.T
            M[k["g"], k["g"]], M[k["O"], k["O"]] = M_gg, M_oo
            M[k["g"], k["O"]] = M[k["O"], k["g"]] = M_go
            continue
        cols = {q: cs.SX.zeros(6) for q in k}
        block = {("g", "g"): 0, ("g", "O"): 0, ("O", "O"): 0}
        for b in bodies_i:
            part = {q: (j, cs.vertcat(*eE), Ie) for q, j, e, eE, Ie in (
                ("g", b.dr_dgamma, b.omegaPrime_gdd, b.omegaPrime_gdd_E, b.I_omegaPrime_gdd),
                ("O", b.dr_dtheta, b.omegaPrime_odd, b.omegaPrime_odd_E, b.I_omegaPrime_odd))
                if not (j.is_zero() and e.is_zero())}
            Ie = {q: v[2] for q, v in part.items()}
            for q, (j, e, _) in part.items():
                cols[q] += cs.vertcat(b.mass * j, Ie[q] + b.mass * cs.cross(b.r_cB_B, j))
            for (q1, q2) in block:
                if q1 in part and q2 in part:
                    # e_k . [I] e_l from the frame components (J e_l in E): exact for the frame's axes
                    block[q1, q2] += b.mass * cs.dot(part[q1][0], part[q2][0]) \
                        + cs.dot(part[q1][1], b.J_E @ part[q2][1])
        for q, col in cols.items():
            M[hub, k[q]] = col
            M[k[q], hub] = col.T
        for (q1, q2), v in block.items():
            M[k[q1], k[q2]] = v
            M[k[q2], k[q1]] = v
    return M


def mass_matrix_and_rhs(pv: ParamView, shape: Shape, s: State, u: cs.SX,
                        gimbal_gravity_of_wheel: bool = False):
    """M (symmetric) and f with M a = f in the seed's form: M written out, f the seed form's residual
    at a = 0."""
    bl = bodies(pv, shape, s)
    coupled = {i: coupled_device(pv, i, s) for i, mode in enumerate(shape.modes)
               if mode is Mode.JITTER_FULLY_COUPLED}
    mm = mass_moments_seed_form(shape, bl)
    return (mass_matrix_seed_form(shape, bl, coupled, mm),
            rhs_seed_form(pv, shape, s, u, bl, coupled, mm, gimbal_gravity_of_wheel))


def accelerations(layout: Layout, a: cs.SX) -> dict[str, cs.SX]:
    """The groups of the accelerations ``a`` by name: rDDot, omegaDot, gammaDDot, OmegaDot."""
    return {k: a[getattr(layout, k)] for k in ("rDDot", "omegaDot", "gammaDDot", "OmegaDot")}


def solve_accelerations(M: cs.SX, f: cs.SX, layout: Layout) -> cs.SX:
    """a = M^-1 f by block elimination of the arrowhead M, one reciprocal per pivot.

    M is an arrowhead: device i's gimbal and wheel rows (a 2x2 block P_i) couple only through the hub's
    six rows (columns C_i, 6x2). Each device is eliminated first (the seed's back-substitution, eqs.
    39-62, done as an LDL^T: no fill outside the hub block), then the hub's 6x6 Schur complement
    S = M_hub - sum C_i P_i^-1 C_i^T is factorised as L D L^T, and the devices' accelerations follow:
      P_i = [[1, 0], [l_i, 1]] diag(d_i) [[1, l_i], [0, 1]],  a_i = P_i^-1 (f_i - C_i^T a_hub).
    Every pivot is inverted once and then multiplied by (31 divisions per xdot of the balanced seed
    scenario with casadi's ldl, 6 here; for balanced devices the device pivots are constants and fold).
    Zeros of M (a balanced device's translational columns, its gimbal-wheel coupling) fold away in SX.
    """
    n = layout.n
    hub = list(range(layout.rDDot.start, layout.omegaDot.stop))
    devs = [(layout.gimbal_row(i), layout.wheel_row(i)) for i in range(n)]
    for i, (gi, wi) in enumerate(devs):  # the arrowhead structure this elimination relies on
        for j, (gj, wj) in enumerate(devs):
            if i != j and not all(cs.SX(M[r, c]).is_zero() for r in (gi, wi) for c in (gj, wj)):
                raise ValueError(f"M couples devices {i} and {j} directly: not an arrowhead")
    S = [[M[r, c] for c in hub] for r in hub]
    b = [f[r] for r in hub]
    elim = []
    for g, w in devs:
        r1 = reciprocal(M[g, g])
        l = M[w, g] * r1
        r2 = reciprocal(M[w, w] - l * M[w, g])
        c0 = [M[r, g] for r in hub]
        y1 = [M[r, w] - l * M[r, g] for r in hub]  # C L^-T
        z0 = f[g]
        z1 = f[w] - l * z0
        s0 = [v * r1 for v in c0]
        s1 = [v * r2 for v in y1]
        for p in range(6):
            for q in range(p + 1):
                S[p][q] = S[p][q] - (s0[p] * c0[q] + s1[p] * y1[q])
            b[p] = b[p] - (s0[p] * z0 + s1[p] * z1)
        elim.append((g, w, r1, r2, l))
    # hub: S = L D L^T (its lower triangle), then the devices from the hub's accelerations
    a_hub = _ldl_solve_dense(S, b)
    a = [None] * M.size1()
    for r, v in zip(hub, a_hub):
        a[r] = v
    for g, w, r1, r2, l in elim:
        t0 = f[g] - sum((M[r, g] * a_hub[k] for k, r in enumerate(hub)), cs.SX(0))
        t1 = f[w] - sum((M[r, w] * a_hub[k] for k, r in enumerate(hub)), cs.SX(0))
        q1 = (t1 - l * t0) * r2
        a[w] = q1
        a[g] = t0 * r1 - l * q1
    return cs.vertcat(*a)


def _ldl_solve_dense(S: list, b: list) -> list:
    """x with S x = b, S symmetric (its lower triangle given), by S = L D L^T with one reciprocal per
    pivot: L[k][j] = (S[k][j] - sum_m L[j][m] D_m L[k][m]) / D_j, D_k = S[k][k] - sum_m L[k][m]^2 D_m."""
    n = len(b)
    LD = [[None] * n for _ in range(n)]  # L[k][j] D_j
    L = [[None] * n for _ in range(n)]
    rD = [None] * n
    for k in range(n):
        for j in range(k):
            v = S[k][j]
            for m in range(j):
                v = v - LD[k][m] * L[j][m]
            LD[k][j] = v
            L[k][j] = v * rD[j]
        d = S[k][k]
        for m in range(k):
            d = d - LD[k][m] * L[k][m]
        rD[k] = reciprocal(d)
    y = list(b)
    for k in range(n):
        for m in range(k):
            y[k] = y[k] - L[k][m] * y[m]
    x = [y[k] * rD[k] for k in range(n)]
    for k in reversed(range(n)):
        for m in range(k + 1, n):
            x[k] = x[k] - L[m][k] * x[m]
    return x


def kinematics(layout: Layout, s: State, rDDot: cs.SX, omegaDot: cs.SX, gammaDDot: cs.SX,
               OmegaDot: cs.SX) -> cs.SX:
    """xdot from the accelerations: r' = v, v' = [NB] rDDot_B, sigmaDot = 1/4 [B(sigma)] w, ..."""
    dcm = dcm_BN(s.sigma_BN)
    sigmaDot = 0.25 * mrp_B(s.sigma_BN) @ s.omega_BN_B
    thetaDot = [s.Omega[i] for i in layout.shape.jitter_indices]
    return cs.vertcat(s.v_BN_N, dcm.T @ rDDot, sigmaDot, omegaDot, s.gammaDot, gammaDDot,
                      OmegaDot, *thetaDot)
