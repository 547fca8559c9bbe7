"""Embeddable C from the model: generate, compile into a cached library, load back as casadi Functions.

* :func:`generate` writes ``<name>.c``, ``<name>.h``, ``<name>_manifest.json`` and the hand-written C
  API (``vscmg_api.[ch]``) to a folder (``vscmg codegen`` on the command line).
* :func:`compile_model` returns the same :class:`~vscmg.model.build.Model` running on compiled code,
  cached under $VSCMG_CACHE_DIR (default ~/.cache/vscmg); :func:`compiler_available` says whether
  a C compiler is there.

See docs/embedding.md.
"""

from .build import (Build, CompileError, CompilerNotFound, build_library, cache_root, compile_model,
                    compiler_available, load_library, measure)
from .functions import JACOBIAN, generated_functions, xdot_jacobian
from .generate import C_DIR, generate

__all__ = ["Build", "C_DIR", "CompileError", "CompilerNotFound", "JACOBIAN", "build_library", "cache_root",
           "compile_model", "compiler_available", "generate", "generated_functions", "load_library",
           "measure", "xdot_jacobian"]
