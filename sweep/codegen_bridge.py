"""The seam between sweeps and :mod:`vscmg.codegen`: compile once on the client, ship, load on workers.

The client builds each shape's library with :func:`vscmg.codegen.build_library` (found in the cache
when it is already there). The library is built portable (no ``-march=native``), so it can be shipped
to a worker on another machine of the same platform, and without the Jacobians (a simulation does not
call them). What is shipped is the library and its ``build.json``: a worker writes them into its own
cache folder and loads them with :func:`vscmg.codegen.load_library`. It needs no compiler.
"""

from __future__ import annotations

import json
from pathlib import Path

from vscmg.model.build import Model

BUILD_OPTIONS = {"opt": "-O2", "jacobians": False, "native": False}


def compile_and_collect(symbolic: Model, cache_dir) -> tuple[Model, dict, bool]:
    """(compiled model, files to ship: path in a cache folder -> bytes, whether it was compiled now)."""
    from vscmg.codegen import build_library, load_library

    build = build_library(symbolic, cache_dir, BUILD_OPTIONS["opt"], jacobians=BUILD_OPTIONS["jacobians"],
                          native=BUILD_OPTIONS["native"])
    folder = build.directory.name
    files = {f"{folder}/build.json": (build.directory / "build.json").read_bytes(),
             f"{folder}/{build.library.name}": build.library.read_bytes()}
    return load_library(symbolic, build), files, not build.reused


def load_shipped(symbolic: Model, files: dict, cache_dir) -> Model:
    """The compiled model from shipped files (written into ``cache_dir`` if they are not there yet)."""
    from vscmg.codegen import Build, load_library

    from .modelcache import install_files

    if cache_dir is None:
        import tempfile

        cache_dir = Path(tempfile.gettempdir()) / "vscmg-sweep-models"
    install_files(files, cache_dir)
    record = next(k for k in files if k.endswith("/build.json"))
    folder = Path(cache_dir) / Path(record).parent
    manifest = json.loads((folder / "build.json").read_text())
    if not folder.name.startswith(symbolic.hash):
        raise RuntimeError(f"shipped library {folder.name} is not of model {symbolic.hash}")
    build = Build(folder, folder / manifest["build"]["library"], manifest, manifest["build"]["key"], True)
    return load_library(symbolic, build)
