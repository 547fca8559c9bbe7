"""``vscmg simulate`` of an ``[mpc]`` scenario stopped by SIGINT (Ctrl-C) or SIGTERM in each of its
phases: the ground slew of ``warm_start = "slew"`` (vscmg slew's search), the compile of the MPC's C,
the warm-up (the first call: seconds on the CasADi VM, one call into CasADi during which Python runs no
signal handler), the loop. It ends within
:data:`STOP_WITHIN`, with exit status 130 or 143 and one line, and leaves nothing: no ``--out``,
``--plot`` or ``--json`` output, nothing in $TMPDIR, no temporary cache entry.

Each command runs as a child process in a session of its own (the helpers of tests/test_interrupts.py),
through the command line's own ``main`` with one line on stderr when the phase named by the test begins
(so that the signal is sent in it, not while loading).
"""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mpc_codegen_support import SHRINKING, small_scenario
from test_interrupts import (_assert_stopped, _descendant_named, _interrupt_out, _leftovers, _wait_for, needs_cc,
                             needs_proc)
from toml_edit import edit
from vscmg.model.scenario import load_scenario

STOP_WITHIN = 2.0
"""[s] from the signal to the process's end: the project's rule is a second (measured 0.1-0.6 s, most of
it the interpreter's exit); the bound leaves room for a loaded 2-core machine. Before the MPC's calls ran
on a worker thread, a signal during the warm-up below waited for all of it (minutes)."""

WARMUP_ITERATIONS = 300
"""The warm-up of the reference shrinking slew made long (30 in the example: 10 s on the VM, so 300 is
minutes): the signal 0.5 s into it lands in it even on a much faster machine or MPC."""

