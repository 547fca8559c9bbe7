"""The MRP switch (the model's ``mrp_switch`` Function; ``rk4_step`` takes it after a step that ends
beyond the unit sphere; the FMU's state event calls its generated C).

The shadow set of sigma is -sigma / |sigma|^2: the same attitude (Schaub and Junkins, Analytical
Mechanics of Space Systems, sec. 3.7: the MRP sets of beta and -beta), checked here against the DCM
of an MRP set written out in the test, [BN] = I + (8 s~^2 - 4 (1 - |s|^2) s~) / (1 + |s|^2)^2, and with
norm 1 / |sigma|. Tolerance 1e-14: a few roundings of entries of order one.
"""

from __future__ import annotations

import numpy as np
import pytest

from vscmg.model.build import build_model
from vscmg.model.library import seed_spacecraft
from vscmg.model.params import ParamMode

TOL = 1e-14


def _dcm(s) -> np.ndarray:
    s = np.asarray(s, dtype=float)
    t = np.array([[0.0, -s[2], s[1]], [s[2], 0.0, -s[0]], [-s[1], s[0], 0.0]])
    q = float(s @ s)
    return np.eye(3) + (8 * t @ t - 4 * (1 - q) * t) / (1 + q) ** 2


def _is_shadow_set(sigma, shadow) -> bool:
    sigma, shadow = np.asarray(sigma, dtype=float), np.asarray(shadow, dtype=float)
    same_attitude = np.allclose(_dcm(shadow), _dcm(sigma), rtol=0, atol=TOL)
    inverse_norm = abs(np.linalg.norm(shadow) * np.linalg.norm(sigma) - 1) <= TOL
    return bool(same_attitude and inverse_norm and shadow @ sigma < 0)


@pytest.fixture(scope="module", params=list(ParamMode), ids=lambda m: m.value)
def model(request):
    return build_model(seed_spacecraft(), request.param)


def test_the_switch_gives_the_same_attitude_on_the_other_set(model):
    rng = np.random.default_rng(7)
    for _ in range(50):
        d = rng.normal(size=3)
        sigma = d / np.linalg.norm(d) * rng.uniform(0.5, 2.0)
        shadow = np.array(model.call("mrp_switch", sigma)).ravel()
        assert _is_shadow_set(sigma, shadow)


@pytest.mark.parametrize("wrong", [lambda s: s / (s @ s), lambda s: -s / np.linalg.norm(s), lambda s: -s])
def test_the_check_rejects_a_wrong_map(wrong):
    sigma = np.array([0.6, -0.5, 0.7])
    assert not _is_shadow_set(sigma, wrong(sigma))


def test_the_step_switches_by_the_same_map(model):
    """From |sigma| just below 1 turning outward, one step ends on the shadow set of where the classical
    RK4 sum (written out here on the model's xdot, the command conditioned once) would end, and that is
    mrp_switch's value for it. Tolerance 1e-14 on sigma (entries below one; the test's own sum rounds
    in another order)."""
    lay = model.layout
    x = np.zeros(lay.nx)
    x[lay.sigma_BN] = [0.57, 0.57, 0.57]
    x[lay.omega_BN_B] = [0.3, 0.3, 0.3]
    u, dt = np.zeros(lay.nu), 0.1
    ua = np.array(model.call("condition", x, u)).ravel()

    def f(y):
        return np.array(model.call("xdot", y, ua)).ravel()

    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    reached = (x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4))[lay.sigma_BN]
    assert np.linalg.norm(reached) > 1
    x_next = np.array(model.call("rk4_step", x, u, dt)).ravel()
    switched = np.array(model.call("mrp_switch", reached)).ravel()
    assert _is_shadow_set(reached, x_next[lay.sigma_BN])
    np.testing.assert_allclose(x_next[lay.sigma_BN], switched, rtol=0, atol=TOL)
