"""The layers of docs/architecture.md hold: no package imports one above it, or one beside it.

    model  <-  control  <-  codegen  <-  sim, ocp, verify  <-  sweep, cli
                                          (oracle: model and control only; tests and benchmarks use it)

Every ``import`` and ``from ... import`` of every module (also those inside functions, which run only
on some paths) is read with ``ast``; nothing is imported. A module's layer is its package's, but for
the sub-commands (``<package>/cli.py``), which live beside what they drive and are registered by
``vscmg.cli.main``: they are the command line's, and nothing but the command line may import them.
The packages are those pyproject.toml installs, so a new package without a layer fails here.
Inside a package the modules import each other without a cycle (a lazy import inside a function
that closes a loop counts too: it hides the cycle rather than breaking it); a package's own
``__init__`` is its front door and is left out of the graph.
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

LAYERS = {
    "vscmg": 0,  # the root package: the version
    "model": 0,  # parameters, input files, the symbolic model
    "control": 1,  # the flight software's laws as CasADi Functions of the model's quantities
    "codegen": 2,  # generated C, the one build cache, backends
    "sim": 3, "ocp": 3, "verify": 3,  # consumers of the model (compiled or not)
    "mpc": 4,  # the onboard MPC: the slew's problem (ocp) flown in the loop (sim)
    "sweep": 5, "cli": 5,  # many runs; the command line
}
ORACLE = "oracle"
ORACLE_MAY_IMPORT = {"vscmg", "model", "control"}  # Basilisk's side of the comparison; never imported by the toolkit


def packages() -> dict[str, Path]:
    """Top-level vscmg packages (``vscmg.<name>``) and their folders, from pyproject.toml."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    dirs = cfg["tool"]["setuptools"]["package-dir"]
    out = {}
    for name, folder in dirs.items():
        parts = name.split(".")
        if len(parts) == 1:
            out["vscmg"] = ROOT / folder
        elif len(parts) == 2:
            out[parts[1]] = ROOT / folder
    return out


def _package_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "vscmg":
        return None
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS | {ORACLE: 0} else "vscmg"


def imports(path: Path, package: str, folder: Path) -> list[tuple[int, str]]:
    """(line, vscmg module) of every import in ``path``, a module of ``vscmg.<package>`` in ``folder``
    (relative imports resolved)."""
    tree = ast.parse(path.read_text(), str(path))
    here = ["vscmg"] if package == "vscmg" else ["vscmg", package]
    rel = path.relative_to(folder).with_suffix("").parts[:-1]
    base = here + list(rel)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "vscmg"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                target = base[: len(base) - (node.level - 1)] + ([node.module] if node.module else [])
                out.append((node.lineno, ".".join(target)))
            elif node.module and node.module.split(".")[0] == "vscmg":
                out.append((node.lineno, node.module))
    return out


def _layer_of_module(package: str, path: Path) -> tuple[str, int | None]:
    """(the package whose rules a module follows, its layer): sub-commands follow the command line's."""
    if path.name == "cli.py" and package not in ("vscmg", "cli"):
        return "cli", LAYERS["cli"]
    return package, LAYERS.get(package)


def violations(pkgs: dict[str, Path]) -> list[str]:
    bad = []
    for package, folder in sorted(pkgs.items()):
        files = [folder / "__init__.py"] if package == "vscmg" else sorted(folder.rglob("*.py"))
        for path in files:
            owner, layer = _layer_of_module(package, path)
            where = str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path)
            for line, module in imports(path, package, folder):
                target = _package_of(module)
                if target is None or target == package or target == owner:
                    continue
                if owner == ORACLE:
                    if target not in ORACLE_MAY_IMPORT:
                        bad.append(f"{where}:{line}: the oracle imports {module}")
                    continue
                if target == ORACLE:
                    bad.append(f"{where}:{line}: {module} is for tests and benchmarks only")
                    continue
                mod_parts = module.split(".")
                if target != "cli" and len(mod_parts) > 2 and mod_parts[2] == "cli" and owner != "cli":
                    bad.append(f"{where}:{line}: imports the sub-command {module}")
                    continue
                if target == "vscmg":
                    continue  # the root (the version) is below everything
                if LAYERS[target] >= layer:
                    bad.append(f"{where}:{line}: {owner} (layer {layer}) imports {module} (layer {LAYERS[target]})")
    return bad


