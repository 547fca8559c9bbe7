"""The seed's equations written out term by term, independently of ``model/eom.py`` and ``bodies.py``.

Two sets, both as residuals ``LHS - RHS`` in the order of the generalised accelerations
a = [rDDot_BN_B, omegaDot_BN_B, gammaDDot (N), OmegaDot (N)]:

* :func:`fully_coupled` - seed eqs. 25 (translation, multiplied by m_sc), 27 (rotation about B), 29
  (gimbal torque, with [I_V,Vc], [P], [Q] of eqs. 30-34) and 37 (wheel torque), with the terms named
  as the seed names them: u_r, v_r, k_r (eqs. 40-42), u_w, v_w, k_w (eqs. 45-47), and the
  individual terms of eqs. 29 and 37. The reference's gravity torques (docs/scenarios.md, [gravity]: gimbal through
  its own mass lever rGcG, wheel about gsHat through d w2Hat) are added as two more named terms.
* :func:`balanced` - the seed's explicit balanced equations 14-17 (and eq. 28, the expanded form of
  eq. 15), with I_Vs = IG1 + IW1, I_Vt = IG2 + IW2, I_Vg = IG3 + IW3, I_Ws = IW1, I_Wt = IW2 and
  w_s, w_t, w_g the components of omega_BN_B along gsHat, gtHat, ggHat.

Every term is a :class:`Term` carrying the conditions under which the seed's reduction to the
balanced equations makes it vanish (``vanish``), or what it becomes when it survives (``becomes``).
Position and inertia rates seen from B (r', [I]') are CasADi derivatives (``jtimes``) of the positions
and inertias along (gamma, theta) moving at (gammaDot, Omega), not hand-written formulas.

The seed leaves rho_G and rho_W (eqs. 33-34) undefined; we read them as the mass fractions
rho_G = m_G / m_V and rho_W = m_W / m_V, with which [P] = m_W [r_WcG~] and [Q] = m_G [r_GcG~]
(the randomised identity with the model confirms the reading).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import casadi as cs

from vscmg.model.layout import Layout
from vscmg.model.linalg import dcm_BN, tilde
from vscmg.model.params import Mode, Shape
from vscmg.model.pview import ParamView

from .frames import gimbal_frame, jdot, wheel_frame

# The conditions of the balanced limit (keys used throughout vscmg.verify).
CONDITIONS = {
    "d": "d = U_s / massW = 0 (no static imbalance)",
    "J13": "J13 = U_d = 0 (no dynamic imbalance)",
    "l": "l = 0 (wheel centre on the gimbal axis' normal plane through G)",
    "L": "L = 0 (wheel centre at G along ggHat)",
    "rGcG": "rGcG = 0 (gimbal centre of mass at G)",
    "IG12": "IG12 = 0",
    "IG13": "IG13 = 0",
    "IG23": "IG23 = 0",
    "IW2=IW3": "IW2 = IW3 (axisymmetric rotor)",
}
ALL_CONDITIONS = tuple(CONDITIONS)

GROUPS = ("translation", "rotation", "gimbal", "wheel")
T, R, G, W = GROUPS  # short names in the term tables below
MASS_AT_G = ("rGcG", "L", "l", "d")  # the conditions that put both device masses at G


@dataclass
class Term:
    """One named term of a seed equation, as its contribution to LHS - RHS."""

    eq: str  # seed equation number, e.g. "25"
    group: str  # translation | rotation | gimbal | wheel
    name: str  # the seed's name of the term
    device: int | None
    expr: cs.SX
    vanish: tuple[str, ...] | None = None  # conditions (keys of CONDITIONS) that make it vanish
    becomes: str = ""  # for a surviving term: what it is in the balanced equations

    @property
    def label(self) -> str:
        return self.name if self.device is None else f"{self.name} [{self.device}]"


@dataclass
class Equations:
    """A set of seed equations: named terms per group, and their sums as residual rows."""

    shape: Shape
    terms: list[Term] = field(default_factory=list)

    def add(self, *args, **kw) -> None:
        self.terms.append(Term(*args, **kw))

    def group_rows(self, group: str) -> cs.SX:
        vector = group in ("translation", "rotation")
        rows = [cs.SX.zeros(3)] if vector else [cs.SX(0) for _ in range(self.shape.n)]
        for t in self.terms:
            if t.group != group:
                continue
            if vector:
                rows[0] = rows[0] + t.expr
            else:
                rows[t.device] = rows[t.device] + t.expr
        return cs.vertcat(*rows)

    def residual(self) -> cs.SX:
        return cs.vertcat(*(self.group_rows(g) for g in GROUPS))


def _hook(mutate, key: str, expr):
    return expr if mutate is None else mutate(key, expr)


def _unpack(shape: Shape, x, a):
    lay = Layout(shape)
    n = shape.n
    th = [x[lay.theta_index(i)] if lay.theta_index(i) is not None else None for i in range(n)]
    return dict(r=x[lay.r_BN_N], sigma=x[lay.sigma_BN], w=x[lay.omega_BN_B], gamma=x[lay.gamma],
                gammaDot=x[lay.gammaDot], Omega=x[lay.Omega], theta=th, rDDot=a[lay.rDDot], wDot=a[lay.omegaDot],
                gdd=a[lay.gammaDDot], odd=a[lay.OmegaDot])


def _mass_properties(bodies, angles, rates):
    """m_sc, c, c', [I_sc,B], [I_sc,B]' from (mass, r_cB, I_c) of every body; rates by jtimes."""
    m = sum(b[0] for b in bodies)
    c = sum(b[0] * b[1] for b in bodies) / m
    I = cs.SX.zeros(3, 3)
    for mb, r, Ic in bodies:
        rt = tilde(r)
        I = I + Ic + mb * rt @ rt.T
    return m, c, jdot(c, angles, rates), I, jdot(I, angles, rates)


def _gravity(pv: ParamView, shape: Shape, r_BN_N, sigma, m, c):
    """F and L_B of point-mass gravity at C on the total mass (docs/scenarios.md); g_B for the devices."""
    if not shape.gravity:
        z = cs.SX.zeros(3)
        return z, z, z
    dcm = dcm_BN(sigma)
    r_CN_N = r_BN_N + dcm.T @ c
    g_B = dcm @ (-pv.mu * r_CN_N / cs.norm_2(r_CN_N) ** 3)
    F = m * g_B
    return F, cs.cross(c, F), g_B


def fully_coupled(shape: Shape, x, u, a, p, mutate=None) -> Equations:
    """Seed eqs. 25, 27, 29, 37 for a spacecraft whose devices are all fully coupled."""
    if any(m is not Mode.JITTER_FULLY_COUPLED for m in shape.modes):
        raise ValueError("fully_coupled: every device must be in mode jitter_fully_coupled")
    pv = ParamView(shape, p)
    s = _unpack(shape, x, a)
    n = shape.n
    angles = cs.vertcat(s["gamma"], *s["theta"])
    rates = cs.vertcat(s["gammaDot"], s["Omega"])
    dev, bodies = _coupled_devices(pv, n, s)
    m, c, cP, I_sc, I_scP = _mass_properties(bodies, angles, rates)
    F, L_B, g_B = _gravity(pv, shape, s["r"], s["sigma"], m, c)
    eqs = Equations(shape)
    H = lambda key, e: _hook(mutate, key, e)  # noqa: E731
    wt = tilde(s["w"])
    _hub_terms(eqs, H, s, wt, m, c, cP, I_sc, I_scP, F, L_B)
    for i, k in enumerate(dev):
        v = _device_motion(k, s, i, wt)
        add = _adder(eqs, H, i)
        _device_hub_terms(add, v)
        _gimbal_terms(add, v, u[i], g_B if shape.gravity else None)
        _wheel_terms(add, v, u[n + i], g_B if shape.gravity else None)
    return eqs


def _coupled_devices(pv: ParamView, n: int, s: dict) -> tuple[list[dict], list]:
    """Each fully coupled device's frames, numbers, positions and inertias (dicts), and every body's
    (mass, r_cB, I_c), the hub first."""
    dev = []
    bodies = [(pv.mHub, pv.r_BcB_B, pv.IHubPntBc_B)]
    for i in range(n):
        D = lambda k: pv.dev(i, k)  # noqa: E731
        gs, gt, gg, C_BG = gimbal_frame(D("gsHat0_B"), D("gtHat0_B"), D("ggHat_B"), s["gamma"][i])
        th = s["theta"][i]
        w2, w3, C_BW = wheel_frame(C_BG, th)
        ct, st = cs.cos(th), cs.sin(th)
        mG, mW = D("massG"), D("massW")
        d, l, L = D("U_s") / mW, D("l"), D("L")
        J11, J12, J13 = D("IW1"), cs.SX(0), D("U_d")  # seed: J12 = J23 = 0, J13 = U_d
        IG_G = cs.vertcat(cs.horzcat(D("IG1"), D("IG12"), D("IG13")),
                          cs.horzcat(D("IG12"), D("IG2"), D("IG23")),
                          cs.horzcat(D("IG13"), D("IG23"), D("IG3")))
        IW_W = cs.vertcat(cs.horzcat(J11, J12, J13), cs.horzcat(J12, D("IW2"), 0),
                          cs.horzcat(J13, 0, D("IW3")))
        rGB = D("rGB_B")
        r_GcG = C_BG @ D("rGcG_G")
        r_WcG = L * gg + l * gs + d * w2
        I_G = C_BG @ IG_G @ C_BG.T
        I_W = C_BW @ IW_W @ C_BW.T
        bodies += [(mG, rGB + r_GcG, I_G), (mW, rGB + r_WcG, I_W)]
        dev.append(dict(gs=gs, gt=gt, gg=gg, w2=w2, w3=w3, ct=ct, st=st, mG=mG, mW=mW, d=d, l=l, L=L,
                        J11=J11, J12=J12, J13=J13, rGB=rGB, r_GcG=r_GcG, r_WcG=r_WcG, I_G=I_G, I_W=I_W))
    return dev, bodies


def _hub_terms(eqs: "Equations", H, s: dict, wt, m, c, cP, I_sc, I_scP, F, L_B) -> None:
    """Eqs. 25 and 27's terms of the spacecraft as a whole (mass properties, external force and torque);
    ``wt`` is [w~]."""
    w = s["w"]
    rDD, wD = s["rDDot"], s["wDot"]
    ct_ = tilde(c)
    eqs.add("25", T, "m_sc rDDot", None, H("25:m_sc rDDot", m * rDD), becomes="eq. 14: same")
    eqs.add("25", T, "-m_sc [c~] omegaDot", None, H("25:-m_sc [c~] omegaDot", -m * ct_ @ wD),
            becomes="eq. 14: same, c equal when the device masses sit at G (rGcG = L = l = d = 0)")
    eqs.add("25", T, "-F", None, H("25:-F", -F), becomes="eq. 14: same")
    eqs.add("25", T, "2 m_sc [w~] c'", None, H("25:2 m_sc [w~] c'", 2 * m * wt @ cP),
            vanish=("rGcG", "l", "d"))
    eqs.add("25", T, "m_sc [w~]^2 c", None, H("25:m_sc [w~]^2 c", m * wt @ wt @ c), becomes="eq. 14: same")
    eqs.add("27", R, "m_sc [c~] rDDot", None, H("27:m_sc [c~] rDDot", m * ct_ @ rDD), becomes="eq. 15: same")
    eqs.add("27", R, "[I_sc,B] omegaDot", None, H("27:[I_sc,B] omegaDot", I_sc @ wD),
            becomes="eq. 15: same, [I_sc,B] equal under all the conditions")
    eqs.add("27", R, "-L_B", None, H("27:-L_B", -L_B), becomes="eq. 15: same")
    eqs.add("27", R, "[I_sc,B]' w", None, H("27:[I_sc,B]' w", I_scP @ w), becomes="eq. 15: same")
    eqs.add("27", R, "[w~][I_sc,B] w", None, H("27:[w~][I_sc,B] w", wt @ I_sc @ w), becomes="eq. 15: same")


def _device_motion(k: dict, s: dict, i: int, wt) -> SimpleNamespace:
    """Device ``i``'s positions, rates and inertias of eqs. 25-37 (and those of V = gimbal + wheel,
    eqs. 30-34), with the state's rates and accelerations ([w~] is ``wt``), for the term tables."""
    w = s["w"]
    rDD, wD = s["rDDot"], s["wDot"]
    gs, gt, gg, w2, w3 = k["gs"], k["gt"], k["gg"], k["w2"], k["w3"]
    ct, st, mG, mW, d, l = k["ct"], k["st"], k["mG"], k["mW"], k["d"], k["l"]
    J11, J12, J13 = k["J11"], k["J12"], k["J13"]
    I_G, I_W, r_GcG, r_WcG, rGB = k["I_G"], k["I_W"], k["r_GcG"], k["r_WcG"], k["rGB"]
    ang = cs.vertcat(s["gamma"][i], s["theta"][i])
    rat = cs.vertcat(s["gammaDot"][i], s["Omega"][i])
    gd, Om, gdd, odd = s["gammaDot"][i], s["Omega"][i], s["gdd"][i], s["odd"][i]
    ggt = tilde(gg)
    r_GcB, r_WcB = rGB + r_GcG, rGB + r_WcG
    r_GcB_p, r_WcB_p = jdot(r_GcB, ang, rat), jdot(r_WcB, ang, rat)
    r_GcG_p = r_GcB_p
    I_G_p, I_W_p = jdot(I_G, ang, rat), jdot(I_W, ang, rat)
    om_GB = gd * gg
    om_WB = gd * gg + Om * gs
    om_GN, om_WN = w + om_GB, w + om_WB
    kbr = (2 * d * gd * Om * st - l * gd ** 2) * gs - d * gd ** 2 * ct * gt - d * Om ** 2 * w2
    # the VSCMG V = gimbal + wheel (eqs. 30-34)
    mV = mG + mW
    rhoG, rhoW = mG / mV, mW / mV
    r_VcG = (mG * r_GcG + mW * r_WcG) / mV
    r_GcVc, r_WcVc = r_GcG - r_VcG, r_WcG - r_VcG
    r_VcB = rGB + r_VcG
    r_GcVc_p, r_WcVc_p, r_VcB_p = (jdot(v, ang, rat) for v in (r_GcVc, r_WcVc, r_VcB))
    I_V = (I_G + mG * tilde(r_GcVc) @ tilde(r_GcVc).T + I_W + mW * tilde(r_WcVc) @ tilde(r_WcVc).T)
    P = mW * rhoG * tilde(r_WcVc) - mG * rhoW * tilde(r_GcVc) + mW * tilde(r_VcG)
    Q = mG * rhoW * tilde(r_GcVc) - mW * rhoG * tilde(r_WcVc) + mG * tilde(r_VcG)
    return SimpleNamespace(w=w, wt=wt, rDD=rDD, wD=wD, gs=gs, gt=gt, gg=gg, w2=w2, w3=w3, ct=ct, st=st, mG=mG, mW=mW,
                           d=d, l=l, J11=J11, J12=J12, J13=J13, I_G=I_G, I_W=I_W, r_GcG=r_GcG, r_WcG=r_WcG, rGB=rGB,
                           ang=ang, rat=rat, gd=gd, Om=Om, gdd=gdd, odd=odd, ggt=ggt, r_GcB=r_GcB, r_WcB=r_WcB,
                           r_GcB_p=r_GcB_p, r_WcB_p=r_WcB_p, r_GcG_p=r_GcG_p, I_G_p=I_G_p, I_W_p=I_W_p, om_GB=om_GB,
                           om_WB=om_WB, om_GN=om_GN, om_WN=om_WN, kbr=kbr, mV=mV, rhoG=rhoG, rhoW=rhoW, r_VcG=r_VcG,
                           r_GcVc=r_GcVc, r_WcVc=r_WcVc, r_VcB=r_VcB, r_GcVc_p=r_GcVc_p, r_WcVc_p=r_WcVc_p,
                           r_VcB_p=r_VcB_p, I_V=I_V, P=P, Q=Q)


