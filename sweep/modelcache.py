"""One model per shape for a whole sweep: built (and compiled) once by the client, loaded once per worker.

The client builds the parameter-vector model (``ParamMode.VECTOR``) of every shape the sweep needs and,
on the compiled backend, compiles it once with :func:`vscmg.codegen.build_library`, portable (no
``-march=native``, so it runs on a worker on another machine of the same platform) and without the
Jacobians (a simulation does not call them). What it hands the workers is a :class:`ModelSpec`: the
shape, the model's hash and, when compiled, the cache entry's files (its ``build.json`` and library),
so a worker needs neither a compiler nor a shared folder. A worker rebuilds the symbolic model (a few
tens of milliseconds; it must hash the same, or the worker runs another vscmg than the client and
refuses), puts the shipped entry into its own cache folder and loads it once the cache has verified
it (:func:`vscmg.codegen.cache.check`).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from vscmg.codegen import Backend, Build, build_library, load_library
from vscmg.codegen.cache import entry_files, install, lookup
from vscmg.model.build import Model, build_model
from vscmg.model.params import ParamMode, Spacecraft

BUILD_OPTIONS = {"opt": "-O2", "jacobians": False, "native": False}
"""How the client builds a shape's library: -O2, no Jacobians, portable."""


@dataclass(frozen=True)
class ModelSpec:
    shape_key: str
    backend: Backend  # COMPILED | CASADI
    hash: str  # the symbolic parameter-vector model's hash
    files: dict = field(default_factory=dict, repr=False)  # compiled library: path in the cache -> bytes
    key: str = ""  # compiled: the library's cache key (its entry is <hash>-<key>)


@dataclass(frozen=True)
class Prepared:
    """What :func:`prepare` made for one shape: what to ship, the client's model, and whether a library
    was asked for (``compile_call``) and really compiled (``compiled``, False on a cache hit)."""

    spec: ModelSpec
    model: Model
    compile_call: bool
    compiled: bool


def prepare(sc: Spacecraft, backend: Backend, cache_dir=None) -> Prepared:
    """The client's one build (and compile) for ``sc``'s shape."""
    symbolic = build_model(sc, ParamMode.VECTOR)
    if backend is not Backend.COMPILED:
        return Prepared(ModelSpec(sc.shape.key, Backend.CASADI, symbolic.hash), symbolic, False, False)
    build = build_library(symbolic, cache_dir, BUILD_OPTIONS["opt"], jacobians=BUILD_OPTIONS["jacobians"],
                          native=BUILD_OPTIONS["native"])
    spec = ModelSpec(sc.shape.key, Backend.COMPILED, symbolic.hash, entry_files(build.directory), build.key)
    return Prepared(spec, load_library(symbolic, build), True, not build.reused)


def load_model(sc: Spacecraft, spec: ModelSpec | None, cache_dir=None) -> Model:
    """A worker's model for ``sc``'s shape (once per process and shape)."""
    symbolic = build_model(sc, ParamMode.VECTOR)
    if spec is not None and spec.hash != symbolic.hash:
        raise RuntimeError(f"model {spec.shape_key}: this worker builds hash {symbolic.hash}, the client "
                           f"{spec.hash} (different vscmg versions?)")
    if spec is None or spec.backend is not Backend.COMPILED:
        return symbolic
    return load_shipped(symbolic, spec, cache_dir)


def load_shipped(symbolic: Model, spec: ModelSpec, cache_dir) -> Model:
    """The compiled model from a spec's shipped entry files (put into ``cache_dir`` if they are not
    there yet), found by the cache's own lookup of the model's hash and the library's key."""
    root = Path(cache_dir) if cache_dir is not None else Path(tempfile.gettempdir()) / "vscmg-sweep-models"
    install(spec.files, root)
    return load_library(symbolic, Build.of(lookup(root, symbolic.hash, spec.key)))
