"""Build and load: compile generated C into a cached shared library, load it as casadi Functions.

Three steps, each callable on its own: :func:`vscmg.codegen.generate` writes the C;
:func:`build_library` compiles it into ``<cache>/<model hash>-<key>/`` (or finds it there);
:func:`load_library` loads every function with ``casadi.external`` into a :class:`Model` that consumers
call exactly like the symbolic one. :func:`compile_model` does all three. :func:`compile_functions`
does the same for any set of casadi Functions (a slew's interval Functions, ``<cache>/ocp/``; the
closed loop's FSW blocks, ``<cache>/control/``, keyed on what their C depends on so that a cached run
generates none). Every compiler call goes through :func:`run_compiler`.

Both go through the one cache of :mod:`vscmg.codegen.cache` (key, temporary folder, rename into
place, artefacts verified before loading). The key is a digest of everything that changes the
library: the model hash (or the C text), the generation options, the compiler and its version, the
flags (``-march=native`` resolved to the CPU it names), and the casadi and vscmg versions.

:func:`measure` compiles generated files once more with ``-fstack-usage -fcallgraph-info=su`` to
report the code size (.text) of each object and the deepest stack of one RK4 step through the API
(``vscmg_api_step``).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import re
import shutil
import signal
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import casadi as cs

import vscmg
from vscmg.model.build import Model

from .calls import interruptible
from .cache import Entry, cache_root, cache_root_setting, cached, key_of, sources_digest
from .generate import FORMAT_VERSION, Options, generate

WARNINGS = ("-Wall", "-Wextra", "-Wno-unused-parameter")
"""Warnings of a library build (no -Werror there: a user's compiler may warn more; tests add it)."""
FUNCTIONS_FORMAT = 1
"""Version of the layout of a :func:`compile_functions` entry (part of its key)."""


class CompilerNotFound(RuntimeError):
    """No C compiler: set CC, or install gcc (or any cc)."""


class CompileError(RuntimeError):
    """The compiler failed; the message holds the command and the end of its output."""


@dataclass(frozen=True)
class Build:
    """One compiled model library in the cache."""

    directory: Path
    library: Path
    manifest: dict  # the generation manifest plus "build": flags, compiler, times; "key", "artefacts"
    key: str
    reused: bool  # True: found in the cache, nothing was generated or compiled

    @property
    def functions(self) -> list[dict]:
        return self.manifest["functions"]

    @classmethod
    def of(cls, entry: Entry) -> "Build":
        return cls(entry.directory, entry.path(entry.record["build"]["library"]), entry.record,
                   entry.record["key"], entry.reused)


@dataclass(frozen=True)
class Library:
    """A compiled library of Functions (:func:`compile_functions`), loaded."""

    directory: Path
    functions: dict[str, cs.Function]
    record: dict
    reused: bool  # found in the cache: nothing was compiled
    seconds: float  # time spent generating and compiling (0 when reused; loading is not counted)


def find_compiler() -> str | None:
    """The C compiler: $CC if set (a name or path), else gcc, else cc; None when none is found."""
    env = os.environ.get("CC")
    for cand in ([env] if env else ["gcc", "cc"]):
        path = shutil.which(cand)
        if path:
            return path
    return None


def compiler_available() -> bool:
    """Whether a C compiler is on the PATH (see :func:`find_compiler`)."""
    return find_compiler() is not None


def require_compiler() -> str:
    """The C compiler (see :func:`find_compiler`); :class:`CompilerNotFound` when there is none."""
    cc = find_compiler()
    if cc is None:
        raise CompilerNotFound("no C compiler found: set CC or install gcc")
    return cc


@functools.lru_cache(maxsize=None)
def compiler_version(cc: str) -> str:
    """The first line of `cc --version` (part of every build key)."""
    return run_compiler([cc, "--version"], Path(tempfile.gettempdir())).splitlines()[0].strip()


@functools.lru_cache(maxsize=None)
def native_arch(cc: str) -> str | None:
    """What -march=native means here (e.g. "rocketlake"), or None if the compiler does not take it."""
    try:  # (through run_compiler: gcc runs cc1 for it, with a temporary file a signal would leave behind)
        out = run_compiler([cc, "-march=native", "-Q", "--help=target"], Path(tempfile.gettempdir()))
    except CompileError:
        return None
    m = re.search(r"^\s*-march=\s*(\S+)", out, re.MULTILINE)
    return m.group(1) if m else "native"


@functools.lru_cache(maxsize=None)
def accepts(cc: str, flag: str) -> bool:
    """Whether the compiler takes ``flag`` (compiles an empty file with it)."""
    with tempfile.TemporaryDirectory(prefix="vscmg-probe-") as tmp:
        src = Path(tmp) / "probe.c"
        src.write_text("int vscmg_probe;\n")
        try:
            run_compiler([cc, flag, "-c", str(src), "-o", str(Path(tmp) / "probe.o")], Path(tmp))
        except CompileError:
            return False
        return True


SHARED_LIBRARY_MAGIC = (b"\x7fELF", b"\xcf\xfa\xed\xfe", b"\xce\xfa\xed\xfe")
"""The first bytes of a shared library (ELF; Mach-O 64 and 32 bit)."""
ELF_SHARED = 3  # e_type of an ELF shared object (ET_DYN)


def is_shared_library(path: Path) -> bool:
    """Whether ``path`` is a shared library (not the text -E or -S write, not an object -c writes)."""
    try:
        head = Path(path).read_bytes()[:18]
    except OSError:
        return False
    if head[:4] == b"\x7fELF":
        return len(head) == 18 and int.from_bytes(head[16:18], "little" if head[5] == 1 else "big") == ELF_SHARED
    return head[:4] in SHARED_LIBRARY_MAGIC


@functools.lru_cache(maxsize=None)
def makes_library(cc: str, opt: str) -> bool:
    """Whether a library build with the optimisation flags ``opt`` gives a shared library: each flag can
    be one the compiler takes and the build still make none (-E, -S, -fsyntax-only, -c)."""
    with tempfile.TemporaryDirectory(prefix="vscmg-probe-") as tmp:
        (Path(tmp) / "probe.c").write_text("int vscmg_probe;\n")
        try:
            run_compiler([cc, "-std=c99", *opt.split(), "-fPIC", "-shared", "-o", "libprobe.so", "probe.c"], Path(tmp))
        except CompileError:
            return False
        return is_shared_library(Path(tmp) / "libprobe.so")


def library_flags(opt: str = "-O2", native: bool = True, cc: str | None = None) -> list[str]:
    """Compiler flags of a library build. ``native``: tune for this CPU (-march=native) when possible.

    -std=c99 also keeps -ffp-contract=off (GCC's default in ISO mode): no fused multiply-adds, so the
    compiled code does the symbolic Function's operations in the same order with the same rounding.
    -fno-semantic-interposition lets the compiler inline CasADi's helpers (casadi_sq...) in the shared
    library instead of calling each through the PLT.
    """
    cc = cc or require_compiler()
    flags = ["-std=c99", *opt.split(), *WARNINGS, "-fPIC"]
    if accepts(cc, "-fno-semantic-interposition"):
        flags.append("-fno-semantic-interposition")
    if native and native_arch(cc) is not None:
        flags.append("-march=native")
    return flags


def toolchain(flags: list[str], cc: str) -> dict:
    """The part of every build key that names the compiler and what it is told."""
    return {"flags": flags, "cc": cc, "cc_version": compiler_version(cc),
            "march": native_arch(cc) if "-march=native" in flags else None, "casadi": cs.__version__}


def _library_name(model: Model) -> str:
    # unique per model, so two compiled models loaded in one process never share a symbol name
    return f"vscmg_{model.hash[:8]}"


@functools.lru_cache(maxsize=None)
def generator_digest() -> str:
    """Digest of the code generator's own sources (this package's .py files and the C API), so that a
    changed generator never reuses a library built by an earlier one under the same version number."""
    here = Path(__file__).resolve().parent
    return sources_digest([*here.glob("*.py"), *(here / "c").glob("*.[ch]")])


def build_key(model: Model, flags: list[str], cc: str, opts: Options) -> str:
    return key_of({"model": model.hash, **toolchain(flags, cc), "vscmg": vscmg.__version__,
                   "format": FORMAT_VERSION, "generator": generator_digest(), "options": opts.as_dict()})


_WATCH = ('exec 3<&0; ( read x <&3; kill -KILL 0 ) >/dev/null 2>&1 & w=$!; "$@"; s=$?; '
          'kill -KILL $w 2>/dev/null; exit $s')
"""A shell around the compiler, in its own process group: a background reader waits for end-of-file
on the shell's stdin, a pipe this process holds open while the compiler runs, and kills the group
when it comes. The pipe closes when this process ends however it ends (even by SIGKILL), so the
compiler (driver, cc1, as, ld) never outlives it. The reader holds none of the compiler's output
pipe, and is stopped with SIGKILL: a sweep's worker runs with SIGTERM blocked, a mask its children
inherit, and a reader that outlived the compiler would keep the output pipe open forever."""


def run_compiler(cmd: list[str], cwd: Path) -> str:
    """Run ``cmd`` (a compiler, or a program it built) in its own process group, which dies with this
    process (see :data:`_WATCH`); on any exception here (KeyboardInterrupt, SystemExit from a signal
    handler) the group is killed before the exception goes on. Returns its output (stdout and stderr);
    :class:`CompileError` with the end of it when it fails. Every compile of vscmg goes through here.

    The command's $TMPDIR is a fresh folder of its own, removed when it ends however it ends: a killed
    gcc cannot remove the assembly and object files it keeps there (``ccXXXXXX.s``), so they go with
    the folder, after the whole process group is gone."""
    sh = shutil.which("sh")
    argv = [sh, "-c", _WATCH, "sh", *cmd] if sh else cmd
    scratch = tempfile.mkdtemp(prefix="vscmg-cc-")
    try:
        proc = subprocess.Popen(argv, cwd=cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, process_group=0,
                                env={**os.environ, "TMPDIR": scratch, "TMP": scratch, "TEMP": scratch})
        try:
            out = proc.stdout.read()
            proc.wait()
        except BaseException:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()
            _wait_group_gone(proc.pid)
            raise
        finally:
            proc.stdout.close()
            proc.stdin.close()
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    if proc.returncode != 0:
        tail = "\n".join(out.splitlines()[-30:])
        raise CompileError(f"{' '.join(cmd)} failed (exit {proc.returncode}):\n{tail}")
    return out


GROUP_GONE_WAIT = 1.0
"""[s] longest wait for a killed compiler's processes to be gone (they die in milliseconds of SIGKILL)."""


def _wait_group_gone(pgid: int, timeout: float = GROUP_GONE_WAIT) -> None:
    """Wait until no live process of group ``pgid`` remains (zombies do not count: they write nothing),
    so that no compiler writes a file after its folders are removed."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not _group_alive(pgid):
            return
        time.sleep(0.005)


def _group_alive(pgid: int) -> bool:
    proc = Path("/proc")
    if not proc.is_dir():  # not Linux: ask the kernel whether the group has any process at all
        try:
            os.killpg(pgid, 0)
        except (ProcessLookupError, PermissionError):
            return False
        return True
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if len(fields) > 2 and int(fields[2]) == pgid and fields[0] not in ("Z", "X"):
            return True
    return False


def compile_objects(src_dir: Path, name: str, flags: list[str], cc: str, extra: tuple[str, ...] = ()) -> list[Path]:
    """Compile ``<name>.c`` and ``vscmg_api.c`` of a generated folder into objects beside them."""
    objs = []
    for stem in (name, "vscmg_api"):
        obj = src_dir / f"{stem}.o"
        run_compiler([cc, *flags, *extra, "-c", f"{stem}.c", "-o", obj.name], src_dir)
        objs.append(obj)
    return objs


def build_library(model: Model, cache_dir=None, opt: str = "-O2", *, jacobians: bool = True,
                  native: bool = True, avoid_stack: bool = False,
                  notice: Callable[[str], None] | None = None) -> Build:
    """The compiled library of ``model``: from the cache when its key is there, else built now
    (``notice(message)`` is called first, never on a cache hit)."""
    cc = require_compiler()
    flags = library_flags(opt, native, cc)
    name = _library_name(model)
    opts = Options(name=name, jacobians=jacobians, avoid_stack=avoid_stack)
    key = build_key(model, flags, cc, opts)

    def make(folder: Path) -> dict:
        manifest = generate(model, folder, name, jacobians=jacobians, avoid_stack=avoid_stack)
        objs = compile_objects(folder, name, flags, cc)
        lib = f"lib{name}.so"
        run_compiler([cc, "-shared", "-o", lib, *[o.name for o in objs], "-lm"], folder)
        if not is_shared_library(folder / lib):
            raise CompileError(f"{cc} with {' '.join(flags)} made no shared library")
        manifest["build"] = {"key": key, "cc": cc, "cc_version": compiler_version(cc), "flags": flags,
                             "library": lib}
        return {**manifest, "artefacts": [lib]}

    def before(final: Path) -> None:
        if notice is not None:
            notice(f"compiling the model to C at {opt} (a few seconds, once: cached in {final})")

    return Build.of(cached(cache_root(cache_dir), model.hash, key, make, before,
                           setting=cache_root_setting(cache_dir)))


def load_external(library: Path, symbolic: dict[str, cs.Function | None]) -> dict[str, cs.Function]:
    """Every ``symbol -> reference`` of ``symbolic`` loaded from ``library`` with ``casadi.external``,
    refused unless its input and output names are the reference's (when there is one). Only ever
    called on an artefact the cache has verified."""
    loaded = {}
    for symbol, ref in symbolic.items():
        ext = cs.external(symbol, str(library))
        if ref is not None and (ext.name_in() != ref.name_in() or ext.name_out() != ref.name_out()):
            raise CompileError(f"{library}: {symbol} does not match its symbolic Function "
                               f"(inputs {ext.name_in()}, outputs {ext.name_out()})")
        loaded[symbol] = ext
    return loaded


def load_library(model: Model, build: Build) -> Model:
    """``model`` with every Function replaced by the compiled one (``casadi.external``).

    The Functions keep their input and output names and order, so consumers are unchanged; each one's
    own name is its C symbol, ``vscmg_<hash>_<quantity>``. The Jacobians (``xdot_jac``) are added when
    the library has them. External Functions have no derivatives: differentiate the symbolic model.
    """
    ext = load_external(build.library, {e["name"]: model.functions.get(e["quantity"]) for e in build.functions})
    functions = {e["quantity"]: ext[e["name"]] for e in build.functions}
    missing = set(model.functions) - set(functions)
    if missing:
        raise CompileError(f"{build.library} lacks {sorted(missing)}")
    return dataclasses.replace(model, functions=functions, library=str(build.library),
                               runner=build.manifest["runner"])


def compile_model(model: Model, cache_dir=None, opt: str = "-O2", *, jacobians: bool = True,
                  native: bool = True, avoid_stack: bool = False,
                  notice: Callable[[str], None] | None = None) -> Model:
    """``model`` running on compiled C: generated, compiled (or found in the cache) and loaded
    (``notice``: see :func:`build_library`)."""
    return load_library(model, build_library(model, cache_dir, opt, jacobians=jacobians, native=native,
                                             avoid_stack=avoid_stack, notice=notice))


def source_of(functions: Sequence[cs.Function], name: str) -> str:
    """The C text of ``functions`` in one file (nothing is written). Written on a worker thread
    (:func:`vscmg.codegen.calls.interruptible`): a large library's text takes seconds, and a signal
    meanwhile acts at once."""

    def dump() -> str:
        cg = cs.CodeGenerator(f"{name}.c", {"with_header": False})
        for fn in functions:
            cg.add(fn)
        return cg.dump()

    return interruptible(dump)


def compile_functions(functions: Sequence[cs.Function] | Callable[[], Sequence[cs.Function]], name: str,
                      cache_dir=None, opt: str = "-O2", native: bool = True,
                      notice: Callable[[str], None] | None = None, folder: str = "ocp", *,
                      depends_on: dict | None = None, names: Sequence[str] | None = None,
                      what: str | None = None) -> Library:
    """``functions`` compiled into ``<cache>/<folder>/<name>-<key>/lib<name>.so`` (or found there) and
    loaded by name.

    Without ``depends_on`` the key is a digest of the Functions' C text, the toolchain and the flags.
    With it, ``depends_on`` is a record of everything the C depends on, known before the C is written
    (with the toolchain, the flags and the generator's digest it makes the key), and ``functions`` may
    be a callable returning them: it is called only when the library is compiled, so a run that finds
    the library in the cache generates no C. ``names`` are then the symbols to load (the Functions'
    names; needed when ``functions`` is a callable).

    ``notice(message)`` is called before a compile starts (not when the cache has the library);
    ``what`` names what is compiled in it (default: the Functions' names).
    """
    cc = require_compiler()
    flags = library_flags(opt, native, cc)
    given = None if callable(functions) else list(functions)
    if given is None and (depends_on is None or names is None):
        raise TypeError("compile_functions: Functions given lazily need depends_on and names")
    names = list(names) if names is not None else [f.name() for f in given]
    record = {"name": name, "functions": names, **toolchain(flags, cc), "format": FUNCTIONS_FORMAT}
    if depends_on is None:
        src = source_of(given, name)
        record["source_sha256"] = hashlib.sha256(src.encode()).hexdigest()
    else:
        record.update(depends_on=depends_on, generator=generator_digest())
    lib = f"lib{name}.so"

    def make(tmp: Path) -> dict:
        nonlocal given
        if given is None:
            given = list(functions())
        (tmp / f"{name}.c").write_text(src if depends_on is None else source_of(given, name))
        run_compiler([cc, *flags, "-shared", "-o", lib, f"{name}.c", "-lm"], tmp)
        if not is_shared_library(tmp / lib):
            raise CompileError(f"{cc} with {' '.join(flags)} made no shared library (a flag such as -E, -S or "
                               "-fsyntax-only stops before linking)")
        return {**record, "artefacts": [lib]}

    def before(final: Path) -> None:
        if notice is not None:
            notice(f"compiling {what or ', '.join(names)} at {opt} (once: cached in {final})")

    entry = cached(cache_root(cache_dir) / folder, name, key_of(record), make, before,
                   setting=cache_root_setting(cache_dir))
    refs = {f.name(): f for f in given} if given is not None else {}
    loaded = load_external(entry.path(lib), {n: refs.get(n) for n in names})
    return Library(entry.directory, loaded, entry.record, entry.reused, entry.seconds)


# --------------------------------------------------------------------------------------------------
# Measurement: code size and stack

def text_size(obj: Path, sections: tuple[str, ...] = ("text",)) -> int:
    """Bytes of the .text section(s) of an object file (``size -A``), or of every one of ``sections``."""
    out = subprocess.run(["size", "-A", str(obj)], capture_output=True, text=True, check=True).stdout
    return sum(int(parts[1]) for parts in (ln.split() for ln in out.splitlines())
               if len(parts) >= 2 and any(parts[0] == f".{k}" or parts[0].startswith(f".{k}.") for k in sections))


_CI_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "[^"]*?\\n[^"]*?\\n(\d+) bytes \((\w+)\)')
_CI_EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')


def _call_graph(ci_files: list[Path]) -> tuple[dict[str, tuple[int, str]], dict[str, list[str]]]:
    nodes: dict[str, tuple[int, str]] = {}
    edges: dict[str, list[str]] = {}
    for f in ci_files:
        text = f.read_text()
        for title, size, kind in _CI_NODE.findall(text):
            nodes[title] = (int(size), kind)
        for src, dst in _CI_EDGE.findall(text):
            edges.setdefault(src, []).append(dst)
    return nodes, edges


def deepest_stack(ci_files: list[Path], root: str, indirect: dict[str, str]) -> dict:
    """Deepest stack (bytes) below ``root`` in GCC's call-graph files, ``indirect`` resolving
    ``__indirect_call`` per caller. Library calls (libm) are not counted; they are listed."""
    nodes, edges = _call_graph(ci_files)
    external: set[str] = set()
    bounded = True

    def depth(title: str, seen: tuple[str, ...]) -> tuple[int, list[str]]:
        nonlocal bounded
        if title not in nodes:
            external.add(title)
            return 0, []
        size, kind = nodes[title]
        bounded = bounded and kind == "static"
        best, path = 0, []
        for dst in edges.get(title, []):
            if dst == "__indirect_call":
                dst = indirect[title]
            if dst in seen:
                bounded = False
                continue
            d, p = depth(dst, seen + (dst,))
            if d > best:
                best, path = d, p
        return size + best, [title] + path

    total, path = depth(root, (root,))
    return {"bytes": total, "path": path, "bounded": bounded, "not_counted": sorted(external)}


def measure(src_dir, name: str, opt: str = "-O2", cc: str | None = None) -> dict:
    """Compile a generated folder (copied to a temporary one) and report .text sizes and the stack of
    one vscmg_api_step (API + ``<name>_rk4_increment`` + what it calls), with portable flags (no -march)."""
    cc = cc or require_compiler()
    src = Path(src_dir)
    with tempfile.TemporaryDirectory(prefix="vscmg-measure-") as tmp:
        t = Path(tmp)
        for f in (f"{name}.c", f"{name}.h", "vscmg_api.c", "vscmg_api.h"):
            shutil.copy(src / f, t / f)
        real = "float" if "#define casadi_real float" in (src / f"{name}.h").read_text() else "double"
        flags = ["-std=c99", *opt.split(), *WARNINGS, f"-DVSCMG_API_REAL={real}"]
        objs = compile_objects(t, name, flags, cc, ("-fstack-usage", "-fcallgraph-info=su"))
        stack = deepest_stack([t / f"{name}.ci", t / "vscmg_api.ci"], "vscmg_api_step",
                              {"vscmg_api_step": f"{name}_rk4_increment"})
        return {"flags": flags, "cc_version": compiler_version(cc),
                "text_bytes": {o.stem: text_size(o) for o in objs},
                "stack_step_via_api": stack}
