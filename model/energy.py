"""Energy and momentum as Basilisk's spacecraft reports them (docs/scenarios.md, "What is conserved").

totOrbEnergy       = 1/2 m |v_CN|^2 - mu m / |r_CN|       (no potential term without gravity)
totOrbAngMomPntN_N = m r_CN x v_CN
totRotAngMomPntC_N = sum over hub, gimbals, wheels of I_c w_b + m (r_c - c) x (rDot_c - cDot), in N
totRotEnergy       = sum of 1/2 w_b . I_c w_b + 1/2 m |rDot_c - cDot|^2
"""

from __future__ import annotations

from typing import Iterable

import casadi as cs

from .bodies import Body
from .linalg import dcm_BN

ENERGY_NAMES = ("totOrbEnergy", "totRotEnergy", "totOrbAngMomPntN_N", "totRotAngMomPntC_N")
"""The energy and momentum figures, in Basilisk's names and order (the outputs of the model's
``energy`` Function, the simulator's log, the oracle's records)."""
ENERGY_SIZES = {"totOrbEnergy": 1, "totRotEnergy": 1, "totOrbAngMomPntN_N": 3, "totRotAngMomPntC_N": 3}
"""The size of each figure (scalars, then the two momentum vectors in frame N)."""


def _columns() -> dict[str, slice]:
    out, start = {}, 0
    for k in ENERGY_NAMES:
        out[k] = slice(start, start + ENERGY_SIZES[k])
        start += ENERGY_SIZES[k]
    return out


ENERGY_COLUMNS = _columns()
"""The energy layout: each figure's columns in one row of figures (the simulator's energy array, the
generated loop's ``E``), in :data:`ENERGY_NAMES` order."""
N_ENERGY = sum(ENERGY_SIZES.values())
"""Numbers in one row of figures (8)."""


def centre_of_mass_state(r_BN_N, v_BN_N, sigma_BN, omega_BN_B, mp):
    """r_CN_N and v_CN_N from the hub state and the mass properties."""
    dcm_NB = dcm_BN(sigma_BN).T
    c, cp = mp["c_B"], mp["cPrime_B"]
    r_CN_N = r_BN_N + dcm_NB @ c
    v_CN_N = v_BN_N + dcm_NB @ (cp + cs.cross(omega_BN_B, c))
    return r_CN_N, v_CN_N


def energy_momentum(bl: Iterable[Body], r_BN_N, v_BN_N, sigma_BN, omega_BN_B, mp, mu) -> dict:
    m, c, cp = mp["m_sc"], mp["c_B"], mp["cPrime_B"]
    r_CN_N, v_CN_N = centre_of_mass_state(r_BN_N, v_BN_N, sigma_BN, omega_BN_B, mp)
    orb_e = 0.5 * m * cs.dot(v_CN_N, v_CN_N)
    if mu is not None:
        orb_e -= mu * m / cs.norm_2(r_CN_N)
    orb_h = m * cs.cross(r_CN_N, v_CN_N)
    w = omega_BN_B
    H = cs.SX.zeros(3)
    E = 0
    for b in bl:
        rel = b.r_cB_B - c
        vrel = cs.cross(w, rel) + b.rPrime - cp
        wb = w + b.omega_rel
        Iwb = b.inertia_times(wb)
        H += Iwb + b.mass * cs.cross(rel, vrel)
        E += 0.5 * cs.dot(wb, Iwb) + 0.5 * b.mass * cs.dot(vrel, vrel)
    return dict(zip(ENERGY_NAMES, (orb_e, E, orb_h, dcm_BN(sigma_BN).T @ H)))
