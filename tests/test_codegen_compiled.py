"""Compiled model (generated C through casadi.external) against the symbolic Functions, and the cache.

Tolerance: 1e-13 relative (the issue's bound), entry by entry (see ``_relative_errors``), on 200 random
states, controls and steps per function and parameter mode.
The generated code does the symbolic Function's IEEE operations on the same operands in the same
order (-std=c99 keeps GCC from fusing multiply-adds) and calls the same libm, so the results are
equal to the last bit, but for rk4_step's sigma_BN, which the C forms as x + (sigma_next - x)
(within an ulp, 2e-16 measured); the bound leaves room for a libm that rounds a transcendental
function differently, and nothing more.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from vscmg.codegen import build as cbuild
from vscmg.codegen import functions as cfunctions
from vscmg.codegen import build_library, compile_model, compiler_available, generated_functions
from vscmg.model import library
from vscmg.model.build import build_model
from vscmg.model.params import Mode, ParamMode

from codegen_support import mixed_spacecraft, random_inputs

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler")

REL_TOL = 1e-13
SAMPLES = 200
OPT = "-O1"  # speed is not under test here: keep compile times low


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("vscmg-cache")


STEP_FORMS = {"inline": 10 ** 9, "calls": 0}  # INLINE_STEP_MAX forcing each form of the RK4 increment


@pytest.fixture(scope="module", params=[(m, f) for m in ParamMode for f in STEP_FORMS],
                ids=lambda p: f"{p[0].value}-{p[1]}")
def models(request, cache):
    """(symbolic, compiled) models of the mixed spacecraft in one parameter mode, with the RK4 increment
    inline or calling xdot (each form in its own cache: the form is not part of the key, the model and
    the generator's source decide it)."""
    mode, form = request.param
    sym = build_model(mixed_spacecraft(), mode)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cfunctions, "INLINE_STEP_MAX", STEP_FORMS[form])
        comp = compile_model(sym, cache / form, OPT)
        calls = {g.quantity: g.calls for g in generated_functions(sym, "t")}["rk4_increment"]
    assert calls == (() if form == "inline" else ("t_condition", "t_xdot"))
    return sym, comp


@pytest.fixture(scope="module")
def inputs(models):
    sym, _ = models
    return random_inputs(sym.layout, SAMPLES, np.random.default_rng(20240614), sym.shape.gravity)


def _evaluate(fn, inputs, extra):
    args = [inputs[fn.name_in(i)] for i in range(fn.n_in() - len(extra))] + extra
    out = fn.map(SAMPLES)(*args)
    out = out if isinstance(out, (list, tuple)) else [out]
    # mapped outputs are horizontal stacks of the SAMPLES results: split into (SAMPLES, rows, cols)
    res = []
    for i, o in enumerate(out):
        a = np.array(o, dtype=float)
        cols = fn.size2_out(i)
        res.append(a.reshape(a.shape[0], SAMPLES, cols).transpose(1, 0, 2))
    return res


def _relative_errors(got, ref) -> np.ndarray:
    """Per sample, the worst entry's error relative to the entry itself.

    Entries below 1e-12 of the output's largest entry in that sample (structural zeros, cancellation
    residues) are measured against that floor instead, so they are judged on the output's scale; an
    output that is exactly zero must be matched exactly.
    """
    g, r = got.reshape(SAMPLES, -1), ref.reshape(SAMPLES, -1)
    scale = np.maximum(np.abs(r), 1e-12 * np.abs(r).max(axis=1, keepdims=True))
    err = np.abs(g - r)
    return np.where(scale > 0, err / np.where(scale > 0, scale, 1.0), err).max(axis=1)


FUNCTIONS = ("mass_properties", "mass_matrix", "rhs", "accel", "accel_backsub", "backsub_matrices", "xdot",
             "energy", "condition", "rk4_step", "mrp_switch", "gimbal_frame", "rk4_increment", "xdot_jac")


def test_every_generated_function_is_compared(models):
    sym, _ = models
    assert {g.quantity for g in generated_functions(sym, "t")} == set(FUNCTIONS)


@pytest.mark.parametrize("quantity", FUNCTIONS)
def test_compiled_equals_symbolic(models, inputs, quantity):
    sym, comp = models
    refs = {g.quantity: g.reference for g in generated_functions(sym, "t")}
    if quantity not in refs:
        pytest.skip(f"the model has no {quantity}")
    ref_fn = refs[quantity]
    got = _evaluate(comp[quantity], inputs, sym.extra_args())
    ref = _evaluate(ref_fn, inputs, sym.extra_args())
    for name, g, r in zip(ref_fn.name_out(), got, ref):
        assert np.all(np.isfinite(r)), name
        rel = _relative_errors(g, r)
        assert rel.max() <= REL_TOL, f"{quantity}.{name}: worst sample {rel.argmax()} rel. error {rel.max():.3g}"


