"""One model per shape for a whole sweep: built (and compiled) once by the client, loaded once per worker.

The client builds the parameter-vector model (``ParamMode.VECTOR``) of every shape the sweep needs and,
on the compiled backend, compiles it once with :func:`vscmg.codegen.compile_model`. What it hands the
workers is a :class:`ModelSpec`: the shape, the model's hash and, when compiled, the bytes of the
compiled library, so a worker on another machine needs neither a compiler nor a shared folder. A worker
rebuilds the symbolic model (a few tens of milliseconds; it must hash the same, or the worker runs
another vscmg than the client and refuses), writes the shipped library into its own cache folder and
loads it: ``compile_model`` finds it there and does not compile.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from vscmg.model.build import Model, build_model
from vscmg.model.params import ParamMode, Spacecraft

BACKENDS = ("auto", "compiled", "casadi")


@dataclass(frozen=True)
class ModelSpec:
    shape_key: str
    backend: str  # "compiled" | "casadi"
    hash: str  # the symbolic parameter-vector model's hash
    files: dict = field(default_factory=dict, repr=False)  # compiled library: path in the cache -> bytes


class CompileCounter:
    """Counts real compilations (not cache hits) of compile_model calls made through this module."""

    def __init__(self):
        self.calls = 0
        self.compiles = 0


COUNTER = CompileCounter()


def codegen():
    """The codegen package's (compile_model, compiler_available, library_files), or None if not usable."""
    try:
        from vscmg.codegen import compile_model, compiler_available  # noqa: F401
    except ImportError:
        return None
    return compile_model, compiler_available


def resolve_backend(backend: str) -> str:
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}")
    if backend != "auto":
        if backend == "compiled" and codegen() is None:
            raise RuntimeError("the compiled backend needs vscmg.codegen (not available in this install)")
        return backend
    cg = codegen()
    return "compiled" if cg is not None and cg[1]() else "casadi"


def _compile(symbolic: Model, cache_dir) -> tuple[Model, dict, bool]:
    """Compile (or load from the cache) and return (model, library files to ship, compiled now?)."""
    from . import codegen_bridge

    return codegen_bridge.compile_and_collect(symbolic, cache_dir)


def prepare(sc: Spacecraft, backend: str, cache_dir=None) -> tuple[ModelSpec, Model]:
    """The client's one build (and compile) for ``sc``'s shape."""
    symbolic = build_model(sc, ParamMode.VECTOR)
    if backend == "casadi":
        return ModelSpec(sc.shape.key, "casadi", symbolic.hash), symbolic
    COUNTER.calls += 1
    model, files, compiled = _compile(symbolic, cache_dir)
    COUNTER.compiles += int(compiled)
    return ModelSpec(sc.shape.key, "compiled", symbolic.hash, files), model


def load_model(sc: Spacecraft, spec: ModelSpec | None, cache_dir=None) -> Model:
    """A worker's model for ``sc``'s shape (once per process and shape)."""
    symbolic = build_model(sc, ParamMode.VECTOR)
    if spec is None or spec.backend == "casadi":
        if spec is not None and spec.hash != symbolic.hash:
            raise RuntimeError(f"model {spec.shape_key}: this worker builds hash {symbolic.hash}, the client "
                               f"{spec.hash} (different vscmg versions?)")
        return symbolic
    if spec.hash != symbolic.hash:
        raise RuntimeError(f"model {spec.shape_key}: this worker builds hash {symbolic.hash}, the client "
                           f"{spec.hash} (different vscmg versions?)")
    from . import codegen_bridge

    return codegen_bridge.load_shipped(symbolic, spec.files, cache_dir)


def install_files(files: dict, cache_dir) -> None:
    """Write shipped library files into ``cache_dir`` (atomically; skipped when already there)."""
    root = Path(cache_dir)
    for rel, data in files.items():
        p = root / rel
        if p.exists() and p.stat().st_size == len(data):
            continue
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_name(f".{p.name}.{os.getpid()}.part")
        tmp.write_bytes(data)
        os.replace(tmp, p)
