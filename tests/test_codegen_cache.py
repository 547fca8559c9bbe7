"""The build cache heals itself: a corrupt entry is rebuilt (never loaded), a killed build leaves nothing
running and nothing for ever, and the cache folder follows the environment.

Loading a truncated shared library faults the process inside ``dlopen`` (a bus error, no message), so
every check that loads a damaged entry runs in a child Python: the test asserts that the child exits
normally, says it rebuilt the entry, and computes the symbolic Function's values. No library is ever
damaged after this process has loaded it.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import casadi as cs
import numpy as np
import pytest

from vscmg.codegen import build_library, cache_root, compiler_available
from vscmg.codegen import cache as ccache
from vscmg.model import library
from vscmg.model.build import build_model
from vscmg.model.params import Mode, ParamMode

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler")

ROOT = Path(__file__).resolve().parents[1]


def tiny(mode: ParamMode = ParamMode.BAKED):
    """A one-device model: quick to compile."""
    return build_model(library.seed_spacecraft(Mode.BALANCED, gravity=False, devices=(0,)), mode)


def run_python(code: str, cache: Path, extra_env: dict | None = None, **kw) -> subprocess.CompletedProcess:
    env = {**os.environ, "VSCMG_CACHE_DIR": str(cache), **(extra_env or {})}
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, capture_output=True, text=True,
                          cwd=ROOT, timeout=300, **kw)


SIM_CHILD = """
    import numpy as np
    from vscmg.codegen import compile_model
    from vscmg.model import library
    from vscmg.model.build import build_model
    from vscmg.model.params import Mode
    m = build_model(library.seed_spacecraft(Mode.BALANCED, gravity=False, devices=(0,)))
    c = compile_model(m, None, "-O0", jacobians=False)
    x = np.linspace(0.1, 0.9, m.layout.nx)
    print(repr(np.array(c.call("mass_matrix", x)).ravel().tolist()))
"""

SLEW_CHILD = """
    import casadi as cs
    from vscmg.codegen import compile_functions
    x = cs.SX.sym("x", 3)
    f = cs.Function("tiny_f", [x], [cs.sin(x) * x[0]], ["x"], ["y"])
    lib = compile_functions([f], "tiny", None, "-O0", native=False)
    print(repr(lib.functions["tiny_f"]([0.1, -0.4, 2.0]).full().ravel().tolist()))
"""


def _values(res: subprocess.CompletedProcess) -> np.ndarray:
    assert res.returncode == 0, f"exit {res.returncode}\n{res.stdout}\n{res.stderr}"
    return np.array(eval(res.stdout.strip().splitlines()[-1]))


def _truncate(path: Path) -> None:
    size = path.stat().st_size
    with open(path, "r+b") as f:
        f.truncate(size // 3)


def _rebuilt_notice(stderr: str, what: str) -> None:
    lines = [ln for ln in stderr.splitlines() if "rebuilding" in ln]
    assert len(lines) == 1 and "unusable" in lines[0] and what in lines[0], stderr


def test_a_truncated_model_library_is_rebuilt_not_loaded(tmp_path):
    build = build_library(tiny(), tmp_path, "-O0", jacobians=False)  # built here, loaded only in children
    _truncate(build.library)
    res = run_python(SIM_CHILD, tmp_path)
    m = tiny()
    ref = np.array(m.call("mass_matrix", np.linspace(0.1, 0.9, m.layout.nx))).ravel()
    np.testing.assert_array_equal(_values(res), ref)  # the same operations: equal to the last bit
    _rebuilt_notice(res.stderr, build.library.name)
    again = run_python(SIM_CHILD, tmp_path)  # and it stays healed: no notice the second time
    np.testing.assert_array_equal(_values(again), ref)
    assert "rebuilding" not in again.stderr


def test_a_truncated_slew_library_is_rebuilt_not_loaded(tmp_path):
    first = run_python(SLEW_CHILD, tmp_path)
    x = cs.DM([0.1, -0.4, 2.0])
    ref = np.array(cs.sin(x) * x[0]).ravel()
    np.testing.assert_allclose(_values(first), ref, rtol=1e-15, atol=0)  # libm against libm, -O0
    [folder] = (tmp_path / "ocp").iterdir()
    _truncate(folder / "libtiny.so")
    res = run_python(SLEW_CHILD, tmp_path)
    np.testing.assert_allclose(_values(res), ref, rtol=1e-15, atol=0)
    _rebuilt_notice(res.stderr, "libtiny.so")


@pytest.mark.parametrize("damage", ["empty", "truncated", "not a record"])
def test_a_damaged_record_is_rebuilt(tmp_path, capfd, damage):
    first = build_library(tiny(), tmp_path, "-O0", jacobians=False)
    record = first.directory / "build.json"
    text = record.read_text()
    record.write_text({"empty": "", "truncated": text[: len(text) // 2], "not a record": "[1, 2]"}[damage])
    capfd.readouterr()
    again = build_library(tiny(), tmp_path, "-O0", jacobians=False)
    assert not again.reused and again.directory == first.directory
    assert json.loads((again.directory / "build.json").read_text())["key"] == first.key
    _rebuilt_notice(capfd.readouterr().err, "build.json")


def test_another_models_library_is_rebuilt(tmp_path, capfd):
    """Another model's library in an entry (same name, other symbols) is found by its digest, not by
    the loader's "could not find symbol"."""
    a = build_library(tiny(), tmp_path, "-O0", jacobians=False)
    b = build_library(tiny(ParamMode.VECTOR), tmp_path, "-O0", jacobians=False)
    shutil.copyfile(b.library, a.library)
    capfd.readouterr()
    again = build_library(tiny(), tmp_path, "-O0", jacobians=False)
    assert not again.reused
    assert ccache.sha256_of(again.library) == again.manifest["artefacts"][again.library.name]["sha256"]
    assert ccache.sha256_of(again.library) != ccache.sha256_of(b.library)
    _rebuilt_notice(capfd.readouterr().err, a.library.name)


