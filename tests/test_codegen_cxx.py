"""The generated C used from C++ (docs/embedding.md, "From C++"): every object and function the headers of
a ``vscmg codegen`` folder declare has C linkage under C++, so that a C++ program links to the C objects.

Three folders: the small receding MPC of tests/mpc_codegen_support.py (examples/mpc/pyramid_slew60_receding.toml,
started by the warm-up), the exact-Hessian MPC of the ground plan's tests with ``warm_start = "slew"`` (its
plan's three arrays in the C) and the closed loop of examples/control/pyramid_slew60.toml. Each header is
read for declarations outside an ``extern "C"`` block, and tests/c/cxx_program.c, a program in the common
part of C99 and C++20 that uses every header (the bindings, the MPC's table and plan arrays), is built by
g++ as C++ (which refuses a header that gives one of those objects C++ linkage: the program declares them
again with C linkage) against the objects gcc compiled, and by gcc as C: both print the same numbers (the
same code: 17 significant digits, exactly), the C++ one reads the ground plan vscmg codegen carries (its
SHA-256 is the manifest's) and starts from it. g++ alone would link the old headers (the Itanium ABI
names a variable the same in either linkage); a compiler of the MSVC ABI would not.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from vscmg.codegen import compiler_available
from vscmg.codegen.build import find_compiler
from vscmg.codegen.functions import C_DIR
from vscmg.codegen.mpc import MpcPlan

from codegen_support import ROOT, STRICT, STRICT_GENERATED, run_checked
from mpc_codegen_support import parse_harness, plan_scenario_text, small_scenario


def find_cxx() -> str | None:
    """The C++ compiler: $CXX if set, else g++, else c++; None when none is found."""
    env = os.environ.get("CXX")
    for cand in ([env] if env else ["g++", "c++"]):
        path = shutil.which(cand)
        if path:
            return path
    return None


pytestmark = pytest.mark.skipif(not compiler_available() or find_cxx() is None, reason="needs a C and a C++ compiler")

PROGRAM = ROOT / "tests" / "c" / "cxx_program.c"
CXX_STRICT = ["-std=c++20", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
UNITS = {"mpc": ("vscmg_mpc", "vscmg_api_mpc"), "plan": ("vscmg_mpc", "vscmg_api_mpc"),
         "control": ("vscmg_api_control",)}
WITH = {"mpc": "-DWITH_MPC", "plan": "-DWITH_MPC", "control": "-DWITH_CONTROL"}


def _scenario(case: str, base: Path) -> Path:
    if case == "mpc":
        return small_scenario(base)
    if case == "plan":
        scn = base / "plan.toml"
        scn.write_text(plan_scenario_text(base, "exact", '"slew"'))
        return scn
    return ROOT / "examples" / "control" / "pyramid_slew60.toml"


def _compile_all(jobs: list[list[str]], cwd: Path) -> None:
    """The compiler commands, two at a time."""
    for i in range(0, len(jobs), 2):
        procs = [subprocess.Popen(j, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
                 for j in jobs[i:i + 2]]
        for j, p in zip(jobs[i:i + 2], procs):
            out, _ = p.communicate()
            assert p.returncode == 0, f"{' '.join(j)}\n{out}"


@pytest.fixture(scope="module", params=sorted(UNITS))
def generated(request, tmp_path_factory):
    """(case, the folder vscmg codegen wrote for its scenario, a folder for the builds)."""
    from vscmg.cli.main import main

    case = request.param
    base = tmp_path_factory.mktemp(f"cxx-{case}")
    gen = base / "gen"
    assert main(["codegen", str(_scenario(case, base)), "-o", str(gen), "--no-jacobians"]) == 0
    return case, gen, base


@pytest.fixture(scope="module")
def built(generated):
    """(case, the generated folder, the C++ program's output, the C program's output)."""
    case, gen, base = generated
    cc, cxx = find_compiler(), find_cxx()
    stems = ("vscmg", "vscmg_api", *UNITS[case])
    objs = [base / f"{s}.o" for s in stems]
    _compile_all([[cc, *(STRICT_GENERATED if s in ("vscmg", "vscmg_mpc") else STRICT), "-O0", f"-I{gen}", "-c",
                   str(gen / f"{s}.c"), "-o", str(o)] for s, o in zip(stems, objs)], base)
    _compile_all([[cxx, *CXX_STRICT, "-O0", "-x", "c++", WITH[case], f"-I{gen}", "-c", str(PROGRAM), "-o",
                   str(base / "program_cxx.o")],
                  [cc, *STRICT, "-O0", WITH[case], f"-I{gen}", "-c", str(PROGRAM), "-o", str(base / "program_c.o")]],
                 base)
    run_checked([cxx, str(base / "program_cxx.o"), *map(str, objs), "-o", str(base / "program_cxx"), "-lm"])
    run_checked([cc, str(base / "program_c.o"), *map(str, objs), "-o", str(base / "program_c"), "-lm"])
    return case, gen, run_checked([str(base / "program_cxx")]).stdout, run_checked([str(base / "program_c")]).stdout


def _outside_c_linkage(text: str) -> list[str]:
    """The declarations of a header outside its ``extern "C"`` blocks (comments and preprocessor lines
    taken out, the rest split at the semicolons outside braces), that are neither ``static`` nor
    ``typedef``: what a C++ compiler would give C++ linkage."""
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r"//[^\n]*", " ", text)
    lines, inside, out = text.replace("\\\n", " ").splitlines(), False, []
    for line in lines:
        s = line.strip()
        if s.startswith("#"):
            continue
        if s == 'extern "C" {':
            inside = True
            continue
        if inside and s == "}":
            inside = False
            continue
        if not inside:
            out.append(s)
    decls, depth, cur = [], 0, ""
    for ch in " ".join(out):
        depth += {"{": 1, "}": -1}.get(ch, 0)
        cur += ch
        if ch == ";" and depth == 0:
            decls.append(cur.strip())
            cur = ""
    return [d for d in decls if not d.startswith(("static ", "typedef "))]


def test_the_scan_finds_a_declaration_outside_extern_c():
    """The check below, on a header that declares an object after the extern "C" block closes."""
    text = ('#ifdef __cplusplus\nextern "C" {\n#endif\nint f(void);\n#ifdef __cplusplus\n} /* extern "C" */\n#endif\n'
            "static const int s = 1;\ntypedef struct { int a; } t;\nextern const int table[3];\n")
    assert _outside_c_linkage(text) == ["extern const int table[3];"]


def test_every_header_declares_with_c_linkage(generated):
    """No header of the folder (generated or hand-written) declares an object or function outside an
    extern "C" block."""
    _, gen, _ = generated
    headers = sorted(gen.glob("*.h"))
    assert {h.name for h in headers} >= {"vscmg.h", "vscmg_api.h"}
    for h in headers:
        assert _outside_c_linkage(h.read_text()) == [], h.name


def test_the_hand_written_headers_declare_with_c_linkage():
    for h in sorted(C_DIR.glob("*.h")):
        assert _outside_c_linkage(h.read_text()) == [], h.name


def _msvc_cxx() -> list[str] | None:
    """A C++ compiler for the MSVC ABI: clang++, else the clang inside ziglang (the embedded extra)."""
    import importlib.util
    import sys

    if shutil.which("clang++"):
        return [shutil.which("clang++"), "--target=x86_64-pc-windows-msvc"]
    return [sys.executable, "-m", "ziglang", "c++", "-target", "x86_64-windows-msvc"] if importlib.util.find_spec(
        "ziglang") else None


FUNCTIONS = {"mpc": ("vscmg_mpc_step", "vscmg_mpc_warm_up", "vscmg_api_mpc_step", "vscmg_api_mpc_init_plan"),
             "control": ("vscmg_fsw_chain", "vscmg_control_period", "vscmg_api_control_step")}


@pytest.mark.skipif(_msvc_cxx() is None, reason="needs clang++ or ziglang")
def test_the_msvc_abi_names_them_as_c(generated):
    """A compiler of the MSVC ABI (clang++ for x86_64-pc-windows-msvc; compile only) names a C++ variable
    or function otherwise than C (?vscmg_mpc_state_index@@3QBHB): a program referring to every object
    the headers declare (found in them: the MPC's table and plan arrays) and to functions of each unit
    refers to each by its C name, and to nothing by a C++ one."""
    case, gen, base = generated
    headers = sorted(gen.glob("*.h"))
    objects = sorted({m for h in headers for m in re.findall(r"\bextern\s+const\s+\w+\s+(\w+)\s*\[", h.read_text())})
    assert bool(objects) == (case != "control")
    assert ("vscmg_mpc_plan_Y" in objects) == (case == "plan")
    functions = ("vscmg_rk4_run", "vscmg_rk4_step", "vscmg_api_step", *FUNCTIONS["control" if case == "control" else "mpc"])
    includes = ["vscmg_api.h", "vscmg.h"] + (["vscmg_api_control.h"] if case == "control" else
                                              ["vscmg_api_mpc.h", "vscmg_mpc.h"])
    probe = base / "probe.cpp"
    probe.write_text("".join(f'#include "{h}"\n' for h in includes)
                     + "extern void (*const functions[])() = {\n"
                     + "".join(f"    reinterpret_cast<void (*)()>(&{f}),\n" for f in functions) + "};\n"
                     + "extern const void *const objects[] = {\n"
                     + "".join(f"    static_cast<const void *>({o}),\n" for o in objects) + "    nullptr};\n")
    asm = base / "probe.s"
    run_checked([*_msvc_cxx(), "-std=c++20", "-Wall", "-Werror", f"-I{gen}", "-S", "-o", str(asm), str(probe)])
    text = asm.read_text()
    for name in (*functions, *objects):
        assert re.search(rf"(?<![\w?@]){name}(?![\w@])", text), name
        assert not re.search(rf"\?{name}@@", text), name


def test_a_cxx_program_links_and_computes_what_the_c_one_does(built):
    """The C++ build links and prints exactly what the C build of the same program prints: the scenario's
    first RK4 step (the generated runner and the API's step agree), the closed loop's first period, the
    MPC's table (each prediction state at the model state of its name) and its first call, started from
    the ground plan when the folder carries one (the arrays whose digest the manifest records: the
    numbers vscmg codegen wrote, read through the C++ program's declarations), else from the warm-up."""
    case, gen, cxx_out, c_out = built
    assert cxx_out == c_out
    got = parse_harness(cxx_out)
    x1 = got["run"]
    assert np.all(np.isfinite(x1)) and np.abs(x1).max() > 0
    assert np.array_equal(got["step"], x1)  # x + dx once: the compensated sum adds nothing on the first step
    manifest = json.loads((gen / "vscmg_manifest.json").read_text())
    if case == "control":
        assert np.linalg.norm(got["control"]) <= 1.0 and "state_index" not in got  # an MRP error, |sigma_BR| <= 1
        return
    state, mpc = manifest["state"], manifest["mpc"]
    for g, ps in mpc["groups"].items():
        assert [state[int(got["state_index"][p])] for p in ps] == [f"{g}[{j}]" for j in range(len(ps))], g
    assert got["status"][0] in (0, 1) and np.all(np.isfinite(got["u"]))
    if case == "mpc":
        assert got["start"][0] == 0 and "ground" not in got and "plan" not in mpc
        return
    assert got["start"][0] == 1
    nx, nu, N, ny = mpc["sizes"]["nx"], mpc["sizes"]["nu"], mpc["sizes"]["N"], mpc["ny"]
    g = got["ground"]
    nX, nU = nx * (N + 1), nu * N
    assert g.size == nX + nU + ny * (N + 1) and ny > 0
    plan = MpcPlan(g[:nX].reshape((nx, N + 1), order="F"), g[nX:nX + nU].reshape((nu, N), order="F"),
                   g[nX + nU:].reshape((ny, N + 1), order="F"), "slew", 0.0)
    assert plan.digest() == mpc["plan"]["sha256"]
    assert np.array_equal(got["plan"], g)
