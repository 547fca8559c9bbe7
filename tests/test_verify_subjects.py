"""The default models of `vscmg verify` and the random points the checks are evaluated on."""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest

from vscmg.model.params import Mode, pack
from vscmg.model.scenario import load_scenario
from vscmg.verify.sampling import ParamMap, Sampler
from vscmg.verify.subjects import default_subjects, random_subject, seed_subject

from conftest import scenario_path

DEVICE_NUMBERS = ("rGB_B", "gsHat0_B", "gtHat0_B", "ggHat_B", "rGcG_G", "IW1", "IW2", "IW3", "IG1", "IG2",
                  "IG3", "U_s", "U_d", "l", "L", "massW", "massG")


def test_seed_subject_is_the_seed_spacecraft_of_the_fully_coupled_gravity_scenario():
    ref = load_scenario(scenario_path("jitter_fully_coupled_gravity")).spacecraft
    for mode in Mode:
        sc = seed_subject().spacecraft(mode)
        assert sc.mu == ref.mu and sc.hub.mHub == ref.hub.mHub
        np.testing.assert_array_equal(sc.hub.IHubPntBc_B, ref.hub.IHubPntBc_B)
        for a, b in zip(sc.vscmgs, ref.vscmgs):
            assert a.mode is mode
            for f in DEVICE_NUMBERS:
                np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=1e-15, atol=1e-16, err_msg=f)


def test_random_subject_is_fixed_and_the_same_in_every_mode():
    a = random_subject(4).spacecraft(Mode.BALANCED)
    b = random_subject(4).spacecraft(Mode.JITTER_FULLY_COUPLED)
    for u, v in zip(a.vscmgs, b.vscmgs):
        for f in DEVICE_NUMBERS:
            assert getattr(u, f) == getattr(v, f)
        G = np.column_stack([u.gsHat0_B, u.gtHat0_B, u.ggHat_B])
        np.testing.assert_allclose(G.T @ G, np.eye(3), atol=1e-14)
        assert np.linalg.det(G) > 0
    assert [s.name for s in default_subjects(6)] == ["seed3", "random6"]
    with pytest.raises(ValueError):
        random_subject(0)


@pytest.mark.parametrize("mode", list(Mode))
def test_param_map_gives_the_spacecraft_at_its_nominal_point(mode):
    sc = seed_subject().spacecraft(mode)
    pm = ParamMap(sc)
    q = cs.SX.sym("q", pm.nq)
    p = cs.Function("p", [q], [pm.p_of_q(q)])(pm.nominal())
    np.testing.assert_allclose(np.asarray(p).ravel(), pack(sc), rtol=0, atol=1e-15)


def test_sampled_parameters_are_physical():
    sc = random_subject(3).spacecraft((Mode.BALANCED, Mode.JITTER_SIMPLE, Mode.JITTER_FULLY_COUPLED))
    S = Sampler(sc, 7)
    Q = S.params(200)
    pm = S.pmap
    q = cs.SX.sym("q", pm.nq)
    P = np.asarray(cs.Function("p", [q], [pm.p_of_q(q)]).map(200)(Q))
    from vscmg.model.params import param_names
    names = param_names(sc.shape)
    col = lambda nm: P[names.index(nm)]  # noqa: E731
    for i, v in enumerate(sc.vscmgs):
        G = np.stack([np.stack([col(f"vscmg[{i}].{f}[{c}]") for c in range(3)]) for f in
                      ("gsHat0_B", "gtHat0_B", "ggHat_B")], axis=1)  # (3 comps, 3 axes, pts)
        for k in range(200):
            g = G[:, :, k]
            np.testing.assert_allclose(g.T @ g, np.eye(3), atol=1e-13)
            assert np.linalg.det(g) > 0
            IG = np.array([[col(f"vscmg[{i}].IG1")[k], col(f"vscmg[{i}].IG12")[k], col(f"vscmg[{i}].IG13")[k]],
                           [col(f"vscmg[{i}].IG12")[k], col(f"vscmg[{i}].IG2")[k], col(f"vscmg[{i}].IG23")[k]],
                           [col(f"vscmg[{i}].IG13")[k], col(f"vscmg[{i}].IG23")[k], col(f"vscmg[{i}].IG3")[k]]])
            assert np.linalg.eigvalsh(IG).min() > 0
        iw2, iw3 = col(f"vscmg[{i}].IW2"), col(f"vscmg[{i}].IW3")
        if v.mode is Mode.JITTER_FULLY_COUPLED:
            assert np.all(iw2[1:] != iw3[1:])  # point 0 is the spacecraft itself (axisymmetric)
            assert np.all(col(f"vscmg[{i}].U_d") ** 2 < col(f"vscmg[{i}].IW1") * iw3)
        else:
            np.testing.assert_array_equal(iw2, iw3)  # the axisymmetric rotor of these modes
        assert np.all(col(f"vscmg[{i}].massW") > 0) and np.all(col(f"vscmg[{i}].massG") > 0)
    X = S.states(200)
    assert np.all(np.linalg.norm(X[S.layout.sigma_BN], axis=0) <= 1)