def _adder(eqs: "Equations", H, i: int):
    """``add(eq, group, name, expr, **kw)``: a term of device ``i``, hook key ``"<eq>:<name>[<i>]"``."""
    def add(eq, grp, name, expr, **kw):
        eqs.add(eq, grp, name, i, H(f"{eq}:{name}[{i}]", expr), **kw)

    return add


def _device_hub_terms(add, v: SimpleNamespace) -> None:
    """Device terms of eqs. 25 (times m_sc) and 27: u_r, v_r, k_r (eqs. 40-42), u_w, v_w, k_w
    (eqs. 45-47)."""
    gdd, odd, r_GcB_p, gs, gt, w2, I_G_p = v.gdd, v.odd, v.r_GcB_p, v.gs, v.gt, v.w2, v.I_G_p
    r_GcG_p, I_W, I_W_p, om_WB, r_WcB_p, kbr = v.r_GcG_p, v.I_W, v.I_W_p, v.om_WB, v.r_WcB_p, v.kbr
    r_GcG, w3, ggt, mW, ct, I_G, gg, gd, wt = v.r_GcG, v.w3, v.ggt, v.mW, v.ct, v.I_G, v.gg, v.gd, v.wt
    mG, l, d, Om, r_GcB, r_WcB, st = v.mG, v.l, v.d, v.Om, v.r_GcB, v.r_WcB, v.st
    # eq. 25 (times m_sc): u_r gammaDDot, v_r OmegaDot, k_r (eqs. 40-42)
    add("25", T, "u_r: m_G [gg~] r_GcG gammaDDot", mG * ggt @ r_GcG * gdd, vanish=("rGcG",))
    add("25", T, "u_r: -m_W d c(theta) gs gammaDDot", -mW * d * ct * gs * gdd, vanish=("d",))
    add("25", T, "u_r: m_W l gt gammaDDot", mW * l * gt * gdd, vanish=("l",))
    add("25", T, "v_r: m_W d w3 OmegaDot", mW * d * w3 * odd, vanish=("d",))
    add("25", T, "k_r: m_G gammaDot [gg~] r'_GcB", mG * gd * ggt @ r_GcB_p, vanish=("rGcG",))
    add("25", T, "k_r: m_W (2 d gammaDot Omega s(theta) - l gammaDot^2) gs",
        mW * (2 * d * gd * Om * st - l * gd ** 2) * gs, vanish=("d", "l"))
    add("25", T, "k_r: -m_W d gammaDot^2 c(theta) gt", -mW * d * gd ** 2 * ct * gt, vanish=("d",))
    add("25", T, "k_r: -m_W d Omega^2 w2", -mW * d * Om ** 2 * w2, vanish=("d",))
    # eq. 27: u_w gammaDDot, v_w OmegaDot, k_w (eqs. 45-47)
    add("27", R, "u_w: [I_G] gg gammaDDot", I_G @ gg * gdd,
        becomes="eq. 15: part of I_Vg gg gammaDDot (IG3; along gg when IG13 = IG23 = 0)")
    add("27", R, "u_w: m_G [r_GcB~][gg~] r_GcG gammaDDot", mG * tilde(r_GcB) @ ggt @ r_GcG * gdd,
        vanish=("rGcG",))
    add("27", R, "u_w: [I_W] gg gammaDDot", I_W @ gg * gdd,
        becomes="eq. 15: part of I_Vg gg gammaDDot (IW3; along gg when J13 = 0, IW2 = IW3)")
    add("27", R, "u_w: m_W [r_WcB~](l gt - d c(theta) gs) gammaDDot",
        mW * tilde(r_WcB) @ (l * gt - d * ct * gs) * gdd, vanish=("l", "d"))
    add("27", R, "v_w: [I_W] gs OmegaDot", I_W @ gs * odd,
        becomes="eq. 15: I_Ws gs OmegaDot (gs a principal axis when J13 = 0)")
    add("27", R, "v_w: m_W d [r_WcB~] w3 OmegaDot", mW * d * tilde(r_WcB) @ w3 * odd, vanish=("d",))
    add("27", R, "k_w: [I_G]' gammaDot gg", I_G_p @ (gd * gg), vanish=("IG13", "IG23"))
    add("27", R, "k_w: [w~][I_G] gammaDot gg", wt @ I_G @ (gd * gg), becomes="eq. 15: same")
    add("27", R, "k_w: m_G [w~][r_GcB~] r'_GcB", mG * wt @ tilde(r_GcB) @ r_GcB_p, vanish=("rGcG",))
    add("27", R, "k_w: m_G gammaDot [r_GcB~][gg~] r'_GcG", mG * gd * tilde(r_GcB) @ ggt @ r_GcG_p,
        vanish=("rGcG",))
    add("27", R, "k_w: [I_W] Omega gammaDot gt", I_W @ (Om * gd * gt),
        becomes="eq. 15: I_Wt Omega gammaDot gt (needs J13 = 0, IW2 = IW3)")
    add("27", R, "k_w: [I_W]' omega_W/B", I_W_p @ om_WB,
        becomes="eq. 15: Omega gammaDot (I_Ws - I_Wt) gt (needs J13 = 0, IW2 = IW3)")
    add("27", R, "k_w: [w~][I_W] omega_W/B", wt @ I_W @ om_WB, becomes="eq. 15: same")
    add("27", R, "k_w: m_W [w~][r_WcB~] r'_WcB", mW * wt @ tilde(r_WcB) @ r_WcB_p, vanish=("l", "d"))
    add("27", R, "k_w: m_W [r_WcB~] (k_r bracket)", mW * tilde(r_WcB) @ kbr, vanish=("l", "d"))


