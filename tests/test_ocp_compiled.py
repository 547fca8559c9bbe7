"""The slew's compile-and-cache helper: one build, then reuse; compiled values are the symbolic ones."""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest

from vscmg.codegen import compile_functions, compiler_available

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler")


def small_functions():
    x = cs.SX.sym("x", 3)
    u = cs.SX.sym("u")
    f = cs.Function("tiny_f", [x, u], [cs.sin(x) * u, cs.sumsqr(x)], ["x", "u"], ["y", "n"])
    g = cs.Function("tiny_g", [x], [cs.jacobian(cs.sin(x) * x[0], x)], ["x"], ["jac"])
    return [f, g]


def test_build_then_reuse(tmp_path):
    fns = small_functions()
    first = compile_functions(fns, "tiny", tmp_path, "-O1")
    assert not first.reused and first.seconds > 0
    second = compile_functions(fns, "tiny", tmp_path, "-O1")
    assert second.reused and second.seconds == 0.0 and second.directory == first.directory
    assert list((tmp_path / "ocp").iterdir()) == [first.directory]  # no temporary folder left behind
    assert first.record["functions"] == ["tiny_f", "tiny_g"] and "source_sha256" in first.record


def test_a_changed_function_is_rebuilt(tmp_path):
    fns = small_functions()
    a = compile_functions(fns, "tiny", tmp_path, "-O1")
    x = cs.SX.sym("x", 3)
    changed = [fns[0], cs.Function("tiny_g", [x], [cs.jacobian(cs.cos(x) * x[0], x)], ["x"], ["jac"])]
    b = compile_functions(changed, "tiny", tmp_path, "-O1")
    assert not b.reused and b.directory != a.directory


def test_compiled_values_and_names_match(tmp_path):
    fns = small_functions()
    lib = compile_functions(fns, "tiny", tmp_path, "-O1")
    xv, uv = np.array([0.1, -0.4, 2.0]), 1.7
    for fn in fns:
        ext = lib.functions[fn.name()]
        assert ext.name_in() == fn.name_in() and ext.name_out() == fn.name_out()
        args = (xv, uv)[: fn.n_in()]
        for a, b in zip(ext.call(list(args)), fn.call(list(args))):
            assert np.allclose(np.array(a), np.array(b), rtol=1e-14, atol=0)


def test_a_cached_slew_library_builds_no_interval_functions(tmp_path, monkeypatch):
    """The slew library's key is what its Functions are made from (model hash, steps, carried states,
    the code that builds them), known before they are built: a cache hit builds no SX derivatives and
    generates no C, and gives the same values."""
    import copy

    from vscmg.codegen import Backend
    from vscmg.model.scenario import read_toml
    from vscmg.ocp import MultipleShooting, problem_from_dict
    from vscmg.ocp import nlp

    from ocp_common import PROBLEM, TEST_OPT

    _, data = read_toml(PROBLEM)
    data = copy.deepcopy(data)
    data["slew"]["intervals"] = 3
    problem = problem_from_dict(data, "3 intervals")
    first, built = MultipleShooting(Backend.COMPILED, opt=TEST_OPT, cache_dir=tmp_path).transcribe(problem)
    assert built and first.compiles == 1

    def refuse(*args, **kw):
        raise AssertionError("the interval Functions were built on a cache hit")

    monkeypatch.setattr(nlp, "interval_functions", refuse)
    again, built = MultipleShooting(Backend.COMPILED, opt=TEST_OPT, cache_dir=tmp_path).transcribe(problem)
    assert built and again.compiles == 0 and again.libraries == first.libraries
    rng = np.random.default_rng(3)
    x, u = rng.normal(size=again.nx_node), rng.normal(size=problem.layout.nu)
    lam = rng.normal(size=again.nx_node)
    sub = rng.normal(size=(again.nx_node, problem.steps_per_interval - 1))  # seeds on the states inside
    slopes = rng.normal(size=(again.nx_node, problem.steps_per_interval + 1))  # and on the slopes (ocp/path.py)
    for a, b in ((first.functions.JF(x, u, 0.2)[1], again.functions.JF(x, u, 0.2)[1]),
                 (first.functions.HF(x, u, 0.2, lam, sub, slopes), again.functions.HF(x, u, 0.2, lam, sub, slopes))):
        assert np.array_equal(np.array(a), np.array(b))
