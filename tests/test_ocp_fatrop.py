"""fatrop beside IPOPT.

fatrop differentiates the NLP itself, so the compiled interval map carries its derivatives under the
names casadi.external looks up (jac_F, adj1_F, jac_adj1_F, assembled from the same forward and
reverse sweeps as IPOPT's): checked here against CasADi's own differentiation of the symbolic F. Then
both solvers start from the documented guess on the reference problem; the statement of the issue's
test: they reach the same optimum to 1e-6 (relative; fatrop's bounds are relaxed by about 1e-8, hence
its objective 8.5e-9 below IPOPT's). From the steered cubic start they do not: IPOPT's optimum is the
lower, by 0.19 %.
"""

from __future__ import annotations

import numpy as np
import pytest

from vscmg.codegen import Backend, compiler_available
from vscmg.ocp import MultipleShooting, load_problem, manipulability_bound
from vscmg.ocp.interval import interval_functions

from ocp_common import PROBLEM, TEST_OPT

NOT_PROVIDED = {"jac_adj_x_h", "jac_adj_u_h", "jac_adj_h_x", "jac_adj_h_u", "jac_adj_h_h"}
needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler: the compiled backend is tested")


@pytest.fixture(scope="module")
def problem():
    return load_problem(PROBLEM)


def test_external_derivatives_match_casadis_own(problem):
    """Every block fatrop uses equals CasADi's AD of the symbolic F to 1e-9 (relative to the block)."""
    model = MultipleShooting(Backend.CASADI).model_of(problem)
    fns = interval_functions(model, 2, "chk", external=True)
    jac, adj, jadj = fns.external
    F = fns.F
    rng = np.random.default_rng(11)
    lay = problem.layout
    x = MultipleShooting(Backend.CASADI).start_state(problem)
    x[lay.sigma_BN] = [0.1, -0.05, 0.2]
    x[lay.omega_BN_B] = rng.normal(0, 0.02, 3)
    x[lay.gamma] = rng.normal(0, 0.5, lay.n)
    x[lay.gammaDot] = rng.normal(0, 0.3, lay.n)
    u = rng.normal(0, 1.0, lay.nu)
    h, lam = 0.2, rng.normal(0, 1.0, lay.nx)
    out = F(x, u, h)
    for mine, ref in ((jac, F.jacobian()), (adj, F.reverse(1)), (jadj, F.reverse(1).jacobian())):
        assert mine.name() == ref.name() and mine.name_in() == ref.name_in() and mine.name_out() == ref.name_out()
        args = [x, u, h, out, lam][: mine.n_in()]
        if mine.n_in() > 5:
            args += list(adj(x, u, h, out, lam))
        a, b = mine(*args), ref(*args)
        a, b = (a if isinstance(a, tuple) else (a,)), (b if isinstance(b, tuple) else (b,))
        for name, va, vb in zip(mine.name_out(), a, b):
            va, vb = np.array(va, dtype=float), np.array(vb, dtype=float)
            if name in NOT_PROVIDED:
                continue  # second derivatives in h (a parameter): not provided, documented
            scale = max(1.0, np.abs(vb).max())
            assert np.abs(va - vb).max() <= 1e-9 * scale, name


@needs_cc
def test_fatrop_and_ipopt_reach_the_same_optimum_from_the_documented_guess(problem):
    """On the same NLP: fatrop holds the path bounds at the nodes only, so IPOPT is asked the same
    (``substep_bounds=False``)."""
    ipopt = MultipleShooting(Backend.COMPILED, opt=TEST_OPT, substep_bounds=False).solve(problem, progress=False)
    fat = MultipleShooting(Backend.COMPILED, opt=TEST_OPT, solver="fatrop").solve(problem, progress=False)
    assert ipopt.success and fat.success and fat.status == "fatrop SOLVER_RET_SUCCESS"
    assert abs(fat.objective - ipopt.objective) <= 1e-6 * ipopt.objective  # the same optimum: 7.5650918
    assert np.abs(fat.x - ipopt.x).max() < 1e-4
    assert max(fat.end_condition_errors().values()) <= 1e-8 and max(fat.bound_excess().values()) <= 1e-8
    assert fat.gap <= 1e-8


def test_fatrop_refuses_what_it_does_not_support(problem):
    from vscmg.model.validate import InputError

    with pytest.raises(InputError, match="slew.solver"):
        problem.with_constraint(manipulability_bound(0.1)).replace(solver="fatrop")
    with pytest.raises(InputError, match="unknown solver"):
        problem.replace(solver="snopt")
    with pytest.raises(ValueError, match="unknown solver"):
        MultipleShooting(Backend.CASADI, solver="snopt")


@needs_cc
def test_from_the_steered_cubic_start_they_reach_different_optima_and_ipopt_is_lower(problem):
    """The same steered start (docs/slew.md, multi-start), on the same NLP (the path bounds at the
    nodes only): IPOPT reaches 7.03362, fatrop 7.04687, a
    different local optimum 0.19 % higher (measured here); both are solved, both feasible."""
    ipopt_method = MultipleShooting(Backend.COMPILED, opt=TEST_OPT, substep_bounds=False)  # fatrop's NLP
    spec, guess, _, _ = ipopt_method.start_guesses(problem, 2)[1]
    assert spec.name == "steered cubic"
    ipopt = ipopt_method.solve(problem, guess=guess, progress=False)
    fat = MultipleShooting(Backend.COMPILED, opt=TEST_OPT, solver="fatrop").solve(problem, guess=guess,
                                                                                  progress=False)
    assert ipopt.success and fat.success
    rel = (fat.objective - ipopt.objective) / ipopt.objective
    assert 1e-6 < rel < 1e-2  # different optima; IPOPT's is the lower one
    assert max(fat.bound_excess().values()) <= 1e-8 and fat.gap <= 1e-8
