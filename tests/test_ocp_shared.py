"""The shared slew NLP (``MultipleShooting(param_mode=ParamMode.VECTOR)``): the spacecraft's numbers are an NLP
parameter, so one NLP and one compiled library serve every spacecraft of the same shape.

Checks: the same optimum as the baked NLP on the reference problem; two pyramids of different skew (a
coarse 20-interval grid to stay fast) solved with one build and one compile; the NLP cache key is the
shape, not the numbers.
"""

from __future__ import annotations

import copy

import pytest

from vscmg.codegen import compiler_available
from vscmg.model.params import ParamMode
from vscmg.model.scenario import read_toml
from vscmg.ocp import MultipleShooting, load_problem, problem_from_dict
from vscmg.codegen import Backend
from vscmg.sweep.spec import set_pyramid_skew

from ocp_common import PROBLEM, TEST_OPT

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler: the compiled backend is tested")


def skewed(skew_deg: float, intervals: int = 20, steps: int = 2):
    """The reference problem on a pyramid of skew ``skew_deg`` (sweep's pyramid.skew_deg), coarse grid."""
    source, data = read_toml(PROBLEM)
    data = copy.deepcopy(data)
    set_pyramid_skew(data, skew_deg)
    data["slew"]["intervals"], data["slew"]["steps_per_interval"] = intervals, steps
    return problem_from_dict(data, f"{source} (skew {skew_deg})")


def test_shared_and_baked_give_the_same_optimum_on_the_reference_problem():
    problem = load_problem(PROBLEM)
    baked = MultipleShooting(Backend.COMPILED, opt=TEST_OPT).solve(problem, progress=False)
    method = MultipleShooting(Backend.COMPILED, opt=TEST_OPT, param_mode=ParamMode.VECTOR)
    shared = method.solve(problem, progress=False)
    assert baked.success and shared.success
    assert abs(shared.objective - baked.objective) <= 1e-8 * abs(baked.objective)
    tr, built = method.transcribe(problem)
    assert tr.shared and not built
    assert tr.parameters(problem).size == 2 + method.model_of(problem).p.size


def test_two_spacecraft_of_one_shape_solve_with_one_build(tmp_path):
    method = MultipleShooting(Backend.COMPILED, opt=TEST_OPT, cache_dir=tmp_path, param_mode="vector")
    a, b = skewed(50.0), skewed(60.0)
    assert a.spacecraft != b.spacecraft and a.spacecraft.shape == b.spacecraft.shape
    sa = method.solve(a, progress=False)
    sb = method.solve(b, progress=False)
    assert sa.success and sb.success
    assert method.transcriptions == 1  # one NLP
    assert method.compiles == 1  # one library, compiled once (a fresh cache)
    assert sa.compile_s > 0 and sb.compile_s == 0
    assert len(list((tmp_path / "ocp").iterdir())) == 1
    # the numbers reach the NLP: each optimum is the baked NLP's for its own spacecraft (the baked NLP,
    # started there, primal and dual, stays there; solving both from the guess is no test of this: on
    # this coarse grid IPOPT's path from the guess runs through heavily regularised steps, and rounding
    # alone takes it to different local optima, e.g. at 45 or 70 deg skew)
    baked = MultipleShooting(Backend.COMPILED, opt=TEST_OPT)
    for problem, sol in ((a, sa), (b, sb)):
        ref = baked.solve(problem, warm_start=sol, progress=False)
        assert ref.success and abs(sol.objective - ref.objective) <= 1e-8 * abs(ref.objective)
    assert baked.transcriptions == 2  # the default keeps one NLP per spacecraft
    assert abs(sa.objective - sb.objective) > 1e-3 * abs(sa.objective)


def test_a_new_shape_builds_a_new_nlp():
    method = MultipleShooting(Backend.CASADI, param_mode=ParamMode.VECTOR)
    method.transcribe(skewed(50.0))
    method.transcribe(skewed(60.0))
    assert method.transcriptions == 1
    method.transcribe(skewed(60.0, intervals=10))
    assert method.transcriptions == 2
