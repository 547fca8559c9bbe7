"""Check 1: the balanced-limit reductions (seed eqs. 25-26=14, 27-28=15, 29-36=16, 37-38=17).

Passes on the seed spacecraft (1000 points, the issue's floor for randomised identities), and FAILS on
deliberately wrong models: a term flipped in the fully coupled model where it survives the limit, a
term dropped from the balanced model, a fully-coupled-only term flipped (caught by the seed-form
check), a seed term that does not vanish, and a "condition" that is not needed. Tolerances are those
of vscmg.verify.reductions: 1e-12 magnitude-relative for identities (round-off ~1e-16), 1e-9 for
"this must break".
"""

from __future__ import annotations

import numpy as np
import pytest

from vscmg.verify import reductions, seed_terms
from vscmg.verify.sampling import Sampler
from vscmg.verify.subjects import random_subject, seed_subject

from verify_support import by_check, drop, flip

FAST = random_subject(1)  # one device: the failure tests stay quick, still 1000 points


@pytest.fixture(scope="module")
def seed_results():
    return reductions.run(seed_subject())


def test_every_reduction_check_passes_on_the_seed_spacecraft(seed_results):
    failed = [(r.check, r.residual) for r in seed_results if not r.passed]
    assert not failed
    assert len(by_check(seed_results, "reduce/needs")) == len(seed_terms.ALL_CONDITIONS)


def test_each_group_is_exact_or_randomised_with_the_method_named(seed_results):
    # the production balanced model is the seed's lumped form (eqs. 14-17), the fully coupled one is
    # worked per device in the gimbal frame: their graphs differ, so the reduction is shown on 1000
    # random points (value + Jacobian)
    for g in ("translation", "rotation", "gimbal", "wheel"):
        (r,) = by_check(seed_results, f"reduce/{g}: FC limit = BALANCED")
        assert "1000" in r.method and "Jacobian" in r.method and r.residual < 1e-12


def test_report_names_the_vanishing_terms_and_why(seed_results):
    (terms,) = by_check(seed_results, "reduce/translation: terms")
    text = "\n".join(terms.detail)
    for name in ("u_r: m_G [gg~] r_GcG", "v_r: m_W d w3", "k_r: -m_W d Omega^2 w2"):
        assert name in text
    assert "structural zero" in text
    (g,) = by_check(seed_results, "reduce/gimbal: terms")
    text = "\n".join(g.detail)
    assert "gg^T [P] (k_r bracket)" in text and "gg^T [I_W] gs OmegaDot: J13 = U_d = 0 -> zero to round-off" in text


def test_fails_when_a_surviving_term_of_the_fully_coupled_model_is_wrong():
    res = reductions.run(FAST, options=flip("hdot.gyro:wheel[0]"))
    for g in ("rotation", "gimbal", "wheel"):
        (r,) = by_check(res, f"reduce/{g}: FC limit = BALANCED")
        assert not r.passed and r.residual > 1e-6
    (r,) = by_check(res, "seed-form/wheel")
    assert not r.passed


def test_fails_when_the_balanced_model_drops_a_term():
    res = reductions.run(FAST, bal_options=drop("hdot.Iprime:wheel[0]"))
    assert not by_check(res, "reduce/rotation: FC limit = BALANCED")[0].passed
    assert not by_check(res, "balanced/rotation: BALANCED model = seed eq. 15")[0].passed
    assert by_check(res, "seed-form/rotation")[0].passed  # the fully coupled model is fine


def test_fails_on_a_wrong_translation_row_although_it_was_exact():
    res = reductions.run(FAST, options=flip("acc.centripetal:gimbal[0]"))
    (r,) = by_check(res, "reduce/translation: FC limit = BALANCED")
    assert not r.passed and not r.method.startswith("exact")


def test_seed_form_catches_a_term_that_vanishes_in_the_limit():
    # the wheel's velocity-dependent acceleration (seed k_r) is zero when d = l = 0: the limit
    # cannot see it, the term-by-term comparison with the seed's eq. 25 can
    res = reductions.run(FAST, options=flip("acc.vel:wheel[0]"))
    assert by_check(res, "reduce/translation: FC limit = BALANCED")[0].passed
    assert not by_check(res, "seed-form/translation")[0].passed


def test_fails_when_a_seed_term_does_not_vanish():
    res = reductions.run(FAST, seed_mutate=lambda k, e: e + 1e-3 if k == "25:u_r: m_W l gt gammaDDot[0]" else e)
    assert not by_check(res, "reduce/translation: terms")[0].passed


def test_a_condition_that_is_not_needed_is_reported(monkeypatch):
    # a fake condition zeroing a parameter neither model reads (command conditioning)
    monkeypatch.setattr(reductions, "ALL_CONDITIONS", seed_terms.ALL_CONDITIONS + ("fake",))
    monkeypatch.setattr(reductions, "CONDITIONS", {**seed_terms.CONDITIONS, "fake": "u_s_max = 0 (fake)"})
    monkeypatch.setattr(reductions, "_COND_FIELDS", {**reductions._COND_FIELDS, "fake": ("u_s_max",)})
    res = reductions.run(FAST, jacobian=False)
    (r,) = by_check(res, "reduce/needs u_s_max = 0")
    assert not r.passed
    assert all(x.passed for x in by_check(res, "reduce/needs") if x is not r)


def test_theta_and_iw3_rows_fail_when_the_rotor_is_axisymmetric(monkeypatch):
    # with IW3 = IW2 in every sample the condition cannot be shown necessary: the rows must say so
    original = Sampler.params

    def axisymmetric(self, n):
        Q = original(self, n)
        for i in range(self.sc.n):
            Q[self.pmap.dev_index(i, "IW3")] = Q[self.pmap.dev_index(i, "IW2")]
        return Q

    monkeypatch.setattr(Sampler, "params", axisymmetric)
    res = reductions.run(FAST, jacobian=False)
    assert not by_check(res, "reduce/needs IW2 = IW3")[0].passed
    assert not by_check(res, "reduce/theta = 0")[0].passed


def test_limit_substitution_is_what_it_says():
    import casadi as cs
    from vscmg.model.params import Mode, n_params, param_names
    sh = seed_subject().spacecraft(Mode.JITTER_FULLY_COUPLED).shape
    p = cs.SX.sym("p", n_params(sh))
    pS = reductions.limit(sh, p, seed_terms.ALL_CONDITIONS)
    names = param_names(sh)
    for k, nm in enumerate(names):
        field = nm.split(".")[-1].split("[")[0]
        if field in ("U_s", "U_d", "l", "L", "rGcG_G", "IG12", "IG13", "IG23"):
            assert pS[k].is_zero(), nm
        elif field == "IW3":
            assert cs.is_equal(pS[k], p[names.index(nm.replace("IW3", "IW2"))])
        else:
            assert cs.is_equal(pS[k], p[k])
    assert np.isfinite(reductions.TOL)
