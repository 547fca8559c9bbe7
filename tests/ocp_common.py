"""Shared set-up of the slew tests: the reference problem, one method (compiled at -O1), its solution.

The method holds the bounds at the nodes only (``substep_bounds=False``, :data:`NODE_ONLY`): the NLP the
peers write (rockit, a hand-written MX nlpsol; bench/bench_slew.py), so the reference values these
tests assert (7.5650918688 from the documented guess) are the peers' too. The default NLP, which also
holds them inside every interval, is tested against the physics, flown, in tests/test_ocp_path_bounds.py.

The compiled interval library is cached like every build, in the session's cache (conftest.py): the
first test compiles it once (-O1: speed is not what these tests measure).
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "examples" / "problems" / "slew_pyramid.toml"
TEST_OPT = "-O1"
NODE_ONLY = {"substep_bounds": False}  # the path bounds at the nodes only: the peers' NLP (above)


def slew_fixtures(path: Path = PROBLEM, solved: str = "solution", **solve):
    """The module fixtures of a slew test file: ``problem`` (``path`` loaded), ``method`` (the compiled
    backend, intervals at TEST_OPT) and, named ``solved``, the method's solution of the problem
    (``solve``: more arguments of ``MultipleShooting.solve``). Assign them to module names:
    ``problem, method, solution = slew_fixtures()``."""
    import pytest

    from vscmg.codegen import Backend
    from vscmg.ocp import MultipleShooting, load_problem

    @pytest.fixture(scope="module", name="problem")
    def problem():
        return load_problem(path)

    @pytest.fixture(scope="module", name="method")
    def method():
        return MultipleShooting(Backend.COMPILED, opt=TEST_OPT, **NODE_ONLY)

    @pytest.fixture(scope="module", name=solved)
    def solution(method, problem):
        return method.solve(problem, progress=False, **solve)

    return problem, method, solution
