"""The slew example script runs and prints what it promises."""

from __future__ import annotations

import subprocess
import sys

import pytest

from vscmg.codegen import compiler_available

from ocp_common import ROOT


@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
def test_slew_example(tmp_path):
    p = subprocess.run([sys.executable, str(ROOT / "examples" / "slew_pyramid.py"), str(tmp_path)],
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr
    assert "status: Solve_Succeeded" in p.stdout
    assert "NLPs built so far: 1" in p.stdout
    err = float(p.stdout.split("replay: final attitude error")[1].split()[0])
    assert err < 1e-4
    assert (tmp_path / "slew_pyramid.png").stat().st_size > 50000
