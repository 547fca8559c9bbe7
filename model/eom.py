"""Equations of motion in the seed's form: mass matrix, right-hand side and back-substitution.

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

Each body's contribution is written once (:func:`_body_terms`) from its centre-of-mass acceleration
  rDDot_c = rDDot + omegaDot x r + w x (w x r) + 2 w x r' + dr/dgamma gammaDDot + dr/dtheta OmegaDot
            + r''_vel
and its angular-momentum rate
  dh/dt = I' w_b + I (omegaDot + w_rel') + [w~] I w_b,   w_b = w + w_rel,
which expands to the seed's u_r, v_r, k_r, u_w, v_w, k_w, the P and Q terms of eq. 29 and the terms
of eq. 37. The coefficients of the accelerations are read off these linear expressions exactly
(CasADi ``jacobian`` of an expression linear in a), the right-hand side is the rest.

Rows are scaled so that M is symmetric: the translational row is the force balance (not divided by
m_sc as in seed eq. 19), so M = [[m I, -m c~, U_r, V_r], [m c~, I_sc, U_w, V_w], ...].
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs

from .bodies import Body, device_bodies, device_frame, hub_body
from .layout import Layout
from .linalg import dcm_BN, mrp_B, tilde
from .params import Mode, Shape
from .pview import ParamView


def _hook(mutate, name: str, expr):
    """Test-only hook (ModelOptions.mutate): the named term, or what ``mutate(name, term)`` makes of it."""
    return expr if mutate is None else mutate(name, expr)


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


def bodies(pv: ParamView, shape: Shape, s: State) -> list[Body]:
    out = [hub_body(pv)]
    for i, mode in enumerate(shape.modes):
        out += device_bodies(pv, i, mode, s.gamma[i], s.gammaDot[i], s.Omega[i], s.theta[i])
    return out


@dataclass(frozen=True)
class External:
    """External force and torque on the spacecraft and the gravity field at C (all in B)."""

    F_B: cs.SX  # total external force
    L_B: cs.SX  # total external torque about B
    g_B: cs.SX  # gravitational acceleration at C (zero without gravity)


def mass_properties(bl: list[Body]) -> dict[str, cs.SX]:
    """m_sc, c_B, cPrime_B, ISCPntB_B, ISCPntBPrime_B (seed eqs. 3-6 with the reference's additions)."""
    m = sum(b.mass for b in bl)
    mc = sum(b.mass * b.r_cB_B for b in bl)
    mcp = sum(b.mass * b.rPrime for b in bl)
    I = cs.SX.zeros(3, 3)
    Ip = cs.SX.zeros(3, 3)
    for b in bl:
        rt, rpt = tilde(b.r_cB_B), tilde(b.rPrime)
        I += b.I_c_B + b.mass * rt @ rt.T
        Ip += b.IPrime_c_B + b.mass * (rpt @ rt.T + rt @ rpt.T)
    return {"m_sc": m, "c_B": mc / m, "cPrime_B": mcp / m, "ISCPntB_B": I, "ISCPntBPrime_B": Ip}


def external(pv: ParamView, shape: Shape, s: State, mp: dict[str, cs.SX], mutate=None) -> External:
    """Gravity at C (REFERENCE.md) and the simple-jitter force and torque."""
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
            f = device_frame(pv, i, s.gamma[i], s.theta[i])
            W2 = s.Omega[i] ** 2 * f.w2Hat
            Fj = _hook(mutate, f"jitter.force[{i}]", pv.dev(i, "U_s") * W2)
            F += Fj
            L += _hook(mutate, f"jitter.moment[{i}]", cs.cross(pv.dev(i, "rGB_B"), Fj)) \
                + _hook(mutate, f"jitter.torque[{i}]", pv.dev(i, "U_d") * W2)
    return External(F, L, g_B)


def _body_terms(b: Body, w: cs.SX, a: dict[str, cs.SX], n: int, mutate=None, merged: bool = False):
    """Centre-of-mass acceleration and angular-momentum rate of body b, linear in the accelerations.

    ``mutate`` (test-only) sees each term as "<term>:<body>", term one of acc.euler, acc.centripetal,
    acc.coriolis, acc.vel, acc.gdd, acc.odd, hdot.Iprime, hdot.inertia, hdot.gyro.
    """
    H = lambda t, e: _hook(mutate, f"{t}:{b.name}", e)  # noqa: E731
    wt = tilde(w)
    r = b.r_cB_B
    acc = a["rDDot"] + H("acc.euler", cs.cross(a["omegaDot"], r)) + H("acc.centripetal", wt @ (wt @ r)) \
        + H("acc.coriolis", 2 * wt @ b.rPrime) + H("acc.vel", b.rPPrime_vel)
    if b.device is not None:
        acc += H("acc.gdd", b.dr_dgamma * a["gammaDDot"][b.device]) \
            + H("acc.odd", b.dr_dtheta * a["OmegaDot"][b.device])
    wb = w + b.omega_rel
    wrel_prime = b.omegaPrime_vel
    if b.device is not None:
        wrel_prime = wrel_prime + b.omegaPrime_gdd * a["gammaDDot"][b.device] \
            + b.omegaPrime_odd * a["OmegaDot"][b.device]
    # [I]' w_b = w_E x (I w_b) - I (w_E x w_b), with I applied in its own frame (J constant there)
    Iwb = b.inertia_times(wb)
    if merged:  # the same sum with one product by I fewer (no hook can reach the parts)
        return acc, cs.cross(b.frame_rate + w, Iwb) \
            + b.inertia_times(a["omegaDot"] + wrel_prime - cs.cross(b.frame_rate, wb))
    Iprime_wb = cs.cross(b.frame_rate, Iwb) - b.inertia_times(cs.cross(b.frame_rate, wb))
    hdot = H("hdot.Iprime", Iprime_wb) + H("hdot.inertia", b.inertia_times(a["omegaDot"] + wrel_prime)) \
        + H("hdot.gyro", cs.cross(w, Iwb))
    return acc, hdot


def residual(pv: ParamView, shape: Shape, s: State, u: cs.SX, a_vec: cs.SX,
             gimbal_gravity_of_wheel: bool = False, mutate=None) -> cs.SX:
    """R(q, v, u, a) = M a - f: seed eqs. 25, 27, 29, 37 (14-17) as residuals, rows in a's order.

    ``mutate`` (test-only, ModelOptions.mutate) also sees the rows "trans", "rot", "gim[i]", "whl[i]"
    and the gravity torques "gravity.gimbal[i]", "gravity.wheel[i]" (see also :func:`_body_terms`).
    """
    n = shape.n
    a = {"rDDot": a_vec[0:3], "omegaDot": a_vec[3:6], "gammaDDot": a_vec[6:6 + n],
         "OmegaDot": a_vec[6 + n:6 + 2 * n]}
    bl = bodies(pv, shape, s)
    mp = mass_properties(bl)
    ext = external(pv, shape, s, mp, mutate)
    w = s.omega_BN_B
    terms = [_body_terms(b, w, a, n, mutate) for b in bl]
    # translation (eq. 25): sum m rDDot_c = F
    trans = sum(b.mass * acc for b, (acc, _) in zip(bl, terms)) - ext.F_B
    # rotation about B (eq. 27): sum [h_dot + m r x rDDot_c] = L_B
    rot = sum(hd + b.mass * cs.cross(b.r_cB_B, acc) for b, (acc, hd) in zip(bl, terms)) - ext.L_B
    gim, whl = [], []
    for i, mode in enumerate(shape.modes):
        (bg, (ag, hg)), (bw, (aw, hw)) = [(bl[k], terms[k]) for k in (1 + 2 * i, 2 + 2 * i)]
        f = device_frame(pv, i, s.gamma[i], s.theta[i])
        rGB = pv.dev(i, "rGB_B")
        rGcG = bg.r_cB_B - rGB
        rWcG = bw.r_cB_B - rGB
        # gimbal (eq. 29): ggHat . [moments of gimbal and wheel about G] = u_g + gravity
        mom = hg + bg.mass * cs.cross(rGcG, ag) + hw + bw.mass * cs.cross(rWcG, aw)
        tq = u[i]
        if mode is Mode.JITTER_FULLY_COUPLED and shape.gravity:
            tq += _hook(mutate, f"gravity.gimbal[{i}]", cs.dot(f.ggHat, bg.mass * cs.cross(rGcG, ext.g_B)))
            if gimbal_gravity_of_wheel:
                tq += cs.dot(f.ggHat, bw.mass * cs.cross(rWcG, ext.g_B))
        gim.append(_hook(mutate, f"gim[{i}]", cs.dot(f.ggHat, mom) - tq))
        # wheel (eq. 37): gsHat . [moments of the wheel about its spin axis] = u_s + gravity
        # wheel centre from its spin axis: d w2Hat (fully coupled), zero otherwise
        rWcAxis = cs.SX.zeros(3)
        if mode is Mode.JITTER_FULLY_COUPLED:
            rWcAxis = pv.dev(i, "U_s") / bw.mass * f.w2Hat
        momw = hw + bw.mass * cs.cross(rWcAxis, aw)
        tqw = u[n + i]
        if mode is Mode.JITTER_FULLY_COUPLED and shape.gravity:
            tqw += _hook(mutate, f"gravity.wheel[{i}]", cs.dot(f.gsHat, bw.mass * cs.cross(rWcAxis, ext.g_B)))
        whl.append(_hook(mutate, f"whl[{i}]", cs.dot(f.gsHat, momw) - tqw))
    return cs.vertcat(_hook(mutate, "trans", trans), _hook(mutate, "rot", rot), *gim, *whl)


def _balanced_device(pv: ParamView, i: int, s: State, u: cs.SX, a: dict, n: int):
    """Seed eqs. 15-17 of one balanced (or simple-jitter) device, in the seed's own explicit form.

    Returns (hdot, gimbal row, wheel row): hdot is the rate of the gimbal-and-wheel angular momentum
    about their common centre (at G) without its gyroscopic part [w~] [I_V] w, which the rotational row
    adds for the whole spacecraft at once:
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
    IV_w = IVt * w + (IVg - IVt) * wg * gg + (IVs - IVt) * ws * gs
    gim = IVg * (cs.dot(gg, wd) + gdd) - u[i] - (IVs - IVt) * ws * wt_ - IWs * Om * wt_
    whl = IWs * (cs.dot(gs, wd) + Odd) + IWs * wt_ * gd - u[n + i]
    return hdot, IV_w, gim, whl


def residual_seed_form(pv: ParamView, shape: Shape, s: State, u: cs.SX, a_vec: cs.SX,
                       gimbal_gravity_of_wheel: bool = False) -> cs.SX:
    """R = M a - f in the seed's lumped form (the production build; same equations as :func:`residual`).

    The point-mass parts of every body are summed once, as the seed does with m_sc, c and [I_sc,B]:
      translation (eq. 25): m rDDot + omegaDot x S + w x (w x S) + 2 w x S' + sum m (r''_acc + r''_vel) - F
      rotation (eq. 27):    S x rDDot + I_par(omegaDot) + w x (I_par(w) + sum I w_b)
                            + sum m r x (2 w x r' + r''_acc + r''_vel) + sum (hdot without gyro) - L
    with S = sum m r (= m_sc c), I_par(v) = sum m r x (v x r). Balanced and simple-jitter devices use the
    seed's explicit eqs. 15-17 (:func:`_balanced_device`); fully coupled devices the terms of eqs. 27,
    29 and 37 per body (:func:`_body_terms`).
    """
    n = shape.n
    a = {"rDDot": a_vec[0:3], "omegaDot": a_vec[3:6], "gammaDDot": a_vec[6:6 + n],
         "OmegaDot": a_vec[6 + n:6 + 2 * n]}
    bl = bodies(pv, shape, s)
    mp = mass_properties(bl)
    ext = external(pv, shape, s, mp)
    w = s.omega_BN_B
    wd = a["omegaDot"]
    hub = bl[0]
    # point masses fixed in B: (mass, r); a balanced device's gimbal and wheel lump at G
    pts = [(hub.mass, hub.r_cB_B, None, None)]
    gyro_h = hub.inertia_times(w)  # sum of I w_b, for w x (...)
    rot = hub.inertia_times(wd)
    gim, whl = [], []
    fc_terms, fc_trans = {}, []
    for i, mode in enumerate(shape.modes):
        bg, bw = bl[1 + 2 * i], bl[2 + 2 * i]
        if mode is Mode.JITTER_FULLY_COUPLED:
            # per body, as in :func:`residual` (their centres move: nothing to lump); the moment about
            # G is shared by the gimbal row and the rotational row (about B: add rGB x the force)
            (ag, hg), (aw, hw) = fc_terms[i] = (_body_terms(bg, w, a, n, merged=True),
                                                _body_terms(bw, w, a, n, merged=True))
            rGB = pv.dev(i, "rGB_B")
            force = bg.mass * ag + bw.mass * aw
            mom_G = hg + bg.mass * cs.cross(bg.r_cB_B - rGB, ag) + hw + bw.mass * cs.cross(bw.r_cB_B - rGB, aw)
            fc_trans.append(force)
            rot += mom_G + cs.cross(rGB, force)
        else:
            pts.append((bg.mass + bw.mass, pv.dev(i, "rGB_B"), None, None))
            hdot, IV_w, g_row, w_row = _balanced_device(pv, i, s, u, a, n)
            rot += hdot
            gyro_h += IV_w
            gim.append(g_row)
            whl.append(w_row)
            continue
        f = device_frame(pv, i, s.gamma[i], s.theta[i])
        rGcG, rWcG = bg.r_cB_B - rGB, bw.r_cB_B - rGB
        mom = mom_G
        tq = u[i]
        if shape.gravity:
            tq += cs.dot(f.ggHat, bg.mass * cs.cross(rGcG, ext.g_B))
            if gimbal_gravity_of_wheel:
                tq += cs.dot(f.ggHat, bw.mass * cs.cross(rWcG, ext.g_B))
        gim.append(cs.dot(f.ggHat, mom) - tq)
        rWcAxis = pv.dev(i, "U_s") / bw.mass * f.w2Hat
        tqw = u[n + i]
        if shape.gravity:
            tqw += cs.dot(f.gsHat, bw.mass * cs.cross(rWcAxis, ext.g_B))
        whl.append(cs.dot(f.gsHat, hw + bw.mass * cs.cross(rWcAxis, aw)) - tqw)
    # the hub and the balanced devices: point masses fixed in B, lumped (m, S = sum m r, I_par)
    m = sum(p[0] for p in pts)
    S = sum(p[0] * p[1] for p in pts)
    trans = m * a["rDDot"] + cs.cross(wd, S) + cs.cross(w, cs.cross(w, S)) + sum(fc_trans) - ext.F_B

    def I_par(v):
        return sum(mm * (cs.dot(r, r) * v - cs.dot(r, v) * r) for mm, r, _, _ in pts)

    rot += cs.cross(S, a["rDDot"]) + I_par(wd) + cs.cross(w, I_par(w) + gyro_h) - ext.L_B
    return cs.vertcat(trans, rot, *gim, *whl)


def mass_matrix_and_rhs(pv: ParamView, shape: Shape, s: State, u: cs.SX, **kw):
    """M (symmetric) and f with M a = f."""
    a = cs.SX.sym("a", 6 + 2 * shape.n)
    if kw.get("mutate") is None:
        kw.pop("mutate", None)
        R = residual_seed_form(pv, shape, s, u, a, **kw)  # the production build
    else:
        R = residual(pv, shape, s, u, a, **kw)  # per-body terms, each reachable by the test-only hook
    M = cs.jacobian(R, a)  # R is linear in a: its coefficients, exactly
    f = -cs.substitute(R, a, cs.SX.zeros(a.shape))
    return M, f


def kinematics(layout: Layout, s: State, rDDot_BN_B: cs.SX, omegaDot: cs.SX, gammaDDot: cs.SX,
               OmegaDot: cs.SX) -> cs.SX:
    """xdot from the accelerations: r' = v, v' = [NB] rDDot_B, sigmaDot = 1/4 [B(sigma)] w, ..."""
    dcm = dcm_BN(s.sigma_BN)
    sigmaDot = 0.25 * mrp_B(s.sigma_BN) @ s.omega_BN_B
    thetaDot = [s.Omega[i] for i in layout.shape.jitter_indices]
    return cs.vertcat(s.v_BN_N, dcm.T @ rDDot_BN_B, sigmaDot, omegaDot, s.gammaDot, gammaDDot,
                      OmegaDot, *thetaDot)


def back_substitution(M: cs.SX, f: cs.SX, n: int) -> cs.SX:
    """Accelerations by the seed's back-substitution (see :func:`back_substitution_system`)."""
    return back_substitution_system(M, f, n)[0]


def back_substitution_system(M: cs.SX, f: cs.SX, n: int, mutate=None) -> tuple[cs.SX, dict[str, cs.SX]]:
    """Accelerations by the seed's back-substitution (eqs. 1-13, 19-24, 39-62).

    Per device the gimbal and wheel rows give
      gammaDDot = a_g.rDDot + b_g.omegaDot + c_g OmegaDot + d_g,
      OmegaDot  = a_O.rDDot + b_O.omegaDot + c_O gammaDDot + d_O,
    hence OmegaDot = p.rDDot + q.omegaDot + s with
      p = (a_O + c_O a_g) / (1 - c_O c_g), q = (b_O + c_O b_g) / (1 - c_O c_g),
      s = (c_O d_g + d_O) / (1 - c_O c_g).
    Substituted into the hub rows: [A B; C D] [rDDot; omegaDot] = [v_trans; v_rot] (a 6x6 solve).
    """
    A, B = M[0:3, 0:3], M[0:3, 3:6]
    C, D = M[3:6, 0:3], M[3:6, 3:6]
    vt, vr = f[0:3], f[3:6]
    coeffs = []
    for i in range(n):
        ig, iw = 6 + i, 6 + n + i
        mg, mw = M[ig, ig], M[iw, iw]
        a_g, b_g = -M[ig, 0:3].T / mg, -M[ig, 3:6].T / mg
        c_g, d_g = -M[ig, iw] / mg, f[ig] / mg
        a_O, b_O = -M[iw, 0:3].T / mw, -M[iw, 3:6].T / mw
        c_O, d_O = -M[iw, ig] / mw, f[iw] / mw
        d_g, d_O = _hook(mutate, f"bs.d_g[{i}]", d_g), _hook(mutate, f"bs.d_O[{i}]", d_O)
        den = _hook(mutate, f"bs.den[{i}]", 1 - c_O * c_g)
        p, q, s = (a_O + c_O * a_g) / den, (b_O + c_O * b_g) / den, (c_O * d_g + d_O) / den
        u_r, v_r = M[0:3, ig], M[0:3, iw]
        u_w, v_w = M[3:6, ig], M[3:6, iw]
        # A_contr, B_contr, C_contr, D_contr, v_trans,contr, v_rot,contr (seed eqs. 39-62)
        A += u_r @ a_g.T + (v_r + u_r * c_g) @ p.T
        B += u_r @ b_g.T + (v_r + u_r * c_g) @ q.T
        C += u_w @ a_g.T + (v_w + u_w * c_g) @ p.T
        D += u_w @ b_g.T + (v_w + u_w * c_g) @ q.T
        vt -= u_r * d_g + (v_r + u_r * c_g) * s
        vr -= u_w * d_g + (v_w + u_w * c_g) * s
        coeffs.append((a_g, b_g, c_g, d_g, p, q, s))
    # the seed eliminates rDDot first: omegaDot = [D - C A^-1 B]^-1 (v_rot - C A^-1 v_trans)
    Ainv = cs.inv(A)
    omegaDot = cs.solve(D - C @ Ainv @ B, vr - C @ Ainv @ vt)
    rDDot = Ainv @ (vt - B @ omegaDot)
    gdd, odd = [], []
    for (a_g, b_g, c_g, d_g, p, q, s) in coeffs:
        Od = cs.dot(p, rDDot) + cs.dot(q, omegaDot) + s
        gdd.append(cs.dot(a_g, rDDot) + cs.dot(b_g, omegaDot) + c_g * Od + d_g)
        odd.append(Od)
    mats = {"A": A, "B": B, "C": C, "D": D, "v_trans": vt, "v_rot": vr}
    return cs.vertcat(rDDot, omegaDot, *gdd, *odd), mats
