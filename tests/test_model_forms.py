"""The production equations (seed form: lumped point masses, explicit eqs. 15-17 for balanced devices)
against the per-body Newton-Euler form that the verification hooks reach.

They are the same equations for an axisymmetric rotor (IW2 = IW3). For IW2 != IW3 the seed's eq. 17
drops the wheel's own gyroscopic moment w_t (w_g + gammaDot) (IW3 - IW2) about gsHat; Basilisk does the
same (tests/test_oracle.py, non-axisymmetric case), so the production model follows the seed there and
the two forms differ by exactly that term.
"""

from __future__ import annotations

import numpy as np
import pytest

from vscmg.model.build import ModelForm, ModelOptions, build_model
from vscmg.model.library import random_spacecraft
from vscmg.model.params import Mode

from states import random_states

IDENTITY = ModelOptions(form=ModelForm.PER_BODY)
TOL = 1e-13  # both forms add the same terms in a different order: round-off of the largest term


def _rel(p, q):
    p, q = np.asarray(p, float), np.asarray(q, float)
    return np.abs(p - q).max() / max(np.abs(q).max(), 1e-300)


@pytest.mark.parametrize("mode", [None, *Mode], ids=lambda m: m.value if m else "mixed")
def test_seed_form_equals_per_body_form(mode):
    rng = np.random.default_rng(5)
    sc = random_spacecraft(rng, 4, mode, gravity=True)
    prod, ref = build_model(sc), build_model(sc, options=IDENTITY)
    for x, u in random_states(rng, sc, prod.layout, 30):
        assert _rel(prod.call("mass_matrix", x), ref.call("mass_matrix", x)) < TOL
        assert _rel(prod.call("rhs", x, u), ref.call("rhs", x, u)) < TOL


def test_non_axisymmetric_rotor_follows_seed_eq_17():
    rng = np.random.default_rng(6)
    sc = random_spacecraft(rng, 2, Mode.BALANCED).with_devices(IW2=0.05, IW3=0.12)
    prod, ref = build_model(sc), build_model(sc, options=IDENTITY)
    lay = prod.layout
    for x, u in random_states(rng, sc, lay, 10):
        fp, fr = np.array(prod.call("rhs", x, u)).ravel(), np.array(ref.call("rhs", x, u)).ravel()
        w = x[lay.omega_BN_B]
        for i, v in enumerate(sc.vscmgs):
            g = x[lay.gamma][i]
            gt = -np.sin(g) * np.array(v.gsHat0_B) + np.cos(g) * np.array(v.gtHat0_B)
            gg = np.array(v.ggHat_B)
            dropped = (gt @ w) * (gg @ w + x[lay.gammaDot][i]) * (v.IW3 - v.IW2)
            k = 6 + sc.n + i  # wheel row
            assert fr[k] - fp[k] == pytest.approx(-dropped, rel=1e-9, abs=1e-15)
