"""The initial state vector x0 of a spacecraft (docs/scenarios.md, [hub]: the file gives C's position and velocity).

The file gives the position and velocity of the total centre of mass C; the hub point B starts at
  r_BN_N = r_CN_N - [NB] c_B,   v_BN_N = v_CN_N - [NB] (cPrime_B + omega_BN_B x c_B).
"""

from __future__ import annotations

import casadi as cs
import numpy as np

from .layout import Layout
from .linalg import dcm_BN
from .params import Spacecraft


def dcm_BN_numeric(sigma) -> np.ndarray:
    """[BN] from an MRP, as numbers (the model's own :func:`vscmg.model.linalg.dcm_BN`)."""
    return np.array(cs.evalf(dcm_BN(cs.SX(cs.DM(np.asarray(sigma, dtype=float))))), dtype=float)


def initial_state(sc: Spacecraft, mass_properties) -> np.ndarray:
    """x0 of ``sc``; ``mass_properties`` is a callable x -> (m_sc, c_B, cPrime_B, ...) (the model's)."""
    lay = Layout(sc.shape)
    h = sc.hub
    x = np.zeros(lay.nx)
    x[lay.sigma_BN] = h.sigma_BNInit
    x[lay.omega_BN_B] = h.omega_BN_BInit
    x[lay.gamma] = [v.gamma for v in sc.vscmgs]
    x[lay.gammaDot] = [v.gammaDot for v in sc.vscmgs]
    x[lay.Omega] = [v.Omega for v in sc.vscmgs]
    mp = mass_properties(x)
    c = np.asarray(mp[1], dtype=float).ravel()
    cp = np.asarray(mp[2], dtype=float).ravel()
    dcm_NB = dcm_BN_numeric(h.sigma_BNInit).T
    w = np.asarray(h.omega_BN_BInit, dtype=float)
    x[lay.r_BN_N] = np.asarray(h.r_CN_NInit) - dcm_NB @ c
    x[lay.v_BN_N] = np.asarray(h.v_CN_NInit) - dcm_NB @ (cp + np.cross(w, c))
    return x
