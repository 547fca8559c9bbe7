"""Actuator-command conditioning, as Basilisk's ``VSCMGStateEffector::ConfigureVSCMGRequests``.

Applied once per integration step from the state at its start (REFERENCE.md); every option is off
when its key is absent or <= 0, and then the commanded torque passes through unchanged.

Per device, wheel (u_s) then gimbal (u_g):
1. saturation: |u| <= u_max                         (u_s_max, u_g_max)
2. deadband:   |u| <  u_min gives 0                   (u_s_min, u_g_min)
3. friction:   u -= u_f * sign(rate) outside a linear band of half-width band; inside it,
   u -= u_f * rate / band, where band = ratio * rate_max when ratio > 0 and rate_max > 0, else 0
   (wheel: rate Omega, ratio wheelLinearFrictionRatio, rate_max Omega_max;
    gimbal: rate gammaDot, ratio gimbalLinearFrictionRatio, rate_max gammaDot_max. Basilisk uses
    wheelLinearFrictionRatio for the gimbal band too; we take the gimbal's own ratio: docs/notation.md)
4. speed limit: no wheel torque when Omega_max > 0 and |Omega| >= Omega_max.
"""

from __future__ import annotations

import casadi as cs

from .params import Shape
from .pview import ParamView


def _friction(u, rate, u_f, ratio, rate_max):
    band = cs.if_else(cs.logic_and(ratio > 0, rate_max > 0), ratio * rate_max, 0)
    inside = cs.logic_and(band > 0, cs.fabs(rate) < band)
    fr = cs.if_else(inside, -u_f * rate / cs.if_else(band > 0, band, 1),
                    cs.if_else(rate > 0, -u_f, cs.if_else(rate < 0, u_f, 0)))
    return u + cs.if_else(u_f > 0, fr, 0)


def _limits(u, u_max, u_min):
    u = cs.if_else(u_max > 0, cs.fmin(cs.fmax(u, -u_max), u_max), u)
    return cs.if_else(cs.logic_and(u_min > 0, cs.fabs(u) < u_min), 0, u)


def condition(pv: ParamView, shape: Shape, s, u: cs.SX) -> cs.SX:
    """u_applied = [u_g (N), u_s (N)] from the commanded u and the rates at the step's start."""
    n = shape.n
    ug, us = [], []
    for i in range(n):
        d = lambda k: pv.dev(i, k)  # noqa: E731
        Om, gd = s.Omega[i], s.gammaDot[i]
        w = _limits(u[n + i], d("u_s_max"), d("u_s_min"))
        w = _friction(w, Om, d("u_s_f"), d("wheelLinearFrictionRatio"), d("Omega_max"))
        w = cs.if_else(cs.logic_and(d("Omega_max") > 0, cs.fabs(Om) >= d("Omega_max")), 0, w)
        g = _limits(u[i], d("u_g_max"), d("u_g_min"))
        g = _friction(g, gd, d("u_g_f"), d("gimbalLinearFrictionRatio"), d("gammaDot_max"))
        us.append(w)
        ug.append(g)
    return cs.vertcat(*ug, *us)