# the command line's main(), announcing on stderr (one write, flushed) when a phase begins: "ground slew"
# when the search of warm_start = "slew" starts, "warm-up" when the first call starts, "call k" when the
# k-th call of the loop starts
DRIVER = """
import sys
import vscmg.mpc.loop as loop
import vscmg.ocp.search as search
found = search.global_search
def searched(*a, **k):
    sys.stderr.write("ground slew\\n")
    sys.stderr.flush()
    return found(*a, **k)
search.global_search = searched
init = loop.MpcLoop.__init__
def announced(self, *a, **k):
    init(self, *a, **k)
    warm, step = self._warm, self._step
    def warm_up(*args):
        sys.stderr.write("warm-up\\n")
        sys.stderr.flush()
        return warm(*args)
    def call(*args):
        sys.stderr.write(f"call {int(args[3])}\\n")
        sys.stderr.flush()
        return step(*args)
    self._warm, self._step = warm_up, call
loop.MpcLoop.__init__ = announced
from vscmg.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


def _start(tmp_path: Path, scenario: Path, backend: str, cache: Path) -> tuple[subprocess.Popen, Path, list[Path]]:
    tmpdir = tmp_path / "tmpdir"
    tmpdir.mkdir()
    outs = [tmp_path / "run.csv", tmp_path / "run.png"]
    env = {**os.environ, "TMPDIR": str(tmpdir), "VSCMG_CACHE_DIR": str(cache)}
    p = subprocess.Popen([sys.executable, "-c", DRIVER, "simulate", str(scenario), "--backend", backend, "--json",
                          "--out", str(outs[0]), "--plot", str(outs[1]), "--no-progress"],
                         cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    return p, tmpdir, outs


def _wait_for_line(p: subprocess.Popen, line: str, timeout: float = 240.0) -> None:
    """Read the command's stderr until ``line`` (the rest is left for ``communicate``); the child killed
    and the test failed if it ends first or ``timeout`` passes (read on a thread: a hung child writes
    nothing)."""
    lines: queue.Queue = queue.Queue()

    def read() -> None:
        for got in p.stderr:
            lines.put(got)
            if got.strip() == line:
                return
        lines.put(None)

    threading.Thread(target=read, daemon=True).start()
    seen: list[str] = []
    deadline = time.monotonic() + timeout
    while True:
        try:
            got = lines.get(timeout=max(deadline - time.monotonic(), 0.0))
        except queue.Empty:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
            pytest.fail(f"no '{line}' within {timeout} s\n" + "".join(seen))
        if got is None:
            p.wait()
            pytest.fail(f"the command ended before '{line}': exit {p.returncode}\n" + "".join(seen))
        seen.append(got)
        if got.strip() == line:
            return


def _check(p, sig, tmpdir: Path, outs: list[Path]) -> None:
    """Send ``sig`` to the command's process group; it stops in time, as the project's commands stop,
    and leaves nothing."""
    status, out, err, took = _interrupt_out(p, sig)
    lines = [ln for ln in err.splitlines() if ln not in ("warm-up", "ground slew") and not ln.startswith("call ")]
    _assert_stopped(status, "\n".join(lines), sig, "simulate")
    assert took <= STOP_WITHIN, took
    assert out == ""  # no --json
    assert [o.name for o in outs if o.exists()] == []
    assert sorted(e.name for e in tmpdir.parent.iterdir() if e.name.endswith(".part")) == []
    assert _leftovers(tmpdir) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_a_signal_during_the_warm_up_stops_the_run_at_once(tmp_path, sig):
    """The reference shrinking slew on the CasADi VM, its warm-up made long: the signal half a second into
    it stops the run at once (before, it waited for the warm-up to return)."""
    scn = tmp_path / "slew.toml"
    scn.write_text(edit(SHRINKING.read_text(), "mpc", "warmup_iterations", str(WARMUP_ITERATIONS)))
    p, tmpdir, outs = _start(tmp_path, scn, "casadi", tmp_path / "cache")
    _wait_for_line(p, "warm-up")
    time.sleep(0.5)
    assert p.poll() is None
    _check(p, sig, tmpdir, outs)


def test_a_signal_during_the_ground_slew_stops_the_run_at_once(tmp_path):
    """warm_start = "slew": the seed3 example's ground slew (vscmg slew's search, 10 to 20 s on the VM)
    stopped by SIGINT half a second into it: the run stops at once and writes nothing."""
    seed3 = Path(__file__).resolve().parents[1] / "examples" / "mpc" / "seed3_slew30_shrinking.toml"
    scn = tmp_path / "seed3.toml"
    scn.write_text(edit(seed3.read_text(), "mpc", "warm_start", '"slew"'))
    p, tmpdir, outs = _start(tmp_path, scn, "casadi", tmp_path / "cache")
    _wait_for_line(p, "ground slew")
    time.sleep(0.5)
    assert p.poll() is None
    _check(p, signal.SIGINT, tmpdir, outs)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The small MPC of the codegen tests (mpc_codegen_support), flown for 60 s (240 calls); its C
    compiled once in the session's cache (the compiled runs below reuse it)."""
    from vscmg.codegen import compiler_available

    folder = tmp_path_factory.mktemp("mpc-interrupt")
    path = small_scenario(folder, duration=60.0)
    if compiler_available():
        from vscmg.mpc.loop import MpcLoop

        MpcLoop(load_scenario(path), compiled=True)
    return path


@pytest.mark.parametrize("backend", ["casadi", pytest.param("compiled", marks=needs_cc)])
def test_a_signal_in_the_loop_stops_the_run_at_once(tmp_path, small, backend):
    """SIGINT after the third call of the loop: the run stops at once and writes none of its outputs."""
    p, tmpdir, outs = _start(tmp_path, small, backend, Path(os.environ["VSCMG_CACHE_DIR"]))
    _wait_for_line(p, "call 3")
    assert p.poll() is None
    _check(p, signal.SIGINT, tmpdir, outs)


@needs_proc
@needs_cc
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_a_signal_during_the_mpc_compile_leaves_nothing(tmp_path, small, sig):
    """The first compiled run compiles the MPC's step and warm-up (into ``<cache>/mpc``, after the
    model's): stopped while gcc compiles them, no entry and no temporary folder is left in the cache, no
    compiler temporary in $TMPDIR, no output."""
    cache = tmp_path / "cache"
    p, tmpdir, outs = _start(tmp_path, small, "compiled", cache)
    mpc = cache / "mpc"
    _wait_for(p, lambda: mpc.is_dir() and any(mpc.iterdir()) and _descendant_named(p.pid, "cc1"),
              "compile of the MPC")
    _check(p, sig, tmpdir, outs)
    assert list(mpc.iterdir()) == [], "a build temporary is left in the cache"
    assert [e.name for e in cache.iterdir() if e.name.startswith(".")] == []
