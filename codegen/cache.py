"""The build cache: one folder per key, put in place whole or not at all, checked before every load.

Every compiled library of vscmg (a model's, :func:`vscmg.codegen.build_library`; a set of Functions',
:func:`vscmg.codegen.compile_functions`, e.g. a slew's intervals) goes through :func:`cached`:

* the key is a digest of a record of everything that changes the result (:func:`key_of`);
* an entry is ``<root>/<stem>-<key>/`` with a ``build.json`` holding that key and, for every artefact
  to be loaded, its size and SHA-256;
* an entry is built in a fresh temporary folder ``<root>/.<stem>-xxxx/`` (with an ``owner`` file naming
  the host and process) and renamed into place when complete, so an interrupted or concurrent build
  never leaves a half-written entry behind; temporaries left by a killed build are removed by the next
  build once their process is gone or they are :data:`STALE_SECONDS` old;
* before an entry is used, its record is read and every artefact's size and SHA-256 compared
  (:func:`check`), so that nothing unverified is ever handed to the dynamic loader (a truncated
  library would fault the process in ``dlopen``); an entry that fails is rebuilt, with a one-line
  notice on stderr.

The root is ``cache_dir`` when given, else ``$VSCMG_CACHE_DIR``, else ``$XDG_CACHE_HOME/vscmg``, else
``~/.cache/vscmg`` (:func:`cache_root`).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

RECORD = "build.json"
OWNER = "owner"  # in a temporary build folder: {"host", "pid"} of the process building it
STALE_SECONDS = 3600.0
"""[s] age after which a temporary build folder is abandoned whoever made it (a build takes seconds;
an hour leaves room for a slow machine and a large model, and for a process on another host sharing
the cache, whose liveness cannot be asked)."""


class CacheError(RuntimeError):
    """A cache entry could not be put in place (the message names the folder and what is wrong)."""


def cache_root(cache_dir=None) -> Path:
    """The cache folder: ``cache_dir``, else $VSCMG_CACHE_DIR, else $XDG_CACHE_HOME/vscmg, else
    ~/.cache/vscmg."""
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get("VSCMG_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg and Path(xdg).is_absolute() else Path.home() / ".cache"  # XDG: relative is invalid
    return base / "vscmg"


def cache_root_setting(cache_dir=None) -> str:
    """What chose the cache folder (for a message naming it): the argument, or the environment
    variable."""
    if cache_dir is not None:
        return "cache_dir"
    if os.environ.get("VSCMG_CACHE_DIR"):
        return "$VSCMG_CACHE_DIR"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return "$XDG_CACHE_HOME" if xdg and Path(xdg).is_absolute() else "$HOME"


def unusable_root(root: Path, exc: OSError, setting: str = "the build cache"):
    """The InputError (one line: the folder, what chose it, why, what to do) for a cache folder that
    cannot be made or written (a file in its way, a read-only folder)."""
    from vscmg.model.validate import InputError

    return InputError(str(root), setting, f"the build cache folder cannot be made or written "
                                          f"({exc.strerror or exc}): set VSCMG_CACHE_DIR to a writable folder, "
                                          "or run on the CasADi VM (--backend casadi)")


def key_of(record: dict) -> str:
    """The cache key of a record of what a build depends on (16 hex digits of its SHA-256)."""
    return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()[:16]


def sources_digest(files) -> str:
    """16 hex digits of the SHA-256 of source files (each one's name and bytes, in sorted order): a build
    key's part that changes when the code that writes the build changes, not only its version number."""
    h = hashlib.sha256()
    for f in sorted(Path(f) for f in files):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@dataclass(frozen=True)
class Entry:
    """A verified cache entry."""

    directory: Path
    record: dict  # build.json: what make() recorded, plus "key", "seconds" and "artefacts"
    reused: bool  # found in the cache: nothing was built
    seconds: float  # time spent building (0 when reused)

    def path(self, artefact: str) -> Path:
        return self.directory / artefact


def check(folder: Path, key: str) -> tuple[dict | None, str | None]:
    """(the record, None) when ``folder`` is a complete entry of ``key``; else (None, what is wrong),
    the reason None when there is no entry at all. Reads files only: nothing is loaded."""
    path = folder / RECORD
    if not folder.exists():
        return None, None
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        return None, f"{RECORD} unreadable: {type(exc).__name__}"
    if not isinstance(record, dict) or record.get("key") != key:
        return None, f"{RECORD} is not a record of this build"
    artefacts = record.get("artefacts")
    if not isinstance(artefacts, dict) or not artefacts:
        return None, f"{RECORD} lists no artefacts"
    for name, meta in artefacts.items():
        p = folder / name
        if not isinstance(meta, dict) or Path(name).name != name:
            return None, f"{RECORD} has a bad entry for {name!r}"
        if not p.is_file():
            return None, f"{name} is missing"
        size = p.stat().st_size
        if size != meta.get("bytes"):
            return None, f"{name} has {size} bytes, the record {meta.get('bytes')}"
        if sha256_of(p) != meta.get("sha256"):
            return None, f"{name} differs from the one built (SHA-256)"
    return record, None


def entry_folder(root: Path, stem: str, key: str) -> Path:
    """Where the entry of ``stem`` and ``key`` lives under ``root`` (the one naming rule)."""
    return Path(root) / f"{stem}-{key}"


def lookup(root: Path, stem: str, key: str) -> Entry:
    """The verified entry of ``stem`` and ``key`` under ``root`` (e.g. one shipped there by
    :func:`install`); raises :class:`CacheError` saying what is wrong when it is missing or unusable."""
    folder = entry_folder(root, stem, key)
    record, problem = check(folder, key)
    if record is None:
        raise CacheError(f"cache entry {folder} is unusable ({problem or 'not there'})")
    return Entry(folder, record, True, 0.0)


def cached(root: Path, stem: str, key: str, make: Callable[[Path], dict],
           before: Callable[[Path], None] | None = None, setting: str = "the build cache") -> Entry:
    """The entry ``<root>/<stem>-<key>``: found and verified, else built now by ``make(folder)``.

    ``make`` writes into the (temporary) folder it is given and returns the record to keep, with
    ``"artefacts"``: the names of the files that will be loaded (verified on every later use).
    ``before(final_folder)`` is called when a build is about to start (not when the cache has it).
    A root that cannot be made or written is an InputError naming it and ``setting`` (what chose it).
    """
    final = entry_folder(root, stem, key)
    record, problem = check(final, key)
    if record is not None:
        return Entry(final, record, True, 0.0)
    if problem is not None:
        print(f"vscmg: cache entry {final} is unusable ({problem}); rebuilding it", file=sys.stderr)
    try:
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{stem}-", dir=root))
    except OSError as exc:  # a file where a folder should be, a read-only folder: before any build
        raise unusable_root(root, exc, setting) from None
    try:
        remove_stale(root)
        if before is not None:
            before(final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    try:
        (tmp / OWNER).write_text(json.dumps({"host": socket.gethostname(), "pid": os.getpid()}))
        t0 = time.perf_counter()
        made = make(tmp)
        seconds = time.perf_counter() - t0
        names = made.pop("artefacts")
        made.update(key=key, seconds=seconds,
                    artefacts={n: {"bytes": (tmp / n).stat().st_size, "sha256": sha256_of(tmp / n)} for n in names})
        (tmp / OWNER).unlink()
        (tmp / RECORD).write_text(json.dumps(made, indent=1) + "\n")
        if problem is not None:
            _discard(final)
        try:
            tmp.rename(final)
        except OSError:  # another process finished the same build first: use its entry
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    record, problem = check(final, key)
    if record is None:
        raise CacheError(f"cache entry {final} is unusable right after its build ({problem})")
    return Entry(final, record, False, seconds)


def _discard(folder: Path) -> None:
    """Remove an unusable entry: renamed aside first (atomic), so that no process reads it half-removed."""
    aside = folder.with_name(f".{folder.name}.discarded-{os.getpid()}")
    try:
        folder.rename(aside)
    except OSError:  # already gone (another process discarded it)
        return
    if aside.is_dir() and not aside.is_symlink():
        shutil.rmtree(aside, ignore_errors=True)
    else:  # a file (or link) where the entry's folder should be: rmtree would leave it
        try:
            aside.unlink()
        except OSError:
            pass


def _abandoned(folder: Path, now: float) -> bool:
    """Whether a temporary folder is left over: old, or its owner's process is gone from this host."""
    try:
        if now - folder.stat().st_mtime > STALE_SECONDS:
            return True
        owner = json.loads((folder / OWNER).read_text())
        host, pid = owner["host"], int(owner["pid"])
    except (OSError, ValueError, KeyError, TypeError):  # no owner (yet, or an older vscmg's): by age only
        return False
    if host != socket.gethostname() or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:  # alive, another user's
        return False
    return False


def remove_stale(root: Path) -> list[Path]:
    """Remove the temporary build folders in ``root`` whose builder is gone (its process no longer
    runs on this host) or that are :data:`STALE_SECONDS` old. Returns what was removed."""
    now = time.time()
    removed = []
    for p in root.glob(".*"):
        if p.is_dir() and not p.is_symlink() and _abandoned(p, now):
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def entry_files(folder: Path, prefix: str = "") -> dict[str, bytes]:
    """An entry's record and artefacts by ``<prefix><folder name>/<file>`` (a path relative to a cache
    root), to ship to another machine and put in place there with :func:`install`."""
    record = json.loads((folder / RECORD).read_text())
    return {f"{prefix}{folder.name}/{n}": (folder / n).read_bytes() for n in [RECORD, *record["artefacts"]]}


def install(files: dict[str, bytes], root: Path) -> None:
    """Write shipped entry files (:func:`entry_files`) under ``root``, each atomically; a file already
    there with the same bytes is left alone."""
    for rel, data in files.items():
        p = Path(root) / rel
        if p.is_file() and p.stat().st_size == len(data) and p.read_bytes() == data:
            continue
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_name(f".{p.name}.{os.getpid()}.part")
        tmp.write_bytes(data)
        os.replace(tmp, p)