def _module_names(package: str, folder: Path) -> dict[str, Path]:
    out = {}
    for path in sorted(folder.rglob("*.py")):
        rel = [p for p in path.relative_to(folder).with_suffix("").parts if p != "__init__"]
        out[".".join(["vscmg", package, *rel])] = path
    return out


def module_graph(package: str, folder: Path) -> dict[str, set[str]]:
    """Module -> the modules of the same package it imports (anywhere in its text), ``__init__`` left out."""
    names = _module_names(package, folder)
    graph = {}
    for name, path in names.items():
        if path.name == "__init__.py":
            continue
        base = name.split(".")[:-1]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom):
                parts = base[: len(base) - node.level + 1] if node.level else []
                target = ".".join(parts + ([node.module] if node.module else []))
                for alias in node.names:
                    deps.add(f"{target}.{alias.name}" if f"{target}.{alias.name}" in names else target)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
        graph[name] = {d for d in deps if d in names and d != name and names[d].name != "__init__.py"}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm, iterative)."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_every_package_has_a_layer():
    missing = sorted(set(packages()) - set(LAYERS) - {ORACLE})
    assert not missing, f"packages without a layer in docs/architecture.md and {Path(__file__).name}: {missing}"


def test_no_package_imports_a_higher_or_a_sibling_layer():
    bad = violations(packages())
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("package, source, expected", [
    ("model", "from vscmg.sim.simulator import Simulator\n", "model (layer 0) imports vscmg.sim.simulator"),
    ("codegen", "def f():\n    from vscmg.ocp import MultipleShooting\n", "codegen (layer 2) imports vscmg.ocp"),
    ("ocp", "from ..sim import run\n", "ocp (layer 3) imports vscmg.sim"),
    ("control", "import vscmg.codegen.build\n", "control (layer 1) imports vscmg.codegen.build"),
    ("sim", "from vscmg.oracle.basilisk import run\n", "for tests and benchmarks only"),
    ("sweep", "from vscmg.ocp.cli import main\n", "imports the sub-command vscmg.ocp.cli"),
])
def test_the_check_finds_a_wrong_import(tmp_path, package, source, expected):
    """The check fails on each kind of wrong import (a module written into a copy of one package)."""
    pkgs = dict(packages())
    folder = tmp_path / package
    folder.mkdir()
    (folder / "__init__.py").write_text("")
    (folder / "wrong.py").write_text(source)
    pkgs[package] = folder
    found = [v for v in violations(pkgs) if "wrong.py" in v]
    assert len(found) == 1 and expected in found[0], found


def test_no_import_cycle_inside_a_package():
    found = {package: cycles(module_graph(package, folder)) for package, folder in packages().items()
             if package != "vscmg"}
    bad = [f"{package}: {' <-> '.join(c)}" for package, cs in found.items() for c in cs]
    assert not bad, "\n".join(bad)


def test_the_check_finds_a_lazy_import_cycle(tmp_path):
    """Three modules in a ring, the last edge a lazy import inside a function: one cycle of three."""
    folder = tmp_path / "sim"
    folder.mkdir()
    (folder / "__init__.py").write_text("from .a import f\n")
    (folder / "a.py").write_text("from . import b\n")
    (folder / "b.py").write_text("from vscmg.sim.c import g\n")
    (folder / "c.py").write_text("def g():\n    from .a import f\n")
    (folder / "d.py").write_text("from . import a\n")  # on the way in, not on the ring
    assert cycles(module_graph("sim", folder)) == [["vscmg.sim.a", "vscmg.sim.b", "vscmg.sim.c"]]
