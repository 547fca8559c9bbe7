"""Check 2: the seed's back-substitution (eqs. 1-13, 19-24, 39-62) equals the mass-matrix solve.

Both are backward-stable solutions of M a = f with cond(M) ~ 3e4: they agree to ~cond eps ~ 1e-11 in
the energy norm; the tolerance is 1e-10. A wrong back-substitution term (the gimbal row's right-hand
side d_g with its sign flipped) must fail; the LDL path does not see it.
"""

from __future__ import annotations

from vscmg.verify import checks
from vscmg.verify.subjects import random_subject, seed_subject

from verify_support import flip, hooked


def test_backsub_equals_the_solve_in_every_mode():
    for subject in (seed_subject(), random_subject(3)):
        res = checks.backsub(subject)
        assert {r.check.split(":")[0] for r in res} == {"backsub/balanced", "backsub/jitter_simple",
                                                        "backsub/jitter_fully_coupled", "backsub/mixed"}
        assert all(r.passed and r.residual < 1e-13 for r in res), [(r.check, r.residual) for r in res]


def test_backsub_check_fails_on_a_wrong_back_substitution():
    res = checks.backsub(random_subject(2), npts=200, options=flip("bs.d_g[0]"))
    assert not any(r.passed for r in res)
    # dropping the coupling denominator 1 - c_O c_g (taking it as 1) is wrong only where the gimbal and
    # wheel rows couple: fully coupled devices (c_g = c_O = 0 for balanced ones)
    no_coupling = hooked(lambda n, e: 0 * e + 1 if n == "bs.den[0]" else e)
    res = checks.backsub(random_subject(1), npts=200, options=no_coupling)
    status = {r.check.split(":")[0]: r.passed for r in res}
    assert status["backsub/balanced"] and not status["backsub/jitter_fully_coupled"]
