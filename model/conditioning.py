"""Actuator-command conditioning, as Basilisk's ``VSCMGStateEffector::ConfigureVSCMGRequests``.

Applied once per integration step from the state at its start (docs/scenarios.md); every option is off
when its key is absent or <= 0, and then the commanded torque passes through unchanged.

Order, per device (the rules observed on Basilisk 2.12.1 by ``vscmg.oracle.requests``):
1. saturation: u = clip(u, -u_max, u_max) when u_max > 0            (u_s_max, u_g_max)
2. deadband:   u = 0 when |u| < u_min (strict)                       (u_s_min, u_g_min)
3. speed cut-off: u_s = 0 when Omega_max > 0 and |Omega| >= Omega_max (no gimbal-rate cut-off)
4. friction, added after 1-3 and opposing the rate, whatever the command's sign:
       band = rate_max * ratio when ratio > 0, else 0
       rate >  band: u - u_f;   rate < -band: u + u_f;
       otherwise, with a band: u - (u_f * rate) / band;  without one (rate == 0): u
   wheel: rate Omega, u_f = u_s_f, ratio wheelLinearFrictionRatio, rate_max Omega_max;
   gimbal: rate gammaDot, u_f = u_g_f, ratio gimbalLinearFrictionRatio, rate_max gammaDot_max.
   (Older Basilisk computed the gimbal band with wheelLinearFrictionRatio; 2.12.1 uses the gimbal's
   own ratio, and so do we.) Friction can take |u| past u_max by u_f, as in the reference.
A ratio > 0 needs rate_max * ratio finite and > 0 (checked when the scenario is read).

"""

from __future__ import annotations

import casadi as cs

from .params import Shape
from .pview import ParamView


def _friction(u, rate, u_f, ratio, rate_max):
    has_band = ratio > 0
    band = cs.if_else(has_band, rate_max * ratio, 0)
    linear = u - (u_f * rate) / cs.if_else(has_band, band, 1)
    return cs.if_else(rate > band, u - u_f,
                      cs.if_else(rate < -band, u + u_f, cs.if_else(has_band, linear, u)))


def _limits(u, u_max, u_min):
    u = cs.if_else(u_max > 0, cs.fmin(cs.fmax(u, -u_max), u_max), u)
    return cs.if_else(cs.fabs(u) < u_min, 0, u)


def condition(pv: ParamView, shape: Shape, s, u: cs.SX) -> cs.SX:
    """u_applied = [u_g (N), u_s (N)] from the commanded u and the rates at the step's start."""
    n = shape.n
    ug, us = [], []
    for i in range(n):
        def d(k, i=i):
            return pv.dev(i, k)

        Om, gd = s.Omega[i], s.gammaDot[i]
        w = _limits(u[n + i], d("u_s_max"), d("u_s_min"))
        w = cs.if_else(cs.logic_and(d("Omega_max") > 0, cs.fabs(Om) >= d("Omega_max")), 0, w)
        w = _friction(w, Om, d("u_s_f"), d("wheelLinearFrictionRatio"), d("Omega_max"))
        g = _limits(u[i], d("u_g_max"), d("u_g_min"))
        g = _friction(g, gd, d("u_g_f"), d("gimbalLinearFrictionRatio"), d("gammaDot_max"))
        us.append(w)
        ug.append(g)
    return cs.vertcat(*ug, *us)
