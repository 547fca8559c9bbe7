"""Check 3: M is symmetric and positive definite in the form the model uses.

Rows: the translational row is the force balance (seed eq. 25 times m_sc, not divided by m_sc as
eq. 19), so M = [[m I, -m c~, U_r, V_r], [m c~, I_sc, U_w, V_w], ...] is symmetric. Symmetry is an
identity: 1e-12 magnitude-relative. Positive definiteness: the smallest eigenvalue of the diagonally
scaled M is > 0 and Cholesky succeeds at every random state.
"""

from __future__ import annotations

from vscmg.verify import checks
from vscmg.verify.subjects import random_subject, seed_subject

from verify_support import by_check, flip, negate_entry


def test_mass_matrix_is_symmetric_positive_definite():
    for subject in (seed_subject(), random_subject(4)):
        res = checks.mass_matrix(subject)
        assert all(r.passed for r in res), [(r.check, r.residual) for r in res if not r.passed]
        for r in by_check(res, "massmatrix/"):
            if "symmetric" in r.check:
                assert r.residual < 1e-14
            else:
                assert r.residual > 0.01  # well away from singular after diagonal scaling
        assert "not divided by m_sc" in by_check(res, "massmatrix/balanced: M symmetric")[0].detail[0]


def test_fails_when_the_mass_matrix_is_not_symmetric():
    # Euler term of the hub's acceleration flipped: the translation row's omegaDot block becomes
    # +m [c~] while the rotation row's rDDot block stays m [c~]
    res = checks.mass_matrix(random_subject(1), npts=200, options=flip("acc.euler:hub"))
    assert not any(r.passed for r in by_check(res, "massmatrix/") if "symmetric" in r.check)


def test_fails_when_the_mass_matrix_is_not_positive_definite():
    res = checks.mass_matrix(random_subject(1), npts=200, options=negate_entry("M", 6, 6))
    pd = [r for r in res if "positive definite" in r.check]
    assert pd and not any(r.passed for r in pd)
    assert all(r.passed for r in res if "symmetric" in r.check)  # still symmetric