def test_a_library_changed_in_place_is_rebuilt(tmp_path, capfd):
    """Same size, one byte changed: only the digest tells."""
    a = build_library(tiny(), tmp_path, "-O0", jacobians=False)
    data = bytearray(a.library.read_bytes())
    data[len(data) // 2] ^= 0xFF
    a.library.write_bytes(bytes(data))
    capfd.readouterr()
    again = build_library(tiny(), tmp_path, "-O0", jacobians=False)
    assert not again.reused and again.library.read_bytes() != bytes(data)
    _rebuilt_notice(capfd.readouterr().err, "SHA-256")


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def _temporary(root: Path, name: str, owner: dict | None, age_s: float = 0.0) -> Path:
    d = root / name
    d.mkdir(parents=True)
    (d / "vscmg_x.o").write_bytes(b"\0" * 1000)
    if owner is not None:
        (d / ccache.OWNER).write_text(json.dumps(owner))
    if age_s:
        t = time.time() - age_s
        os.utime(d, (t, t))
    return d


def test_stale_temporaries_are_removed_and_live_ones_kept(tmp_path):
    import socket

    host = socket.gethostname()
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        dead = _temporary(tmp_path, ".abc-dead", {"host": host, "pid": _dead_pid()})
        old = _temporary(tmp_path, ".abc-old", None, age_s=2 * ccache.STALE_SECONDS)
        running = _temporary(tmp_path, ".abc-live", {"host": host, "pid": live.pid})
        fresh = _temporary(tmp_path, ".abc-fresh", None)  # just made: its owner file may be on its way
        elsewhere = _temporary(tmp_path, ".abc-remote", {"host": host + "-other", "pid": _dead_pid()})
        b = build_library(tiny(), tmp_path, "-O0", jacobians=False)
        left = {p.name for p in tmp_path.iterdir()}
        assert left == {running.name, fresh.name, elsewhere.name, b.directory.name}
        assert not dead.exists() and not old.exists()
    finally:
        live.kill()
        live.wait()


FAKE_CC = """#!/bin/sh
# a compiler whose link step hangs (and has a child), for the interrupted-build test
case " $* " in
  *" -shared "*) sleep 120 & echo "$$ $!" > "$VSCMG_TEST_PIDS"; wait; exit 1 ;;
esac
exec gcc "$@"
"""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/stat").exists() or shutil.which("gcc") is None,
                    reason="reads /proc to see which processes run; the fake compiler calls gcc")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=lambda s: s.name)
