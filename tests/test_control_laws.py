"""Each FSW law against values worked out by hand (docs/control.md has the equations).

Tolerance 1e-12 (relative to the values' scale): the laws are a few dozen operations on O(1) numbers.
The single-device cases use gsHat0 = b1, gtHat0 = b2, ggHat = b3; the singular case is the pyramid of
examples/control/pyramid_slew60.toml with every gimbal at pi/2, where every D1 column lies in the b1-b2
plane (delta = 0) and only the wheel mode can give a torque about b3.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as cs
import numpy as np
import pytest

from vscmg.control import gimbal_rate_servo, guidance, mrp_feedback, sub_mrp, velocity_steering
from vscmg.model.library import seed_device
from vscmg.model.params import Hub, Spacecraft
from vscmg.model.scenario import load_scenario

from control_cases import case_path

TOL = 1e-12
Z3 = np.zeros(3)


def num(v):
    return np.array(v, dtype=float).ravel()


def mrp_x(deg):
    return [math.tan(math.radians(deg) / 4), 0.0, 0.0]


# ------------------------------------------------------------------------------------------ guidance
@pytest.mark.parametrize("bn, rn, br", [(90, 30, 60), (30, 90, -60), (170, -100, -90), (0, 60, -60)])
def test_sigma_BR_is_the_relative_rotation_on_the_short_set(bn, rn, br):
    """About one axis the angles subtract; 270 deg comes back as -90 deg (|sigma| <= 1)."""
    out = num(cs.evalf(sub_mrp(cs.SX(mrp_x(bn)), cs.SX(mrp_x(rn)))))
    assert np.allclose(out, mrp_x(br), rtol=0, atol=TOL)


def test_guidance_rotates_the_reference_rate_into_B():
    """B turned 90 deg about b1 from N: [BN] n3 = b2, so omega_RN_N = n3 is omega_RN_B = b2."""
    g = guidance()
    sigma_BR, omega_BR_B, omega_RN_B, domega_RN_B = (num(v) for v in g(mrp_x(90), [0.1, 0.2, 0.3], Z3,
                                                                     [0, 0, 1.0], [0, 0, 2.0]))
    assert np.allclose(sigma_BR, mrp_x(90), atol=TOL)
    assert np.allclose(omega_RN_B, [0, 1, 0], atol=TOL)
    assert np.allclose(omega_BR_B, [0.1, -0.8, 0.3], atol=TOL)
    assert np.allclose(domega_RN_B, [0, 2, 0], atol=TOL)


# ------------------------------------------------------------------------------------------ mrpFeedback
I_DIAG = np.diag([1.0, 2.0, 3.0])


def feedback(sigma, omega, z=Z3, dt=0.0, K=2.0, P=3.0, Ki=-1.0, lim=0.0, law=0, known=Z3, h_rw=Z3, integral=False):
    out = mrp_feedback()(sigma, omega, Z3, Z3, I_DIAG, z, dt, K, P, Ki, lim, law, known, h_rw)
    return (num(out[0]), num(out[1])) + ((num(out[2]),) if integral else ())


def test_proportional_derivative_law_for_a_fixed_target():
    """Ki <= 0, omega_RN = 0, law 0: torqueRequestBody = -(K sigma_BR + P omega_BN) exactly."""
    L, z = feedback([0.1, -0.2, 0.05], [1.0, 1.0, 0.0])
    assert np.allclose(L, [-(0.2 + 3), -(-0.4 + 3), -0.1], atol=TOL)
    assert np.all(z == 0)


def test_law_type_1_adds_the_gyroscopic_term():
    """law 1: -omega x [I] omega more: omega = (1, 1, 0): omega x [I] omega = (0, 0, 1), so +(0, 0, 1)."""
    L0, _ = feedback([0.1, -0.2, 0.05], [1.0, 1.0, 0.0])
    L1, _ = feedback([0.1, -0.2, 0.05], [1.0, 1.0, 0.0], law=1)
    assert np.allclose(L1 - L0, [0, 0, 1.0], atol=TOL)


@pytest.mark.parametrize("lim, z_expected", [(1.0, 0.02), (0.01, 0.01)])
def test_integral_accumulates_K_dt_sigma_and_is_clipped(lim, z_expected):
    """z += K dt sigma = 2 * 0.1 * 0.1 = 0.02 (clipped to the limit); at rest the torque is
    -(K sigma + P Ki z) = -(0.2 + 1.5 z)."""
    L, z = feedback([0.1, 0, 0], Z3, dt=0.1, Ki=0.5, lim=lim)
    assert np.allclose(z, [z_expected, 0, 0], atol=TOL)
    assert np.allclose(L, [-(0.2 + 3 * 0.5 * z_expected), 0, 0], atol=TOL)


def test_integral_rate_term_and_zero_dt():
    """With dt = 0 (Basilisk's first two calls) z stays; z_used = z + [I] omega_BR enters as P Ki z_used
    and through -(Ki z_used) x [I] omega (law 0)."""
    z0 = np.array([0.01, 0.0, 0.0])
    w = np.array([0.0, 0.5, 0.0])
    L, z = feedback(Z3, w, z=z0, dt=0.0, Ki=0.5, lim=1.0)
    assert np.allclose(z, z0, atol=TOL)
    zu = z0 + I_DIAG @ w
    Lr = 3 * w + 3 * 0.5 * zu - np.cross(0.5 * zu, I_DIAG @ w)
    assert np.allclose(L, -Lr, atol=TOL)


def test_known_torque_is_cancelled_and_the_integral_feedback_reported():
    """The known torque L enters as Lr += L: the request changes by exactly -L; the integral feedback
    is -P Ki z_u (z_u = z + [I] omega_BR = (0.01, 1, 0) here), and zero with the integral off."""
    known = np.array([1.0, -2.0, 0.5])
    w = np.array([0.0, 0.5, 0.0])
    z0 = np.array([0.01, 0.0, 0.0])
    L0, _, int0 = feedback(Z3, w, z=z0, Ki=0.5, lim=1.0, integral=True)
    L1, _, int1 = feedback(Z3, w, z=z0, Ki=0.5, lim=1.0, known=known, integral=True)
    assert np.allclose(L1 - L0, -known, atol=TOL)
    assert np.allclose(int0, -3 * 0.5 * np.array([0.01, 1.0, 0.0]), atol=TOL) and np.array_equal(int0, int1)
    _, _, off = feedback(Z3, w, z=z0, known=known, integral=True)
    assert np.all(off == 0)


def test_wheel_momentum_enters_the_gyroscopic_term():
    """h_RW adds to [I] w in -v x ([I] w + h_RW): law 1, omega = (1, 1, 0), h_RW = (0, 0, 2):
    -(1, 1, 0) x (0, 0, 2) = (-2, 2, 0) in Lr, so (2, -2, 0) in the request."""
    L0, _ = feedback([0.1, -0.2, 0.05], [1.0, 1.0, 0.0], law=1)
    L1, _ = feedback([0.1, -0.2, 0.05], [1.0, 1.0, 0.0], law=1, h_rw=[0.0, 0.0, 2.0])
    assert np.allclose(L1 - L0, [2.0, -2.0, 0.0], atol=TOL)


# ------------------------------------------------------------------------------------------ one device
def single_device_spacecraft(Omega=300.0):
    dev = seed_device(0, gsHat0_B=(1.0, 0.0, 0.0), gtHat0_B=(0.0, 1.0, 0.0), ggHat_B=(0.0, 0.0, 1.0), Omega=Omega,
                      gamma=0.0, gammaDot=0.0)
    hub = Hub(100.0, (0.0, 0.0, 0.0), ((10.0, 0, 0), (0, 10.0, 0), (0, 0, 10.0)), (0.0, 0, 0), (0.0, 0, 0),
              (0.0, 0, 0), (0.0, 0, 0))
    return Spacecraft(hub, (dev,))


def test_single_device_steering_at_rest():
    """omega = 0, gamma = 0: Q = [Iws b1 | Iws Omega b2]; the wheel gives b1 torque, the gimbal b2:
    OmegaDot = -L1 / Iws, gammaDot = -L2 / (Iws Omega); L3 cannot be made (ignored); delta = 0 (rank 1)."""
    sc = single_device_spacecraft()
    dev = sc.vscmgs[0]
    L = np.array([0.3, -0.2, 0.7])
    Od, gd, delta, W_s = (num(v) for v in velocity_steering(sc)(Z3, Z3, L, [0.0], [dev.Omega], 1.0, 2.0, [5.0], [1.0]))
    assert Od[0] == pytest.approx(-L[0] / dev.IW1, rel=TOL)
    assert gd[0] == pytest.approx(-L[1] / (dev.IW1 * dev.Omega), rel=TOL)
    assert abs(delta[0]) < 1e-20
    assert W_s[0] == pytest.approx(5.0, rel=TOL)


def test_single_device_servo():
    """gs = b1, gt = b2 and omega = (a, b, 0): omega_s = a, omega_t = b;
    u_s = Iws (OmegaDot_ref + gammaDot b); u_g = Jg (-K (gammaDot - gammaDot_ref)) - (Js - Jt) a b - Iws Omega b."""
    sc = single_device_spacecraft()
    d = sc.vscmgs[0]
    a, b, gdot, gref, Oref, Om, K = 0.02, -0.03, 0.1, 0.25, 1.5, 300.0, 4.0
    ug, us = (num(v) for v in gimbal_rate_servo(sc)([gref], [Oref], [a, b, 0.0], [0.0], [gdot], [Om], K))
    Js, Jt, Jg = d.IG1 + d.IW1, d.IG2 + d.IW2, d.IG3 + d.IW3
    assert us[0] == pytest.approx(d.IW1 * (Oref + gdot * b), rel=TOL)
    assert ug[0] == pytest.approx(Jg * (-K * (gdot - gref)) - (Js - Jt) * a * b - d.IW1 * Om * b, rel=TOL)


def test_gimbal_angle_turns_the_frame():
    """gamma = pi/2: gs = b2, gt = -b1; the wheel now gives b2 torque: OmegaDot = -L2 / Iws."""
    sc = single_device_spacecraft()
    d = sc.vscmgs[0]
    L = np.array([0.3, -0.2, 0.0])
    Od, gd, _, _ = (num(v) for v in velocity_steering(sc)(Z3, Z3, L, [math.pi / 2], [d.Omega], 1.0, 0.0, [5.0], [1.0]))
    assert Od[0] == pytest.approx(-L[1] / d.IW1, rel=TOL)
    assert gd[0] == pytest.approx(L[0] / (d.IW1 * d.Omega), rel=TOL)


# ------------------------------------------------------------------------------------------ the pyramid
@pytest.fixture(scope="module")
def pyramid():
    return load_scenario(case_path("pyramid_slew60")).spacecraft


def test_pyramid_delta_at_zero_gimbal_angles(pyramid):
    """gamma = 0, omega = 0: D1_i = Iws Omega gt0_i, sum gt0 gt0^T = diag(2/3, 2/3, 8/3), so
    delta = (Iws Omega / h_bar)^6 32/27 = (Iws / Js)^6 32/27 with h_bar = Js Omega (Basilisk)."""
    d = pyramid.vscmgs[0]
    Js, Om = d.IG1 + d.IW1, d.Omega
    f = velocity_steering(pyramid)
    for h_bar, expected in ((Js * Om, (d.IW1 / Js) ** 6 * 32 / 27), (d.IW1 * Om, 32 / 27)):
        _, _, delta, _ = f(Z3, Z3, Z3, np.zeros(4), np.full(4, Om), h_bar ** 2, 10.0, np.full(4, 200.0), np.ones(4))
        assert float(delta) == pytest.approx(expected, rel=1e-12)


def test_singular_pyramid_the_wheel_mode_takes_over(pyramid):
    """All gimbals at pi/2: every D column lies in the b1-b2 plane (delta = 0, so W_s = W0_s), and a
    torque request about b3 goes to the wheels alone: Q W Q^T = diag(., ., 8/3 W_s Iws^2), so each wheel's
    OmegaDot = -sqrt(2/3) L3 / (8/3 Iws) and every gimbal rate is 0. With W0_s = 0 the solve is singular."""
    d = pyramid.vscmgs[0]
    Om = d.Omega
    f = velocity_steering(pyramid)
    L = np.array([0.0, 0.0, 0.5])
    args = (Z3, Z3, L, np.full(4, math.pi / 2), np.full(4, Om), (d.IG1 + d.IW1) ** 2 * Om ** 2, 10.0)
    Od, gd, delta, W_s = (num(v) for v in f(*args, np.full(4, 200.0), np.ones(4)))
    assert abs(delta[0]) < 1e-15
    assert np.allclose(W_s, 200.0, rtol=1e-12)
    assert np.allclose(Od, -math.sqrt(2 / 3) * L[2] / (8 / 3 * d.IW1), rtol=1e-9)
    assert np.abs(gd).max() < 1e-9 * np.abs(Od).max()
    Od0, gd0, _, _ = (num(v) for v in f(*args, np.zeros(4), np.ones(4)))
    assert not (np.all(np.isfinite(gd0)) and np.abs(gd0).max() < 1e6), "without the wheel mode the solve is singular"


def test_steering_reproduces_the_requested_torque(pyramid):
    """Away from singularity Q eta_dot = -torqueRequestBody (the devices' momentum rate is minus the torque
    on the body), for any weights."""
    sc = dataclasses.replace(pyramid)
    rng = np.random.default_rng(3)
    f = velocity_steering(sc)
    gamma, w, wRN, L = rng.uniform(-1, 1, 4), rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.01, 0.01, 3), rng.normal(size=3)
    Om = np.full(4, sc.vscmgs[0].Omega)
    Od, gd, _, _ = (num(v) for v in f(w, wRN, L, gamma, Om, 100.0 ** 2, 1.0, rng.uniform(1, 5, 4), rng.uniform(1, 5, 4)))
    # Q eta_dot, with Q built here from the equations of docs/control.md
    total = np.zeros(3)
    for i, dev in enumerate(sc.vscmgs):
        gs0, gt0 = np.array(dev.gsHat0_B), np.array(dev.gtHat0_B)
        gs = math.cos(gamma[i]) * gs0 + math.sin(gamma[i]) * gt0
        gt = -math.sin(gamma[i]) * gs0 + math.cos(gamma[i]) * gt0
        Js, Jt, Jg, Iws = dev.IG1 + dev.IW1, dev.IG2 + dev.IW2, dev.IG3 + dev.IW3, dev.IW1
        ws, wt = gs @ w, gt @ w
        D1 = (Iws * Om[i] + Js / 2 * ws) * gt + Js / 2 * wt * gs
        D = D1 - Jt / 2 * (wt * gs + ws * gt) + Jg * (wt * gs - ws * gt) + (Js - Jt) / 2 * ((gt @ wRN) * gs + (gs @ wRN) * gt)
        total += Iws * gs * Od[i] + D * gd[i]
    assert np.allclose(total, -L, atol=1e-12)
