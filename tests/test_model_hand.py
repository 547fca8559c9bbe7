"""Tiny problems worked out by hand, and the two builds (baked numbers, parameter vector) agreeing.

One balanced device at B on a hub whose centre of mass is at B and whose principal axes are the
gimbal frame's, everything at rest. With c = 0 the translation decouples, and:
* a wheel torque u_s spins the wheel up and the hub back about gsHat (seed eqs. 15, 17):
      J_s omegaDot_s + I_Ws OmegaDot = 0,  I_Ws (omegaDot_s + OmegaDot) = u_s
  => omegaDot_s = -u_s / (J_s - I_Ws), OmegaDot = u_s / I_Ws + u_s / (J_s - I_Ws), gammaDDot = 0;
* a gimbal torque u_g turns the gimbal and the hub back about ggHat (seed eqs. 15, 16):
      omegaDot_g = -u_g / (J_g - I_Vg), gammaDDot = u_g / I_Vg + u_g / (J_g - I_Vg),
where J is the whole spacecraft's inertia about B (hub + gimbal + wheel) along that axis and
I_Vg = IG3 + IW3.
"""

from __future__ import annotations

import numpy as np
import pytest

from vscmg.model.build import build_model
from vscmg.model.library import random_spacecraft
from vscmg.model.params import Hub, Mode, ParamMode, Spacecraft, Vscmg

from states import random_states

HUB = Hub(mHub=100.0, r_BcB_B=(0.0, 0.0, 0.0), IHubPntBc_B=((10.0, 0, 0), (0, 20.0, 0), (0, 0, 30.0)),
          r_CN_NInit=(0, 0, 0), v_CN_NInit=(0, 0, 0), sigma_BNInit=(0, 0, 0), omega_BN_BInit=(0, 0, 0))
DEV = Vscmg(mode=Mode.BALANCED, rGB_B=(0.0, 0.0, 0.0), gsHat0_B=(1.0, 0, 0), gtHat0_B=(0, 1.0, 0),
            ggHat_B=(0, 0, 1.0), Omega=0.0, gamma=0.0, gammaDot=0.0, IW1=0.4, IW2=0.2, IW3=0.25, IG1=0.1,
            IG2=0.2, IG3=0.3, U_s=0.0, U_d=0.0, l=0.0, L=0.0, massW=6.0, massG=4.0)
SC = Spacecraft(HUB, (DEV,))


def accel(u_g: float, u_s: float) -> np.ndarray:
    model = build_model(SC)
    x = np.zeros(model.layout.nx)
    return np.array(model.call("accel", x, [u_g, u_s])).ravel()


def test_wheel_torque_spins_hub_back():
    u_s = 0.3
    J_s = 10.0 + DEV.IG1 + DEV.IW1
    a = accel(0.0, u_s)
    assert a[3] == pytest.approx(-u_s / (J_s - DEV.IW1), rel=1e-14)
    assert a[7] == pytest.approx(u_s / DEV.IW1 + u_s / (J_s - DEV.IW1), rel=1e-14)
    assert a[6] == pytest.approx(0.0, abs=1e-15)
    assert np.abs(a[[0, 1, 2, 4, 5]]).max() < 1e-15


def test_gimbal_torque_turns_hub_back():
    u_g = -0.7
    J_g = 30.0 + DEV.IG3 + DEV.IW3
    I_Vg = DEV.IG3 + DEV.IW3
    a = accel(u_g, 0.0)
    assert a[5] == pytest.approx(-u_g / (J_g - I_Vg), rel=1e-14)
    assert a[6] == pytest.approx(u_g / I_Vg + u_g / (J_g - I_Vg), rel=1e-14)
    assert np.abs(a[[0, 1, 2, 3, 4, 7]]).max() < 1e-15


@pytest.mark.parametrize("mode", list(Mode) + [None], ids=lambda m: m.value if m else "mixed")
def test_vector_build_equals_baked_build(mode):
    """Both builds evaluate the same expressions: equal to round-off on random states and controls."""
    rng = np.random.default_rng(11)
    sc = random_spacecraft(rng, 3, mode, gravity=True)
    baked, vec = build_model(sc), build_model(sc, ParamMode.VECTOR)
    lay = baked.layout
    for x, u in random_states(rng, sc, lay, 20, rate=0.1):
        for name in ("mass_matrix", "accel", "xdot", "energy"):
            args = (x,) if name in ("mass_matrix", "energy") else (x, u)
            a = baked.call(name, *args)
            b = vec.call(name, *args)
            a = a if isinstance(a, (list, tuple)) else [a]
            b = b if isinstance(b, (list, tuple)) else [b]
            for p, q in zip(a, b):
                p, q = np.array(p), np.array(q)
                # constant folding reorders a few floating-point operations: allow a few ulps
                assert np.abs(p - q).max() <= 1e-12 * max(np.abs(q).max(), 1e-300), name
