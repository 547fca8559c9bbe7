"""Compile a set of casadi Functions into one cached shared library and load them back (``external``).

The slew's interval Functions are not the model's Functions (those are ``vscmg.codegen``'s business),
so they get this small builder, on the same cache root, compiler and flags as ``vscmg.codegen``:

* generate: one C file from ``casadi.CodeGenerator`` (pure: the text is made in memory);
* build: the key is a digest of that text, the flags, the compiler and its version and the casadi
  version; the library is compiled in a fresh folder and renamed into ``<cache>/ocp/<name>-<key>/``
  when complete, so an interrupted or concurrent build leaves nothing half-written behind;
* load: every Function by name with ``casadi.external``, with the same input and output names.

A ``build.json`` beside the library records what was built and how long it took; a second call with
the same Functions finds it and compiles nothing (:attr:`Library.reused`).
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import casadi as cs

from vscmg.codegen.build import (CompileError, CompilerNotFound, cache_root, compiler_version, find_compiler,
                                 library_flags, native_arch)

FORMAT_VERSION = 1


@dataclass(frozen=True)
class Library:
    """A compiled library of Functions, loaded."""

    directory: Path
    functions: dict[str, cs.Function]
    record: dict
    reused: bool  # found in the cache: nothing was compiled
    seconds: float  # time spent generating and compiling (0 when reused; loading is not counted)


def source_of(functions: Sequence[cs.Function], name: str) -> str:
    """The C text of ``functions`` in one file (nothing is written)."""
    cg = cs.CodeGenerator(f"{name}.c", {"with_header": False})
    for fn in functions:
        cg.add(fn)
    return cg.dump()


def compile_functions(functions: Sequence[cs.Function], name: str, cache_dir=None, opt: str = "-O2",
                      native: bool = True, notice: Callable[[str], None] | None = None) -> Library:
    """``functions`` compiled into ``lib<name>.so`` (or found in the cache) and loaded by name.

    ``notice(message)`` is called before a compile starts (not when the cache has the library).
    """
    cc = find_compiler()
    if cc is None:
        raise CompilerNotFound("no C compiler found: set CC or install gcc")
    flags = library_flags(opt, native, cc)
    t0 = time.perf_counter()
    src = source_of(functions, name)
    record = {"name": name, "functions": [f.name() for f in functions], "flags": flags, "cc": cc,
              "cc_version": compiler_version(cc), "march": native_arch(cc) if "-march=native" in flags else None,
              "casadi": cs.__version__, "format": FORMAT_VERSION,
              "source_sha256": hashlib.sha256(src.encode()).hexdigest()}
    key = hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()[:16]
    root = cache_root(cache_dir) / "ocp"
    final = root / f"{name}-{key}"
    reused = (final / "build.json").is_file() and (final / f"lib{name}.so").is_file()
    seconds = 0.0
    if not reused:
        if notice is not None:
            notice(f"compiling {', '.join(f.name() for f in functions)} at {opt} (once: cached in {final})")
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=root))
        try:
            (tmp / f"{name}.c").write_text(src)
            cmd = [cc, *flags, "-shared", "-o", f"lib{name}.so", f"{name}.c", "-lm"]
            res = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
            if res.returncode != 0:
                tail = "\n".join((res.stderr or res.stdout).splitlines()[-30:])
                raise CompileError(f"{' '.join(cmd)} failed (exit {res.returncode}):\n{tail}")
            seconds = time.perf_counter() - t0
            record["seconds_compile"] = seconds
            (tmp / "build.json").write_text(json.dumps(record, indent=1) + "\n")
            try:
                tmp.rename(final)
            except OSError:  # a concurrent build of the same key finished first: use it
                shutil.rmtree(tmp, ignore_errors=True)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    lib = str(final / f"lib{name}.so")
    loaded = {}
    for fn in functions:
        ext = cs.external(fn.name(), lib)
        if ext.name_in() != fn.name_in() or ext.name_out() != fn.name_out():
            raise CompileError(f"{lib}: {fn.name()} does not match its symbolic Function")
        loaded[fn.name()] = ext
    record = json.loads((final / "build.json").read_text())
    return Library(final, loaded, record, reused, seconds)
