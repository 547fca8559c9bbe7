"""The equations of motion per body (Newton-Euler), every term named: the verification's form.

The same equations as the production form (:mod:`vscmg.model.eom`, seed eqs. 25, 27, 29, 37 and
14-17), written so that each term can be reached by the fault hook (:mod:`vscmg.model.faults`):
``ModelOptions(form=ModelForm.PER_BODY)``. tests/test_model_forms.py shows the two agree to round-off.

Each body's contribution is written once (:func:`body_terms`) from its centre-of-mass acceleration
  rDDot_c = rDDot + omegaDot x r + w x (w x r) + 2 w x r' + dr/dgamma gammaDDot + dr/dtheta OmegaDot
            + r''_vel
and its angular-momentum rate
  dh/dt = I' w_b + I (omegaDot + w_rel') + [w~] I w_b,   w_b = w + w_rel,
which expands to the seed's u_r, v_r, k_r, u_w, v_w, k_w, the P and Q terms of eq. 29 and the terms
of eq. 37. The coefficients of the accelerations are read off these linear expressions exactly
(CasADi ``jacobian`` of an expression linear in a), the right-hand side is the rest.
"""

from __future__ import annotations

import casadi as cs

from .bodies import Body, device_frame
from .eom import State, accelerations, bodies, external, mass_properties
from .faults import Mutate, hook
from .layout import Layout
from .linalg import tilde
from .params import Mode, Shape
from .pview import ParamView


def _jitter_hook(mutate: Mutate | None):
    """:func:`vscmg.model.eom.external`'s jitter terms, each through the fault hook."""
    if mutate is None:
        return None
    return lambda i, F, M, T: (hook(mutate, f"jitter.force[{i}]", F), hook(mutate, f"jitter.moment[{i}]", M),
                               hook(mutate, f"jitter.torque[{i}]", T))


def body_terms(b: Body, w: cs.SX, a: dict[str, cs.SX], mutate=None):
    """Centre-of-mass acceleration and angular-momentum rate of body b, linear in the accelerations.

    ``mutate`` (test-only) sees each term as "<term>:<body>", term one of acc.euler, acc.centripetal,
    acc.coriolis, acc.vel, acc.gdd, acc.odd, hdot.Iprime, hdot.inertia, hdot.gyro.
    """
    H = lambda t, e: hook(mutate, f"{t}:{b.name}", e)  # noqa: E731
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
    Iprime_wb = cs.cross(b.frame_rate, Iwb) - b.inertia_times(cs.cross(b.frame_rate, wb))
    hdot = H("hdot.Iprime", Iprime_wb) + H("hdot.inertia", b.inertia_times(a["omegaDot"] + wrel_prime)) \
        + H("hdot.gyro", cs.cross(w, Iwb))
    return acc, hdot


def residual(pv: ParamView, shape: Shape, s: State, u: cs.SX, a_vec: cs.SX,
             gimbal_gravity_of_wheel: bool = False, mutate=None) -> cs.SX:
    """R(q, v, u, a) = M a - f: seed eqs. 25, 27, 29, 37 (14-17) as residuals, rows in a's order.

    ``mutate`` (test-only, ModelOptions.mutate) also sees the rows "trans", "rot", "gim[i]", "whl[i]"
    and the gravity torques "gravity.gimbal[i]", "gravity.wheel[i]" (see also :func:`body_terms`).
    """
    n = shape.n
    a = accelerations(Layout(shape), a_vec)
    bl = bodies(pv, shape, s)
    mp = mass_properties(bl)
    ext = external(pv, shape, s, mp, _jitter_hook(mutate))
    w = s.omega_BN_B
    terms = {b.name: body_terms(b, w, a, mutate) for b in bl}
    # translation (eq. 25): sum m rDDot_c = F
    trans = sum(b.mass * terms[b.name][0] for b in bl) - ext.F_B
    # rotation about B (eq. 27): sum [h_dot + m r x rDDot_c] = L_B
    rot = sum(terms[b.name][1] + b.mass * cs.cross(b.r_cB_B, terms[b.name][0]) for b in bl) - ext.L_B
    gim, whl = [], []
    for i, (mode, (bg, bw)) in enumerate(zip(shape.modes, bl.devices)):
        (ag, hg), (aw, hw) = terms[bg.name], terms[bw.name]
        f = device_frame(pv, i, s.gamma[i], s.theta[i])
        rGB = pv.dev(i, "rGB_B")
        rGcG = bg.r_cB_B - rGB
        rWcG = bw.r_cB_B - rGB
        # gimbal (eq. 29): ggHat . [moments of gimbal and wheel about G] = u_g + gravity
        mom = hg + bg.mass * cs.cross(rGcG, ag) + hw + bw.mass * cs.cross(rWcG, aw)
        tq = u[i]
        if mode is Mode.JITTER_FULLY_COUPLED and shape.gravity:
            tq += hook(mutate, f"gravity.gimbal[{i}]", cs.dot(f.ggHat, bg.mass * cs.cross(rGcG, ext.g_B)))
            if gimbal_gravity_of_wheel:
                tq += cs.dot(f.ggHat, bw.mass * cs.cross(rWcG, ext.g_B))
        gim.append(hook(mutate, f"gim[{i}]", cs.dot(f.ggHat, mom) - tq))
        # wheel (eq. 37): gsHat . [moments of the wheel about its spin axis] = u_s + gravity
        # wheel centre from its spin axis: d w2Hat (fully coupled), zero otherwise
        rWcAxis = cs.SX.zeros(3)
        if mode is Mode.JITTER_FULLY_COUPLED:
            rWcAxis = pv.dev(i, "U_s") / bw.mass * f.w2Hat
        momw = hw + bw.mass * cs.cross(rWcAxis, aw)
        tqw = u[n + i]
        if mode is Mode.JITTER_FULLY_COUPLED and shape.gravity:
            tqw += hook(mutate, f"gravity.wheel[{i}]", cs.dot(f.gsHat, bw.mass * cs.cross(rWcAxis, ext.g_B)))
        whl.append(hook(mutate, f"whl[{i}]", cs.dot(f.gsHat, momw) - tqw))
    return cs.vertcat(hook(mutate, "trans", trans), hook(mutate, "rot", rot), *gim, *whl)


def mass_matrix_and_rhs(pv: ParamView, shape: Shape, s: State, u: cs.SX, gimbal_gravity_of_wheel: bool = False,
                        mutate: Mutate | None = None):
    """M (symmetric) and f with M a = f, read off the residual: M its Jacobian in a (exact, R is linear
    in a), f minus its value at a = 0."""
    a = cs.SX.sym("a", Layout(shape).nq)
    R = residual(pv, shape, s, u, a, gimbal_gravity_of_wheel, mutate)
    M = cs.jacobian(R, a)
    f = -cs.substitute(R, a, cs.SX.zeros(a.shape))
    return M, f
