"""A slew's numbers are a function of the problem alone: not of the BLAS thread count under IPOPT's
linear solver (MUMPS on CasADi's bundled OpenBLAS, ocp/blas.py), which differs between a laptop, a
CI runner and a Dask worker (started with OMP_NUM_THREADS=1)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from vscmg.ocp.blas import single_threaded_blas

from conftest import ROOT

SOLVE = """
import json
from vscmg.ocp import MultipleShooting, load_problem, problem_from_dict
from vscmg.model.scenario import read_toml
source, data = read_toml({path!r})
data["slew"].update(intervals=20, steps_per_interval=1)
sol = MultipleShooting("casadi").solve(problem_from_dict(data, source), starts=1, progress=False)
print(json.dumps([sol.objective.hex(), sol.iterations, [float(v).hex() for v in sol.w[:50]]]))
"""


def _solve(threads: str) -> list:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": threads, "OMP_NUM_THREADS": threads}
    code = SOLVE.format(path=str(ROOT / "examples" / "problems" / "slew_pyramid.toml"))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_same_bits_whatever_the_blas_threads():
    """A coarse reference slew (20 intervals, 158 IPOPT iterations) started with OpenBLAS on 2 threads
    and on 1: before the BLAS was pinned to one thread their objectives differed by 4e-16 relative."""
    assert single_threaded_blas(), "CasADi's wheel bundles OpenBLAS (libcasadi-tp-openblas)"
    two, one = _solve("2"), _solve("1")
    assert two == one
