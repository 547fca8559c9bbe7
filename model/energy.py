"""Energy and momentum as Basilisk's spacecraft reports them (docs/scenarios.md, "What is conserved").

totOrbEnergy       = 1/2 m |v_CN|^2 - mu m / |r_CN|       (no potential term without gravity)
totOrbAngMomPntN_N = m r_CN x v_CN
totRotAngMomPntC_N = sum over hub, gimbals, wheels of I_c w_b + m (r_c - c) x (rDot_c - cDot), in N
totRotEnergy       = sum of 1/2 w_b . I_c w_b + 1/2 m |rDot_c - cDot|^2

A conserved figure's drift is measured against its **scale** (:func:`energy_scales`, in words
:data:`SCALE_MEANING`): the sum of the magnitudes of the bodies' terms it is made of, which does not
vanish when the terms cancel (a pyramid whose wheels' momenta sum to nearly zero):

totOrbEnergy       : sum of 1/2 m_b |v_bN|^2 over the bodies + mu m / |r_CN|
totRotEnergy       : the figure itself (a sum of non-negative terms)
totOrbAngMomPntN_N : sum of m_b |r_bN| |v_bN| over the bodies
totRotAngMomPntC_N : sum of |I_c w_b + m (r_c - c) x (rDot_c - cDot)| over the bodies
with r_bN, v_bN the position and inertial velocity of body b's centre of mass.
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

SCALE_MEANING = {
    "totOrbEnergy": "the bodies' kinetic energies + |potential|",
    "totRotEnergy": "the bodies' energies: the figure itself",
    "totOrbAngMomPntN_N": "the bodies' m |r| |v| about N",
    "totRotAngMomPntC_N": "the bodies' |angular momenta| about C",
}
"""What each figure's drift is measured against (:func:`energy_scales`), in words, for output and plots."""


def centre_of_mass_state(r_BN_N, v_BN_N, sigma_BN, omega_BN_B, mp):
    """r_CN_N and v_CN_N from the hub state and the mass properties."""
    dcm_NB = dcm_BN(sigma_BN).T
    c, cp = mp["c_B"], mp["cPrime_B"]
    r_CN_N = r_BN_N + dcm_NB @ c
    v_CN_N = v_BN_N + dcm_NB @ (cp + cs.cross(omega_BN_B, c))
    return r_CN_N, v_CN_N


def _body_terms(b: Body, w, c, cp):
    """Body b's angular momentum about C (in B) and its rotational kinetic energy relative to C."""
    rel = b.r_cB_B - c
    vrel = cs.cross(w, rel) + b.rPrime - cp
    wb = w + b.omega_rel
    Iwb = b.inertia_times(wb)
    return Iwb + b.mass * cs.cross(rel, vrel), 0.5 * cs.dot(wb, Iwb) + 0.5 * b.mass * cs.dot(vrel, vrel)


def energy_momentum(bl: Iterable[Body], r_BN_N, v_BN_N, sigma_BN, omega_BN_B, mp, mu) -> dict:
    m, c, cp = mp["m_sc"], mp["c_B"], mp["cPrime_B"]
    r_CN_N, v_CN_N = centre_of_mass_state(r_BN_N, v_BN_N, sigma_BN, omega_BN_B, mp)
    orb_e = 0.5 * m * cs.dot(v_CN_N, v_CN_N)
    if mu is not None:
        orb_e -= mu * m / cs.norm_2(r_CN_N)
    orb_h = m * cs.cross(r_CN_N, v_CN_N)
    H = cs.SX.zeros(3)
    E = 0
    for b in bl:
        h_b, E_b = _body_terms(b, omega_BN_B, c, cp)
        H += h_b
        E += E_b
    return dict(zip(ENERGY_NAMES, (orb_e, E, orb_h, dcm_BN(sigma_BN).T @ H)))


def energy_scales(bl: Iterable[Body], r_BN_N, v_BN_N, sigma_BN, omega_BN_B, mp, mu) -> dict:
    """Each figure's scale (the module's docstring): non-negative; at least the figure's magnitude for
    the energies and the rotational momentum (triangle inequality; m |v_CN|^2 <= sum m_b |v_bN|^2)."""
    m, c, cp = mp["m_sc"], mp["c_B"], mp["cPrime_B"]
    r_CN_N, _ = centre_of_mass_state(r_BN_N, v_BN_N, sigma_BN, omega_BN_B, mp)
    dcm_NB = dcm_BN(sigma_BN).T
    kinetic, orbital, H, E = 0, 0, 0, 0
    for b in bl:
        r_b = r_BN_N + dcm_NB @ b.r_cB_B
        v_b = v_BN_N + dcm_NB @ (cs.cross(omega_BN_B, b.r_cB_B) + b.rPrime)
        kinetic += 0.5 * b.mass * cs.dot(v_b, v_b)
        orbital += b.mass * cs.norm_2(r_b) * cs.norm_2(v_b)
        h_b, E_b = _body_terms(b, omega_BN_B, c, cp)
        H += cs.norm_2(h_b)
        E += E_b
    orb_e = kinetic + (mu * m / cs.norm_2(r_CN_N) if mu is not None else 0)
    return dict(zip(ENERGY_NAMES, (orb_e, E, orbital, H)))
