"""`vscmg codegen --name`: a name whose NAME.h would shadow a C standard header (the example builds put
the output folder on the include path), or that the project itself uses, is refused: exit 2, one line
naming --name, nothing written."""

from __future__ import annotations

import subprocess

import pytest

from cli_support import assert_refused, run_main
from conftest import scenario_path

from vscmg.codegen import compiler_available
from vscmg.codegen.functions import RESERVED_NAMES, STANDARD_HEADERS, check_name

C99_C11_HEADERS = ("assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal stdarg "
                   "stdbool stddef stdint stdio stdlib string tgmath time wchar wctype "  # C99
                   "stdalign stdatomic stdnoreturn threads uchar").split()  # C11


@pytest.mark.parametrize("header", C99_C11_HEADERS)
def test_every_c99_and_c11_header_name_is_refused(header):
    with pytest.raises(ValueError, match="shadows the C standard header"):
        check_name(header)
    with pytest.raises(ValueError, match="shadows"):
        check_name(header.capitalize())  # case-insensitive file systems


def test_the_list_holds_every_c99_and_c11_header():
    assert set(C99_C11_HEADERS) <= STANDARD_HEADERS


@pytest.mark.parametrize("name", sorted(RESERVED_NAMES) + ["vscmg_api", "vscmg_api_control", "vscmg_harness",
                                                         "Main", "VSCMG_EXAMPLE_UTIL"])
def test_the_project_s_own_names_are_refused(name):
    with pytest.raises(ValueError):
        check_name(name)


@pytest.mark.parametrize("name", ["mysc", "mathlib", "stdio2", "my_math", "vscmg"])
def test_other_names_are_taken(name):
    check_name(name)


@pytest.mark.parametrize("name", ["math", "stdio", "stddef", "Math"])
def test_codegen_refuses_a_standard_header_name_before_writing(tmp_path, name):
    out = tmp_path / "out"
    status, stdout, err = run_main(["codegen", str(scenario_path("balanced_wheels")), "-o", str(out), "--name", name])
    assert_refused(status, stdout, err, "--name", repr(name), "standard header")
    assert not out.exists()


@pytest.mark.skipif(not compiler_available(), reason="needs a C compiler")
def test_a_header_on_the_include_path_shadows_the_standard_one(tmp_path):
    """Why the names are refused: with the output folder on the include path, as the example builds put
    it, ``#include <math.h>`` finds the folder's math.h first."""
    from vscmg.codegen.build import find_compiler

    (tmp_path / "math.h").write_text('#error "the generated math.h shadows <math.h>"\n')
    (tmp_path / "use.c").write_text("#include <math.h>\ndouble f(double x) { return sqrt(x); }\n")
    res = subprocess.run([find_compiler(), "-I", str(tmp_path), "-c", str(tmp_path / "use.c"), "-o",
                          str(tmp_path / "use.o")], capture_output=True, text=True)
    assert res.returncode != 0 and "shadows" in res.stderr