def _gimbal_terms(add, v: SimpleNamespace, u_g, g_B) -> None:
    """Eq. 29 (gimbal torque), LHS - RHS; ``g_B`` the gravity at C (None without gravity)."""
    gg, rDD, wD, gdd, odd, kbr, om_GN, om_WN = v.gg, v.rDD, v.wD, v.gdd, v.odd, v.kbr, v.om_GN, v.om_WN
    I_V, r_GcG, gs, r_GcG_p, P, I_G_p, I_G, I_W = v.I_V, v.r_GcG, v.gs, v.r_GcG_p, v.P, v.I_G_p, v.I_G, v.I_W
    gt, I_W_p, mV, ggt, d, w3, wt, Om, gd, mG = v.gt, v.I_W_p, v.mV, v.ggt, v.d, v.w3, v.wt, v.Om, v.gd, v.mG
    mW, r_VcG, l, Q, r_GcVc, r_GcVc_p, r_WcVc = v.mW, v.r_VcG, v.l, v.Q, v.r_GcVc, v.r_GcVc_p, v.r_WcVc
    r_WcVc_p, r_VcB_p, r_VcB, ct = v.r_WcVc_p, v.r_VcB_p, v.r_VcB, v.ct
    # eq. 29 (gimbal torque), LHS - RHS
    ggT = gg.T
    add("29", G, "gg^T m_V [r_VcG~] rDDot", ggT @ (mV * tilde(r_VcG)) @ rDD, vanish=MASS_AT_G)
    add("29", G, "gg^T [I_V,Vc] omegaDot", ggT @ I_V @ wD,
        becomes="eq. 16: I_Vg gg^T omegaDot (gg principal: IG13 = IG23 = 0, J13 = 0, IW2 = IW3)")
    add("29", G, "gg^T m_V [r_VcG~][r_VcB~]^T omegaDot", ggT @ (mV * tilde(r_VcG) @ tilde(r_VcB).T) @ wD,
        vanish=MASS_AT_G)
    add("29", G, "gg^T [I_G] gg gammaDDot", ggT @ I_G @ gg * gdd, becomes="eq. 16: IG3 gammaDDot")
    add("29", G, "gg^T [I_W] gg gammaDDot", ggT @ I_W @ gg * gdd,
        becomes="eq. 16: IW3 gammaDDot (IW2 s^2 + IW3 c^2: needs IW2 = IW3)")
    add("29", G, "gg^T [P](l gt - d c(theta) gs) gammaDDot", ggT @ P @ (l * gt - d * ct * gs) * gdd,
        vanish=("l", "d"))
    add("29", G, "gg^T [Q][gg~] r_GcG gammaDDot", ggT @ Q @ ggt @ r_GcG * gdd, vanish=("rGcG",))
    add("29", G, "gg^T [I_W] gs OmegaDot", ggT @ I_W @ gs * odd, vanish=("J13",))
    add("29", G, "gg^T [P] d w3 OmegaDot", ggT @ P @ (d * w3) * odd, vanish=("d",))
    add("29", G, "gg^T gammaDot [Q][gg~] r'_GcG", ggT @ (gd * Q @ ggt @ r_GcG_p), vanish=("rGcG",))
    add("29", G, "gg^T [P] (k_r bracket)", ggT @ P @ kbr, vanish=("l", "d"))
    add("29", G, "gg^T [I_G]' omega_G/N", ggT @ I_G_p @ om_GN,
        becomes="eq. 16: part of -(I_Vs - I_Vt) w_s w_t")
    add("29", G, "gg^T [w~][I_G] omega_G/N", ggT @ wt @ I_G @ om_GN,
        becomes="eq. 16: part of -(I_Vs - I_Vt) w_s w_t")
    add("29", G, "gg^T [I_W] Omega gammaDot gt", ggT @ I_W @ (Om * gd * gt), vanish=("J13", "IW2=IW3"))
    add("29", G, "gg^T [I_W]' omega_W/N", ggT @ I_W_p @ om_WN,
        becomes="eq. 16: part of -(I_Vs - I_Vt) w_s w_t - I_Ws Omega w_t")
    add("29", G, "gg^T [w~][I_W] omega_W/N", ggT @ wt @ I_W @ om_WN,
        becomes="eq. 16: part of -(I_Vs - I_Vt) w_s w_t - I_Ws Omega w_t")
    add("29", G, "gg^T m_G [r_GcVc~](2[w~] r'_GcVc + [w~]^2 r_GcVc)",
        ggT @ (mG * tilde(r_GcVc) @ (2 * wt @ r_GcVc_p + wt @ wt @ r_GcVc)), vanish=MASS_AT_G)
    add("29", G, "gg^T m_W [r_WcVc~](2[w~] r'_WcVc + [w~]^2 r_WcVc)",
        ggT @ (mW * tilde(r_WcVc) @ (2 * wt @ r_WcVc_p + wt @ wt @ r_WcVc)), vanish=MASS_AT_G)
    add("29", G, "gg^T m_V [r_VcG~](2[w~] r'_VcB + [w~]^2 r_VcB)",
        ggT @ (mV * tilde(r_VcG) @ (2 * wt @ r_VcB_p + wt @ wt @ r_VcB)), vanish=MASS_AT_G)
    add("29", G, "-u_g", -u_g, becomes="eq. 16: same")
    if g_B is not None:
        add("29", G, "-gg^T m_G [r_GcG~] g (reference gravity)", -ggT @ (mG * cs.cross(r_GcG, g_B)),
            vanish=("rGcG",))