def test_compiled_model_keeps_the_interface(models):
    sym, comp = models
    assert comp.param_mode is sym.param_mode and comp.shape == sym.shape
    np.testing.assert_array_equal(comp.p, sym.p)
    assert set(sym.functions) <= set(comp.functions)
    for k, f in sym.functions.items():
        g = comp[k]
        assert (g.name_in(), g.name_out()) == (f.name_in(), f.name_out()), k
        for i in range(f.n_in()):
            assert g.sparsity_in(i).shape == f.sparsity_in(i).shape, (k, f.name_in(i))
        for i in range(f.n_out()):
            assert g.sparsity_out(i).shape == f.sparsity_out(i).shape, (k, f.name_out(i))


def test_compiled_model_runs_in_fold_like_the_symbolic(models, inputs):
    """The simulator's path: fold of rk4_step over many steps (commands and dt held)."""
    sym, comp = models
    x0, u = inputs["x"][:, 0], inputs["u"][:, 0] * 0.01
    extra = sym.extra_args()
    ref = np.array(sym["rk4_step"].fold(50)(x0, u, 1e-3, *extra)).ravel()
    got = np.array(comp["rk4_step"].fold(50)(x0, u, 1e-3, *extra)).ravel()
    assert np.abs(got - ref).max() <= REL_TOL * np.abs(ref).max()


# ---------------------------------------------------------------------------------------------------
# The cache

@pytest.fixture()
def tiny():
    """A one-device model: quick to compile."""
    return build_model(library.seed_spacecraft(Mode.BALANCED, gravity=False, devices=(0,)))


def _no_compiling(*args, **kwargs):
    raise AssertionError("the compiler was called although the build is in the cache")


def test_second_build_is_taken_from_the_cache(tiny, tmp_path, monkeypatch):
    first = build_library(tiny, tmp_path, "-O0", jacobians=False)
    assert not first.reused and first.library.is_file()
    mtime = first.library.stat().st_mtime_ns
    monkeypatch.setattr(cbuild, "run_compiler", _no_compiling)
    monkeypatch.setattr(cbuild, "generate", _no_compiling)
    second = build_library(tiny, tmp_path, "-O0", jacobians=False)
    assert second.reused and second.library == first.library
    assert second.library.stat().st_mtime_ns == mtime
    assert [p.name for p in tmp_path.iterdir()] == [first.directory.name]  # nothing else written
    compiled = compile_model(tiny, tmp_path, "-O0", jacobians=False)  # loads without compiling
    x = np.zeros(tiny.layout.nx)
    np.testing.assert_array_equal(np.array(compiled.call("mass_matrix", x)), np.array(tiny.call("mass_matrix", x)))


def test_cache_key_changes_with_flags_model_and_options(tiny, tmp_path):
    base = build_library(tiny, tmp_path, "-O0", jacobians=False)
    other_opt = build_library(tiny, tmp_path, "-O1", jacobians=False)
    with_jac = build_library(tiny, tmp_path, "-O0", jacobians=True)
    vec = build_library(build_model(library.seed_spacecraft(Mode.BALANCED, gravity=False, devices=(0,)),
                                    ParamMode.VECTOR), tmp_path, "-O0", jacobians=False)
    dirs = {b.directory for b in (base, other_opt, with_jac, vec)}
    assert len(dirs) == 4 and not any(b.reused for b in (base, other_opt, with_jac, vec))


def test_cache_key_changes_with_the_generator(tiny, tmp_path, monkeypatch):
    """A changed code generator (its sources' digest) never reuses a library an earlier one built."""
    base = build_library(tiny, tmp_path, "-O0", jacobians=False)
    monkeypatch.setattr(cbuild, "generator_digest", lambda: "another-generator")
    other = build_library(tiny, tmp_path, "-O0", jacobians=False)
    assert not other.reused and other.directory != base.directory


def test_cache_folder_from_environment(tiny, tmp_path, monkeypatch):
    monkeypatch.setenv("VSCMG_CACHE_DIR", str(tmp_path / "env-cache"))
    b = build_library(tiny, None, "-O0", jacobians=False)
    assert b.directory.parent == tmp_path / "env-cache"


def test_incomplete_cache_entry_is_rebuilt(tiny, tmp_path):
    first = build_library(tiny, tmp_path, "-O0", jacobians=False)
    os.remove(first.library)
    again = build_library(tiny, tmp_path, "-O0", jacobians=False)
    assert not again.reused and again.library.is_file()


def test_missing_compiler_is_reported(tiny, tmp_path, monkeypatch):
    monkeypatch.setattr(cbuild, "find_compiler", lambda: None)
    assert not cbuild.compiler_available()
    with pytest.raises(cbuild.CompilerNotFound):
        build_library(tiny, tmp_path)