def test_the_compiler_dies_with_its_build(tmp_path, sig):
    """Killed during a compile (SIGINT, SIGTERM, even SIGKILL), a build leaves no compiler running."""
    cc = tmp_path / "fake-cc"
    cc.write_text(FAKE_CC)
    cc.chmod(0o755)
    pids = tmp_path / "pids"
    env = {**os.environ, "VSCMG_CACHE_DIR": str(tmp_path / "cache"), "CC": str(cc), "VSCMG_TEST_PIDS": str(pids)}
    child = subprocess.Popen([sys.executable, "-c", textwrap.dedent(SLEW_CHILD)], env=env, cwd=ROOT,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not (pids.exists() and len(pids.read_text().split()) == 2):
            assert child.poll() is None and time.monotonic() < deadline, child.stderr.read()
            time.sleep(0.05)
        compiler = [int(p) for p in pids.read_text().split()]
        assert all(_alive(p) for p in compiler)
        child.send_signal(sig)
        child.wait(timeout=30)
        deadline = time.monotonic() + 10
        while any(_alive(p) for p in compiler) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not any(_alive(p) for p in compiler), f"compiler processes {compiler} outlived the build"
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    if sig is signal.SIGINT:  # an exception, not a kill: the build removed its own temporary folder
        assert [p.name for p in (tmp_path / "cache" / "ocp").iterdir()] == []


def test_cache_folder_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.delenv("VSCMG_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_root() == tmp_path / "xdg" / "vscmg"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/not/allowed")  # the XDG spec: ignore a relative path
    assert cache_root() == Path.home() / ".cache" / "vscmg"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache_root() == Path.home() / ".cache" / "vscmg"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("VSCMG_CACHE_DIR", str(tmp_path / "mine"))
    assert cache_root() == tmp_path / "mine"
    assert cache_root(tmp_path / "given") == tmp_path / "given"


def test_the_suite_does_not_write_the_users_cache():
    """conftest.py points the cache at a temporary folder of the session."""
    root = cache_root()
    assert os.environ.get("VSCMG_CACHE_DIR") and root == Path(os.environ["VSCMG_CACHE_DIR"])
    assert root != Path.home() / ".cache" / "vscmg"
    assert os.environ.get("VSCMG_TEST_CACHE_DIR") or "pytest" in str(root)


@pytest.mark.parametrize("variable", ["XDG_CACHE_HOME", "VSCMG_CACHE_DIR"])
def test_a_cache_folder_that_cannot_be_made_is_one_line(tmp_path, variable):
    """$XDG_CACHE_HOME (or $VSCMG_CACHE_DIR) naming a file: the cache folder cannot be made under it.
    The command says so in one line naming the folder and the variable, and what to do (exit 2, before
    any compile); it was a NotADirectoryError traceback."""
    from cli_support import assert_refused, run_process

    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    env = {k: v for k, v in os.environ.items() if k != "VSCMG_CACHE_DIR"}
    env[variable] = str(blocker) if variable == "XDG_CACHE_HOME" else str(blocker / "vscmg")
    status, out, err = run_process(["simulate", str(ROOT / "examples" / "scenarios" / "balanced_wheels.toml"),
                                    "--backend", "compiled", "--no-progress"], env=env, timeout=120)
    assert_refused(status, out, err, str(blocker / "vscmg"), f"${variable}", "cannot be made or written",
                   "VSCMG_CACHE_DIR", "--backend casadi")
    assert blocker.read_text() == "not a folder\n"


def test_a_read_only_cache_folder_is_one_line(tmp_path):
    """A read-only $XDG_CACHE_HOME (as a user who is not root sees it: the child drops root's file access)."""
    from cli_support import assert_refused, run_process

    ro = tmp_path / "ro"
    ro.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "VSCMG_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(ro)
    os.chmod(ro, 0o555)
    try:
        status, out, err = run_process(["simulate", str(ROOT / "examples" / "scenarios" / "balanced_wheels.toml"),
                                        "--backend", "compiled", "--no-progress"], env=env, unprivileged=True,
                                       timeout=120)
    finally:
        os.chmod(ro, 0o755)
    assert_refused(status, out, err, str(ro / "vscmg"), "$XDG_CACHE_HOME", "cannot be made or written")
    assert list(ro.iterdir()) == []


def test_an_entry_replaced_by_a_file_is_rebuilt_and_leaves_nothing(tmp_path):
    """An entry's folder replaced by a plain file: rebuilt, with its notice, and the file set aside is
    removed (rmtree of a file did nothing: a '.NAME.discarded-PID' file was left in the cache)."""
    cache = tmp_path / "cache"
    first = _values(run_python(SIM_CHILD, cache))
    (entry,) = [p for p in cache.iterdir() if p.is_dir()]
    shutil.rmtree(entry)
    entry.write_text("in the way\n")
    res = run_python(SIM_CHILD, cache)
    np.testing.assert_array_equal(_values(res), first)
    _rebuilt_notice(res.stderr, str(entry))
    assert [p.name for p in cache.iterdir()] == [entry.name] and entry.is_dir()