def _wheel_terms(add, v: SimpleNamespace, u_s, g_B) -> None:
    """Eq. 37 (wheel torque), LHS - RHS; ``g_B`` the gravity at C (None without gravity)."""
    gs, rDD, wD, gdd, J11, odd, om_WN, gd, st = v.gs, v.rDD, v.wD, v.gdd, v.J11, v.odd, v.om_WN, v.gd, v.st
    I_W, mW, I_W_p, Om, ct, d, w3, J12, J13 = v.I_W, v.mW, v.I_W_p, v.Om, v.ct, v.d, v.w3, v.J12, v.J13
    l, wt, w2, w, r_WcB, r_WcB_p = v.l, v.wt, v.w2, v.w, v.r_WcB, v.r_WcB_p
    # eq. 37 (wheel torque), LHS - RHS
    gsT = gs.T
    add("37", W, "m_W d w3^T rDDot", mW * d * w3.T @ rDD, vanish=("d",))
    add("37", W, "gs^T [I_W] omegaDot", gsT @ I_W @ wD, becomes="eq. 17: I_Ws gs^T omegaDot (J13 = 0)")
    add("37", W, "m_W d gs^T [w2~][r_WcB~]^T omegaDot", mW * d * gsT @ tilde(w2) @ tilde(r_WcB).T @ wD,
        vanish=("d",))
    add("37", W, "(J12 s(theta) + J13 c(theta)) gammaDDot", (J12 * st + J13 * ct) * gdd, vanish=("J13",))
    add("37", W, "-m_W d l s(theta) gammaDDot", -mW * d * l * st * gdd, vanish=("d",))
    add("37", W, "J11 OmegaDot", J11 * odd, becomes="eq. 17: I_Ws OmegaDot")
    add("37", W, "m_W d^2 OmegaDot", mW * d ** 2 * odd, vanish=("d",))
    add("37", W, "gs^T [I_W]' omega_W/N", gsT @ I_W_p @ om_WN,
        becomes="eq. 17: part of I_Ws w_t gammaDot (needs IW2 = IW3)")
    add("37", W, "gs^T [w~][I_W] omega_W/N", gsT @ wt @ I_W @ om_WN,
        becomes="eq. 17: part of I_Ws w_t gammaDot (needs IW2 = IW3)")
    add("37", W, "gs^T m_W d [w2~](2 [r'_WcB~]^T w + [w~]^2 r_WcB)",
        mW * d * gsT @ tilde(w2) @ (2 * tilde(r_WcB_p).T @ w + wt @ wt @ r_WcB), vanish=("d",))
    add("37", W, "-(J13 s(theta) - J12 c(theta)) Omega gammaDot", -(J13 * st - J12 * ct) * Om * gd,
        vanish=("J13",))
    add("37", W, "m_W d^2 gammaDot^2 c(theta) s(theta)", mW * d ** 2 * gd ** 2 * ct * st, vanish=("d",))
    add("37", W, "-u_s", -u_s, becomes="eq. 17: same")
    if g_B is not None:
        add("37", W, "-gs^T m_W [(d w2)~] g (reference gravity)", -gsT @ (mW * cs.cross(d * w2, g_B)),
            vanish=("d",))


