"""Check 4: power and momentum balance along xdot (CasADi jtimes), without gravity.

Balanced and fully coupled: d/dt (totOrbEnergy + totRotEnergy) = sum u_s Omega + u_g gammaDot, total
angular momentum about N and linear momentum constant. Simple jitter: the rates equal the jitter loads
(force U_s Omega^2 w2Hat at the hub point G, torque U_d Omega^2 w2Hat). Tolerance 1e-10 relative to
sum |dQ/dx| |xdot| (xdot comes out of a linear solve: ~cond(M) eps; measured 1e-13).
"""

from __future__ import annotations

from vscmg.verify import checks
from vscmg.verify.subjects import random_subject, seed_subject

from verify_support import by_check, drop, flip


def test_power_and_momentum_balance_hold():
    for subject in (seed_subject(), random_subject(3)):
        res = checks.balance(subject)
        assert len(res) == 12
        assert all(r.passed for r in res), [(r.check, r.residual) for r in res if not r.passed]


def test_power_check_fails_without_a_gyroscopic_term():
    res = checks.balance(random_subject(1), npts=200, options=drop("hdot.gyro:wheel[0]"))
    for label in ("balanced", "jitter_fully_coupled"):
        assert not by_check(res, f"balance/{label}: dE/dt")[0].passed


def test_momentum_checks_fail_on_a_wrong_internal_acceleration():
    # the wheel's velocity-dependent acceleration (k_r, fully coupled only) with its sign flipped
    res = checks.balance(random_subject(1), npts=200, options=flip("acc.vel:wheel[0]"))
    assert not by_check(res, "balance/jitter_fully_coupled: dP/dt")[0].passed
    assert not by_check(res, "balance/jitter_fully_coupled: dH/dt")[0].passed
    assert by_check(res, "balance/balanced: dP/dt")[0].passed  # balanced wheels have no such term


def test_jitter_checks_need_the_right_moment_arm_and_force():
    res = checks.balance(random_subject(1), npts=200, options=drop("jitter.moment[0]"))
    assert not by_check(res, "balance/jitter_simple: dH/dt")[0].passed
    assert by_check(res, "balance/jitter_simple: dP/dt")[0].passed
    res = checks.balance(random_subject(1), npts=200, options=flip("jitter.force[0]"))
    assert not by_check(res, "balance/jitter_simple: dP/dt")[0].passed
