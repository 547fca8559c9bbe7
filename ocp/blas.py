"""The BLAS under IPOPT's linear solver on one thread: the same bits on every machine.

IPOPT factorises its KKT systems with MUMPS, whose dense kernels call the OpenBLAS that CasADi's wheel
bundles (``libcasadi-tp-openblas``). OpenBLAS starts one thread per core (or what OMP_NUM_THREADS /
OPENBLAS_NUM_THREADS say when it loads), and its result depends on the thread count in the last bits:
a slew solved on a 2-core laptop and on a Dask worker (which starts with OMP_NUM_THREADS=1) then
differ by 1e-16 in the objective after 158 IPOPT iterations. One thread makes a solve's numbers a
function of the problem alone, and costs nothing here (the fronts of these KKT systems are too small
for threads: 1.18 against 1.16 CPU s for the reference slew). A CasADi built against another BLAS
(no bundled OpenBLAS) is left as it is.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import casadi as cs

BUNDLED = "libcasadi-tp-openblas.so.0"


def single_threaded_blas() -> bool:
    """Set CasADi's bundled OpenBLAS to one thread (idempotent); False when there is none to set."""
    path = Path(cs.__file__).resolve().parent / BUNDLED
    if not path.is_file():
        return False
    try:
        lib = ctypes.CDLL(str(path))
        if lib.openblas_get_num_threads() != 1:
            lib.openblas_set_num_threads(1)
    except (OSError, AttributeError):  # not loadable here, or an OpenBLAS without the call
        return False
    return True
