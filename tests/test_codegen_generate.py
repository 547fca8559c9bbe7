"""`vscmg codegen`: the files, the manifest, the header's documentation, strict C99 compilation and
the object files' symbols (no allocation, no writable data)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import casadi as cs
import numpy as np
import pytest

import vscmg
from vscmg.cli.main import main
from vscmg.codegen import compiler_available, generate, xdot_jacobian
from vscmg.codegen.build import find_compiler
from vscmg.codegen.functions import INLINE_STEP_MAX
from vscmg.codegen.generate import to_single_precision
from vscmg.model.build import build_model
from vscmg.model.params import ParamMode, param_names
from vscmg.model.scenario import load_scenario

from codegen_support import STRICT, STRICT_GENERATED, mixed_spacecraft, run_checked
from conftest import scenario_path

needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler")


@pytest.fixture(scope="module")
def balanced_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("codegen-bw")
    assert main(["codegen", str(scenario_path("balanced_wheels")), "-o", str(out), "--name", "bw"]) == 0
    return out, json.loads((out / "bw_manifest.json").read_text())


def test_writes_the_files_and_nothing_else(balanced_out):
    out, manifest = balanced_out
    expected = {"bw.c", "bw.h", "bw_manifest.json", "vscmg_api.c", "vscmg_api.h", "vscmg_example_util.h"}
    assert {p.name for p in out.iterdir()} == expected
    assert set(manifest["files"]) == expected


def test_manifest_lists_every_function_with_its_arguments(balanced_out):
    _, manifest = balanced_out
    model = build_model(load_scenario(scenario_path("balanced_wheels")).spacecraft)
    assert manifest["model_hash"] == model.hash
    assert manifest["casadi_version"] == cs.__version__ and manifest["vscmg_version"] == vscmg.__version__
    by_q = {f["quantity"]: f for f in manifest["functions"]}
    assert set(by_q) == set(model.functions) | {"rk4_increment", "xdot_jac"}
    for q, fn in model.functions.items():
        entry = by_q[q]
        assert entry["name"] == f"bw_{q}"
        assert [(a["name"], a["rows"], a["cols"]) for a in entry["inputs"]] == \
            [(fn.name_in(i), fn.size1_in(i), fn.size2_in(i)) for i in range(fn.n_in())]
        assert [(a["name"], a["rows"], a["cols"]) for a in entry["outputs"]] == \
            [(fn.name_out(i), fn.size1_out(i), fn.size2_out(i)) for i in range(fn.n_out())]
        assert entry["instructions"] > 0 and set(entry["work"]) == {"sz_arg", "sz_res", "sz_iw", "sz_w"}
    lay = model.layout
    assert manifest["sizes"] == {"nx": lay.nx, "nu": lay.nu, "nq": lay.nq, "np": 0, "n_devices": 3,
                                 "n_theta": 0}
    assert manifest["state"] == lay.state_names()


def test_header_documents_every_function_argument_and_size(balanced_out):
    out, manifest = balanced_out
    h = (out / "bw.h").read_text()
    for f in manifest["functions"]:
        block = h[h.index(f" * {f['name']}: "):]
        block = block[:block.index(" *\n")]
        for i, a in enumerate(f["inputs"]):
            assert re.search(rf"arg\[{i}\]\s+{a['name']}\s+\[", block), (f["name"], a["name"])
        for j, a in enumerate(f["outputs"]):
            assert re.search(rf"res\[{j}\]\s+{a['name']}\s+\[", block), (f["name"], a["name"])
        for kind in ("ARG", "RES", "IW", "W"):
            assert re.search(rf"#define {f['name']}_SZ_{kind} {f['work']['sz_' + kind.lower()]}\b", h)
    for const in ("NX 21", "NU 6", "NQ 12", "NP 0", "N_DEVICES 3", "X_sigma_BN 6", "X_Omega 18"):
        assert f"#define BW_{const}" in h
    for unit in ("[m]", "[s]", "[N m]", "[kg m^2]", "[J]"):
        assert unit in h


def test_vector_build_documents_the_parameter_vector(tmp_path):
    sc = load_scenario(scenario_path("jitter_simple"))
    model = build_model(sc.spacecraft, ParamMode.VECTOR)
    manifest = generate(model, tmp_path, "js", jacobians=False, scenario=sc)
    h = (tmp_path / "js.h").read_text()
    names = param_names(model.shape)
    assert manifest["parameters"] == names and f"#define JS_NP {len(names)}" in h
    for i, n in enumerate(names):
        assert re.search(rf"^ \*\s+{i}\s+{re.escape(n)}\s", h, re.MULTILINE), n
    assert all(f["inputs"][-1]["name"] == "p" for f in manifest["functions"])
    assert "#define JS_SCENARIO_P {" in h


def test_accel_uses_a_sparse_factorisation(tmp_path):
    """The generated accel (model: a block LDL^T, each device eliminated before the hub) costs far fewer
    operations than a generic dense solve of the same M a = f (casadi's symbolic QR): 2558 against 5570
    here, of which building M and f takes about 2000 either way."""
    model = build_model(load_scenario(scenario_path("jitter_fully_coupled_gravity")).spacecraft)
    x, u = model["accel"].sx_in()
    M, f = model["mass_matrix"](x), model["rhs"](x, u)
    dense = cs.Function("dense", [x, u], [cs.solve(cs.densify(M), f)], {"cse": True})
    manifest = generate(model, tmp_path, "fc", jacobians=False)
    accel = next(e for e in manifest["functions"] if e["quantity"] == "accel")
    assert accel["instructions"] < 0.6 * dense.n_instructions()


def test_large_rk4_increment_calls_xdot_small_one_is_inline(balanced_out, tmp_path):
    """Above INLINE_STEP_MAX SX instructions the increment calls <name>_xdot four times (one copy of its
    code: the step of the seed's fully coupled gravity scenario, 10530 instructions); below, it is
    inline (balanced_wheels, 2878)."""
    _, bw = balanced_out
    fcg = generate(build_model(load_scenario(scenario_path("jitter_fully_coupled_gravity")).spacecraft), tmp_path,
                   "fcg", jacobians=False)
    inc = {m["name"]: next(f for f in m["functions"] if f["quantity"] == "rk4_increment") for m in (bw, fcg)}
    assert inc["bw"]["calls"] == [] and inc["bw"]["instructions"] <= INLINE_STEP_MAX
    assert inc["fcg"]["calls"] == ["fcg_condition", "fcg_xdot"] and inc["fcg"]["instructions"] > INLINE_STEP_MAX
    code = (tmp_path / "fcg.c").read_text()

    def implementation(public):  # the static function a public wrapper returns, and its body
        impl = re.search(rf"int {public}\(.*?\{{\s*return (casadi_f\d+)\(", code, re.S).group(1)
        start = code.index(f"static int {impl}(")
        return impl, code[start:code.index("\n}\n", start)]

    xdot_impl, _ = implementation("fcg_xdot")
    _, increment = implementation("fcg_rk4_increment")
    assert increment.count(f"{xdot_impl}(") == 4  # the one copy of xdot, four times
    assert "sin(" not in increment  # no physics of its own


def test_jacobian_layout_matches_finite_differences():
    """dxdot_dx[i + nx*j] = d xdot_i / d x_j (central differences, step 1e-5 of each entry's scale);
    agreement to 1e-6 of the column's size is what the differences allow: truncation ~ h^2 times the
    third derivative, round-off ~ eps |xdot| / h with |xdot| up to 1e4 (a step of 1e-6 makes it 2e-6)."""
    model = build_model(mixed_spacecraft())
    lay = model.layout
    rng = np.random.default_rng(5)
    x = np.concatenate([[7e6, 1e5, -2e5, 10.0, 7.5e3, -3.0], rng.uniform(-0.3, 0.3, 6),
                        rng.uniform(-1, 1, lay.nx - 12)])
    x[lay.Omega] *= 300
    u = rng.uniform(-0.01, 0.01, lay.nu)
    jac = xdot_jacobian(model)
    J = np.array(cs.densify(jac(x, u)[0]))
    xd = model["xdot"]
    for j in range(lay.nx):
        h = 1e-5 * max(1.0, abs(x[j]))
        e = np.zeros(lay.nx)
        e[j] = h
        col = (np.array(xd(x + e, u)).ravel() - np.array(xd(x - e, u)).ravel()) / (2 * h)
        assert np.abs(J[:, j] - col).max() <= 1e-6 * max(1.0, np.abs(col).max()), lay.state_names()[j]


def test_float_variant_declares_float_and_calls_float_maths(tmp_path):
    model = build_model(mixed_spacecraft())
    generate(model, tmp_path, "f32", True, jacobians=False)
    c, h = (tmp_path / "f32.c").read_text(), (tmp_path / "f32.h").read_text()
    assert "#define casadi_real float" in c and "#define casadi_real float" in h
    assert "#define F32_FLOAT 1" in h
    code = "\n".join(ln for ln in c.splitlines() if not ln.lstrip().startswith(("/*", "*", "#")))
    assert re.search(r"\b(sin|cos|sqrt|fabs|fmin|fmax)\(", code) is None
    assert re.search(r"\bsinf\(", code) and re.search(r"\bsqrtf\(", code)


def test_float_variant_spells_out_truth_tests():
    """CasADi's (c?x:0), (!c), (a&&b) on floats become explicit comparisons with 0 (the same truth
    values, NaN included: NaN != 0); nothing else on the line changes."""
    text = "  a03=(a02?a03:0);\n  w01 = (! w01 );\n  a05=(a04&&w[7]);\n  a06=(a06||a07);\n  a01=(a02-a03);\n"
    assert to_single_precision(text) == ("  a03=(a02!=0?a03:0);\n  w01 = (w01==0);\n  a05=(a04!=0&&w[7]!=0);\n"
                                         "  a06=(a06!=0||a07!=0);\n  a01=(a02-a03);\n")


def test_function_selection_keeps_what_the_api_needs(tmp_path):
    model = build_model(load_scenario(scenario_path("balanced_wheels")).spacecraft)
    manifest = generate(model, tmp_path, "sel", functions=["xdot"])
    assert [f["quantity"] for f in manifest["functions"]] == ["xdot", "energy", "rk4_increment"]
    h = (tmp_path / "sel.h").read_text()
    assert "sel_rk4_increment(" in h and "sel_mass_matrix" not in h and "sel_xdot_jac" not in h
    assert manifest["options"]["functions"] == ["xdot"]


@pytest.mark.parametrize("argv, key", [
    (["--name", "2x"], "--name"), (["--name", "a-b"], "--name"), (["--name", "vscmg_api"], "--name"),
    (["--functions", "xdot,nonsense"], "--functions"),
    (["--params", "both"], None)])
def test_bad_command_line(tmp_path, capsys, argv, key):
    args = ["codegen", str(scenario_path("balanced_wheels")), "-o", str(tmp_path / "o"), *argv]
    if key is None:  # argparse's own error
        with pytest.raises(SystemExit) as exc:
            main(args)
        assert exc.value.code == 2
        return
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0]
    assert not (tmp_path / "o").exists()


def test_bad_scenario_is_input_error(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(scenario_path("balanced_wheels").read_text().replace("mHub = 750.0", "mHub = -1.0"))
    assert main(["codegen", str(bad), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "hub.mHub" in err[0] and "bad.toml" in err[0]


# ---------------------------------------------------------------------------------------------------
# Strict compilation and symbols, on the spacecraft that holds every mode, gravity and conditioning

BUILDS = {
    # name: (param mode, float, extra warnings)
    "double_baked": (ParamMode.BAKED, False, []),
    "float_vector": (ParamMode.VECTOR, True, ["-Wdouble-promotion", "-Wfloat-conversion"]),
}
ALLOCATION = {"malloc", "calloc", "realloc", "free", "aligned_alloc", "posix_memalign", "alloca"}


def _clang() -> list[str] | None:
    """clang: the installed one, else the clang inside ziglang (the embedded extra, which CI installs)."""
    if shutil.which("clang"):
        return [shutil.which("clang")]
    import importlib.util

    return [sys.executable, "-m", "ziglang", "cc"] if importlib.util.find_spec("ziglang") else None


COMPILERS = {"cc": lambda: [find_compiler()], "clang": _clang}  # the issue: gcc and clang


@pytest.fixture(scope="module", params=list(COMPILERS))
def strict_objects(request, tmp_path_factory):
    """Both builds generated (with Jacobians) and compiled at once (two compilers in parallel), by the
    default compiler (gcc here) and by clang: name -> (generated .o, API .o). Compilation errors (any
    warning) fail here."""
    cc = COMPILERS[request.param]()
    assert cc is not None, f"{request.param} is not installed (pip install -e '.[embedded]' brings clang)"
    jobs = {}
    for name, (mode, float_, extra) in BUILDS.items():
        out = tmp_path_factory.mktemp(name)
        generate(build_model(mixed_spacecraft(), mode), out, name, float_)
        real = "float" if float_ else "double"
        jobs[name] = (
            [*cc, *STRICT_GENERATED, *extra, "-O1", "-c", f"{name}.c", "-o", f"{name}.o"],
            [*cc, *STRICT, "-Wconversion", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes", *extra,
             f"-DVSCMG_API_REAL={real}", "-O1", "-c", "vscmg_api.c", "-o", "vscmg_api.o"],
            out)
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = [pool.submit(run_checked, cmd, out) for gen, api, out in jobs.values() for cmd in (gen, api)]
        for f in futures:
            f.result()
    return {name: (out / f"{name}.o", out / "vscmg_api.o") for name, (_, _, out) in jobs.items()}


def _symbols(obj) -> list[tuple[str, str]]:
    out = subprocess.run(["nm", "-P", str(obj)], capture_output=True, text=True, check=True).stdout
    return [(ln.split()[0], ln.split()[1]) for ln in out.splitlines() if ln.strip()]


@needs_cc
@pytest.mark.parametrize("build", list(BUILDS))
@pytest.mark.parametrize("which", ["generated", "api"])
def test_objects_allocate_nothing(strict_objects, build, which):
    obj = strict_objects[build][0 if which == "generated" else 1]
    undefined = {name for name, kind in _symbols(obj) if kind == "U"}
    assert not undefined & ALLOCATION


@needs_cc
@pytest.mark.parametrize("build", list(BUILDS))
@pytest.mark.parametrize("which", ["generated", "api"])
def test_objects_hold_no_writable_data(strict_objects, build, which):
    obj = strict_objects[build][0 if which == "generated" else 1]
    writable = [(n, k) for n, k in _symbols(obj) if k in "DdBbCGgSsVv"]
    assert writable == []
    sections = subprocess.run(["size", "-A", str(obj)], capture_output=True, text=True, check=True).stdout
    sizes = {p[0]: int(p[1]) for p in (ln.split() for ln in sections.splitlines()) if len(p) >= 2 and p[1].isdigit()}
    assert sizes.get(".data", 0) == 0 and sizes.get(".bss", 0) == 0
