"""The identity machinery of vscmg.verify: structural equality, magnitudes, randomised comparisons.

Tolerance: 1e-12 magnitude-relative (the issue's bound); correct identities come out at ~1e-16,
one wrong term of relative size 1e-8 must stand out by orders of magnitude.
"""

from __future__ import annotations

import casadi as cs
import numpy as np

from vscmg.verify import identity

x, y = cs.SX.sym("x"), cs.SX.sym("y")
RNG = np.random.default_rng(0)
VALS = [RNG.normal(size=(1, 1000)), RNG.normal(size=(1, 1000))]


def test_structural_equality_and_zero():
    assert identity.structurally_equal(cs.sin(x) * y + 1, cs.sin(x) * y + 1)
    assert not identity.structurally_equal(cs.sin(x) * y, y * cs.sin(x) + 0 * x + 1)
    assert identity.is_structural_zero(cs.substitute(x * y + 3 * x, x, cs.SX(0)))
    assert not identity.is_structural_zero((x + 1) ** 2 - (x ** 2 + 2 * x + 1))  # true, but not structural


def test_magnitude_is_the_running_error_scale():
    e = (x + y) * (x - y) - x * x + y * y  # value 0; round-off scales with (|x|+|y|)^2 + x^2 + y^2
    m, = identity.magnitude([e], [x, y])
    val = float(cs.Function("m", [x, y], [m])(3.0, -1e4))
    assert abs(val - ((3 + 1e4) ** 2 + 9 + 1e8)) < 1e-12 * 2e8


def test_randomised_identity_passes_a_true_identity_and_fails_a_wrong_term():
    A = cs.sin(x) ** 2 * y + cs.cos(x) ** 2 * y
    ok = identity.randomised(A, y, [x, y], VALS)
    assert ok.residual < 1e-15 and ok.jacobian < 1e-15
    wrong = identity.randomised(A + 1e-8 * x * y, y, [x, y], VALS)
    assert wrong.residual > 1e-10 and wrong.jacobian > 1e-10


def test_jacobian_catches_what_the_value_misses():
    # equal on the points y = 0, different nearby: only the Jacobian sees it
    vals = [VALS[0], np.zeros((1, 1000))]
    st = identity.randomised(x * y, 0 * x, [x, y], vals)
    assert st.residual == 0 and st.jacobian > 0.1


def test_compare_many_reports_per_row():
    out = identity.compare_many({"A": cs.vertcat(x * y, x), "B": cs.vertcat(y * x, x + 1e-6)},
                                [("ab", "A", "B")], [x, y], VALS)
    rel, jrel = out["ab"]
    assert rel[0] < 1e-15 and rel[1] > 1e-9 and max(jrel) < 1e-15