def balanced(shape: Shape, x, u, a, p, mutate=None, rotation_form: str = "15") -> Equations:
    """The seed's balanced equations 14, 15 (or its expanded form 28), 16 and 17.

    The device masses sit at G and the wheel inertia diag(IW1, IW2, IW3) is held in the gimbal
    frame, as in the reference (docs/scenarios.md). ``x`` may carry wheel angles: they are not used.
    """
    pv = ParamView(shape, p)
    s = _unpack(shape, x, a)
    n = shape.n
    w = s["w"]
    wt = tilde(w)
    bodies = [(pv.mHub, pv.r_BcB_B, pv.IHubPntBc_B)]
    dev = []
    for i in range(n):
        D = lambda k: pv.dev(i, k)  # noqa: E731
        gs, gt, gg, C_BG = gimbal_frame(D("gsHat0_B"), D("gtHat0_B"), D("ggHat_B"), s["gamma"][i])
        I_G = C_BG @ cs.diag(cs.vertcat(D("IG1"), D("IG2"), D("IG3"))) @ C_BG.T
        I_W = C_BG @ cs.diag(cs.vertcat(D("IW1"), D("IW2"), D("IW3"))) @ C_BG.T
        bodies += [(D("massG"), D("rGB_B"), I_G), (D("massW"), D("rGB_B"), I_W)]
        dev.append(dict(gs=gs, gt=gt, gg=gg, I_G=I_G, I_W=I_W, IVs=D("IG1") + D("IW1"),
                        IVt=D("IG2") + D("IW2"), IVg=D("IG3") + D("IW3"), IWs=D("IW1"), IWt=D("IW2")))
    m, c, cP, I_sc, I_scP = _mass_properties(bodies, s["gamma"], s["gammaDot"])
    F, L_B, _ = _gravity(pv, shape, s["r"], s["sigma"], m, c)
    eqs = Equations(shape)
    H = lambda key, e: _hook(mutate, key, e)  # noqa: E731
    rDD, wD = s["rDDot"], s["wDot"]
    ct_ = tilde(c)
    eqs.add("14", T, "m_sc rDDot", None, H("14:m_sc rDDot", m * rDD))
    eqs.add("14", T, "-m_sc [c~] omegaDot", None, H("14:-m_sc [c~] omegaDot", -m * ct_ @ wD))
    eqs.add("14", T, "-F", None, H("14:-F", -F))
    eqs.add("14", T, "2 m_sc [w~] c'", None, H("14:2 m_sc [w~] c'", 2 * m * wt @ cP))
    eqs.add("14", T, "m_sc [w~]^2 c", None, H("14:m_sc [w~]^2 c", m * wt @ wt @ c))
    req = rotation_form
    eqs.add(req, R, "m_sc [c~] rDDot", None, H(f"{req}:m_sc [c~] rDDot", m * ct_ @ rDD))
    eqs.add(req, R, "[I_sc,B] omegaDot", None, H(f"{req}:[I_sc,B] omegaDot", I_sc @ wD))
    eqs.add(req, R, "-L_B", None, H(f"{req}:-L_B", -L_B))
    if rotation_form == "15":
        eqs.add(req, R, "[I_sc,B]' w", None, H("15:[I_sc,B]' w", I_scP @ w))
    eqs.add(req, R, "[w~][I_sc,B] w", None, H(f"{req}:[w~][I_sc,B] w", wt @ I_sc @ w))
    for i, k in enumerate(dev):
        gs, gt, gg = k["gs"], k["gt"], k["gg"]
        IVs, IVt, IVg, IWs, IWt = k["IVs"], k["IVt"], k["IVg"], k["IWs"], k["IWt"]
        gd, Om, gdd, odd = s["gammaDot"][i], s["Omega"][i], s["gdd"][i], s["odd"][i]
        ws, wtt, wg = cs.dot(gs, w), cs.dot(gt, w), cs.dot(gg, w)

        def add(eq, grp, name, expr):
            eqs.add(eq, grp, name, i, H(f"{eq}:{name}[{i}]", expr))

        add(req, R, "I_Vg gg gammaDDot", IVg * gg * gdd)
        add(req, R, "I_Ws gs OmegaDot", IWs * gs * odd)
        if rotation_form == "15":
            add("15", R, "I_Wt Omega gammaDot gt", IWt * Om * gd * gt)
            add("15", R, "Omega gammaDot (I_Ws - I_Wt) gt", Om * gd * (IWs - IWt) * gt)
            add("15", R, "[w~][I_G] gammaDot gg", wt @ k["I_G"] @ (gd * gg))
            add("15", R, "[w~][I_W] omega_W/B", wt @ k["I_W"] @ (gd * gg + Om * gs))
        else:
            add("28", R, "w_t gammaDot (I_Vs - I_Vt + I_Vg) gs", wtt * gd * (IVs - IVt + IVg) * gs)
            add("28", R, "[w_s gammaDot (I_Vs - I_Vt - I_Vg) + I_Ws Omega (gammaDot + w_g)] gt",
                (ws * gd * (IVs - IVt - IVg) + IWs * Om * (gd + wg)) * gt)
            add("28", R, "-w_t I_Ws Omega gg", -wtt * IWs * Om * gg)
        add("16", G, "I_Vg (gg^T omegaDot + gammaDDot)", IVg * (cs.dot(gg, wD) + gdd))
        add("16", G, "-u_g", -u[i])
        add("16", G, "-(I_Vs - I_Vt) w_s w_t", -(IVs - IVt) * ws * wtt)
        add("16", G, "-I_Ws Omega w_t", -IWs * Om * wtt)
        add("17", W, "I_Ws (gs^T omegaDot + OmegaDot)", IWs * (cs.dot(gs, wD) + odd))
        add("17", W, "I_Ws w_t gammaDot", IWs * wtt * gd)
        add("17", W, "-u_s", -u[n + i])
    return eqs
