"""The model's test-only mutate hook: off by default, an identity mutation changes nothing, names exist.

The verification's failure tests inject wrong models through ModelOptions.mutate, in the per-body form
(ModelOptions.form); this file makes sure the hook only changes terms (an identity hook gives the very
same Functions in the production form, the same numbers in the per-body form) and that the names the
tests use exist.
"""

from __future__ import annotations

import casadi as cs

from vscmg.model.build import ModelForm, ModelOptions, build_model, symbolic_expressions
from vscmg.model.layout import Layout
from vscmg.model.library import seed_spacecraft
from vscmg.model.params import Mode, ParamMode, n_params


def test_identity_mutation_gives_the_same_model():
    """The hook does not choose the form: an identity hook on the production form gives the very same
    Functions; in the per-body form (every term reachable) the production model's numbers to
    round-off (1e-13 of the largest entry)."""
    import numpy as np

    from states import random_states

    rng = np.random.default_rng(1)
    identity = lambda n, e: e  # noqa: E731
    for mode in Mode:
        sc = seed_spacecraft(mode, gravity=True)
        plain = build_model(sc, ParamMode.VECTOR)
        same = build_model(sc, ParamMode.VECTOR, ModelOptions(mutate=identity))
        assert same.hash == plain.hash, mode
        hooked = build_model(sc, ParamMode.VECTOR, ModelOptions(form=ModelForm.PER_BODY, mutate=identity))
        lay = plain.layout
        for x, u in random_states(rng, sc, lay, 10):
            for name, args in (("mass_matrix", (x,)), ("rhs", (x, u))):
                p, q = np.array(plain.call(name, *args)), np.array(hooked.call(name, *args))
                assert np.abs(p - q).max() <= 1e-13 * np.abs(q).max(), (mode, name)


def test_hook_sees_the_named_terms():
    seen = set()

    def record(name, e):
        seen.add(name)
        return e

    modes = (Mode.BALANCED, Mode.JITTER_SIMPLE, Mode.JITTER_FULLY_COUPLED)
    sc = seed_spacecraft(modes, gravity=True)
    lay = Layout(sc.shape)
    symbolic_expressions(sc.shape, cs.SX.sym("x", lay.nx), cs.SX.sym("u", lay.nu),
                         cs.SX.sym("p", n_params(sc.shape)), ModelOptions(form=ModelForm.PER_BODY, mutate=record))
    expected = {"M", "f", "trans", "rot", "gim[0]", "whl[2]", "hdot.gyro:wheel[0]", "acc.euler:hub",
                "acc.vel:wheel[2]", "hdot.Iprime:gimbal[1]", "jitter.force[1]", "jitter.moment[1]",
                "jitter.torque[1]", "gravity.gimbal[2]", "gravity.wheel[2]", "bs.d_g[0]", "bs.den[2]"}
    assert expected <= seen, expected - seen
