"""Embeddable C from the model: generate, compile into a cached library, load back as casadi Functions.

* :func:`generate` writes ``<name>.c``, ``<name>.h``, ``<name>_manifest.json`` and the hand-written C
  API (``vscmg_api.[ch]``) to a folder (``vscmg codegen`` on the command line).
* :func:`compile_model` returns the same :class:`~vscmg.model.build.Model` running on compiled code,
  cached under $VSCMG_CACHE_DIR (else $XDG_CACHE_HOME/vscmg, else ~/.cache/vscmg); :func:`compiler_available`
  says whether a C compiler is there. :func:`compile_functions` does the same for any casadi Functions
  (the slew's); both use the one cache of :mod:`.cache`.
* :class:`Backend` and :func:`resolve_backend`: where every consumer runs the model (compiled C or the
  CasADi virtual machine).

See docs/embedding.md.
"""

from .backend import Backend, resolve_backend
from .build import (Build, CompileError, CompilerNotFound, Library, build_library, compile_functions, compile_model,
                    compiler_available, load_library, measure)
from .cache import CacheError, cache_root
from .functions import C_DIR, JACOBIAN, generated_functions, xdot_jacobian
from .generate import generate

__all__ = ["Backend", "Build", "C_DIR", "CacheError", "CompileError", "CompilerNotFound", "JACOBIAN", "Library",
           "build_library", "cache_root", "compile_functions", "compile_model", "compiler_available", "generate",
           "generated_functions", "load_library", "measure", "resolve_backend", "xdot_jacobian"]
