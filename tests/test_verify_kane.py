"""Check 5: an independent derivation (Kane's method, CasADi doing the calculus) against the model.

Same accelerations for every mode, with and without gravity, to 1e-10 in the energy norm (two
backward-stable solves, cond ~ 3e4: they agree to ~1e-11). Gravity: the reference's convention (field
at C on every body, no gimbal torque from the wheel's weight) matches the default model; a uniform
field with the wheel's weight everywhere matches ModelOptions(gimbal_gravity_of_wheel=True); the two
differ by far more than round-off. A wrong model term must fail.
"""

from __future__ import annotations

import ast
from pathlib import Path

import vscmg.verify.kane as kane_module
from vscmg.verify import checks
from vscmg.verify.subjects import random_subject, seed_subject

from verify_support import by_check, flip, scale


def test_kane_matches_the_model_in_every_mode_with_and_without_gravity():
    res = checks.kane_check(seed_subject(), npts=1000)
    assert all(r.passed for r in res), [(r.check, r.residual) for r in res if not r.passed]
    labels = {r.check.split(":")[0] for r in res}
    for mode in ("balanced", "jitter_simple", "jitter_fully_coupled", "mixed"):
        assert f"kane/{mode}" in labels and f"kane/{mode}+gravity" in labels
    (conv,) = by_check(res, "kane/jitter_fully_coupled+gravity: reference != uniform")
    assert conv.residual > 1e-4 and "N m" in conv.detail[0]


def test_kane_on_a_random_spacecraft():
    res = checks.kane_check(random_subject(2), npts=300, gravity_convention=False)
    assert all(r.passed for r in res), [(r.check, r.residual) for r in res if not r.passed]


def test_kane_check_fails_on_a_wrong_model():
    res = checks.kane_check(random_subject(1), npts=200, options=scale("hdot.inertia:gimbal[0]", 1.001),
                            gravity_convention=False)
    assert not any(r.passed for r in res)


def test_kane_gravity_check_fails_on_a_wrong_gravity_torque():
    res = checks.kane_check(random_subject(1), npts=200, options=flip("gravity.gimbal[0]"))
    assert not by_check(res, "kane/jitter_fully_coupled+gravity: accelerations")[0].passed
    assert by_check(res, "kane/jitter_fully_coupled: accelerations")[0].passed  # no gravity: fine


def test_kane_is_independent_of_the_model_equations():
    tree = ast.parse(Path(kane_module.__file__).read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    model = {m for m in imported if m and m.startswith("vscmg.model")}
    assert model <= {"vscmg.model.layout", "vscmg.model.linalg", "vscmg.model.params", "vscmg.model.pview"}
    frames = Path(kane_module.__file__).with_name("frames.py").read_text()
    assert "vscmg.model.bodies" not in frames and "vscmg.model.eom" not in frames


def test_convention_rows_fail_when_the_model_does_not_follow_the_reference():
    # a model with the wheel's weight on its gimbal: the reference-convention row and the
    # "reference != uniform" finding must both fail (the rotor row is unaffected)
    from vscmg.model.build import ModelOptions
    res = checks.kane_check(random_subject(1), npts=200, options=ModelOptions(gimbal_gravity_of_wheel=True))
    assert not by_check(res, "kane/jitter_fully_coupled+gravity: accelerations")[0].passed
    assert not by_check(res, "kane/jitter_fully_coupled+gravity: reference != uniform")[0].passed


def test_rotor_and_tidal_rows_can_fail(monkeypatch):
    from vscmg.verify.sampling import Sampler
    original_params, original_states = Sampler.params, Sampler.states

    def axisymmetric(self, n):  # IW3 = IW2 everywhere: the rotor row cannot show anything
        Q = original_params(self, n)
        for i in range(self.sc.n):
            Q[self.pmap.dev_index(i, "IW3")] = Q[self.pmap.dev_index(i, "IW2")]
        return Q

    def close_in(self, n, extra_theta=0):  # 10 m from the attracting centre: tidal terms are huge
        X = original_states(self, n, extra_theta)
        if self.sc.shape.gravity:
            X[0:3] *= 10.0 / 7e6
        return X

    monkeypatch.setattr(Sampler, "params", axisymmetric)
    monkeypatch.setattr(Sampler, "states", close_in)
    res = checks.kane_check(random_subject(1), npts=100)
    assert not by_check(res, "kane/balanced, IW2 != IW3")[0].passed
    assert not by_check(res, "kane/balanced+gravity: per-body field ~ uniform")[0].passed
