"""An interruption (SIGINT as Ctrl-C sends it, or SIGTERM) stops a command at once, with exit status 130
or 143, one line and no traceback, and leaves nothing behind: no temporary file of ours, none of the
compiler's (gcc writes its assembly to $TMPDIR and cannot remove it when it is killed), no half-made
cache entry, no results journal.

Each command runs as a child process in a session of its own (as a shell runs a foreground job), with
$TMPDIR and the build cache pointed at folders of the test, so that "nothing left" is a listing. The
signal is sent at the moment named by the test: while the C compiler runs (its ``cc1`` is a
descendant of the command, read from /proc), or while a sweep's cases are being recorded.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import scenario_path
from sweep_common import jitter_sweep
from vscmg.codegen import compiler_available

needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc to see the compiler run")
needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler")

EXIT_WITHIN = 10.0
"""[s] a bound on the exit after the signal on a loaded 2-core machine: the command stops within a second
(measured 0.14-0.19 s for simulate and codegen, 0.54-0.65 s for a sweep of two workers); the bound only keeps a hung command from hanging the suite."""


def _parent_and_name(pid: int) -> tuple[int, str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    name = text[text.index("(") + 1: text.rindex(")")]
    return int(text[text.rindex(")") + 2:].split()[1]), name


def _descendant_named(root: int, name: str) -> bool:
    """Whether a process called ``name`` runs below ``root``."""
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        info = _parent_and_name(int(entry))
        if info is None or info[1] != name:
            continue
        pid = int(entry)
        for _ in range(64):
            info = _parent_and_name(pid)
            if info is None:
                break
            pid = info[0]
            if pid == root:
                return True
            if pid <= 1:
                break
    return False


def _start(argv: list[str], tmp_path: Path, **env) -> tuple[subprocess.Popen, Path, Path]:
    tmpdir, cache = tmp_path / "tmpdir", tmp_path / "cache"
    tmpdir.mkdir()
    full_env = {**os.environ, "TMPDIR": str(tmpdir), "VSCMG_CACHE_DIR": str(cache), **env}
    p = subprocess.Popen([sys.executable, "-m", "vscmg.cli.main", *argv], cwd=tmp_path, env=full_env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    return p, tmpdir, cache


def _wait_for(p: subprocess.Popen, condition, what: str, timeout: float = 240.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if p.poll() is not None:
            out, err = p.communicate()
            pytest.fail(f"the command ended before {what}: exit {p.returncode}\n{out}\n{err}")
        if time.monotonic() > deadline:
            p.kill()
            pytest.fail(f"no {what} within {timeout} s")
        time.sleep(0.02)


def _interrupt(p: subprocess.Popen, sig: signal.Signals) -> tuple[int, str, float]:
    """Send ``sig`` to the command's whole process group (what Ctrl-C at a terminal does) and wait:
    (exit status, stderr, seconds to the end); :func:`_interrupt_out` also gives stdout."""
    status, _, err, took = _interrupt_out(p, sig)
    return status, err, took


def _interrupt_out(p: subprocess.Popen, sig: signal.Signals) -> tuple[int, str, str, float]:
    """:func:`_interrupt`, with the command's stdout: (exit status, stdout, stderr, seconds to the end)."""
    t0 = time.monotonic()
    os.killpg(p.pid, sig)
    try:
        out, err = p.communicate(timeout=EXIT_WITHIN)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        pytest.fail(f"still running {EXIT_WITHIN} s after {sig.name}")
    return p.returncode, out, err, time.monotonic() - t0


def _assert_stopped(status: int, err: str, sig: signal.Signals, command: str) -> None:
    expected = {signal.SIGINT: (130, "interrupted"), signal.SIGTERM: (143, "terminated")}[sig]
    assert "Traceback" not in err, err
    assert status == expected[0], (status, err)
    assert err.strip().splitlines() == [f"vscmg {command}: {expected[1]}"], err


def _leftovers(*folders: Path) -> list[str]:
    return sorted(str(p) for f in folders if f.exists() for p in f.rglob("*"))


@needs_proc
@needs_cc
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_a_signal_during_the_cold_compile_of_simulate_leaves_nothing(tmp_path, sig):
    """The first run of a scenario compiles its model: stopped while gcc runs, nothing is left in $TMPDIR
    (gcc's own assembly files included) or in the cache (no temporary entry)."""
    p, tmpdir, cache = _start(["simulate", str(scenario_path("jitter_fully_coupled_gravity")), "--no-progress"],
                              tmp_path)
    _wait_for(p, lambda: _descendant_named(p.pid, "cc1"), "compiler run")
    status, err, _ = _interrupt(p, sig)
    _assert_stopped(status, err, sig, "simulate")
    assert _leftovers(tmpdir) == []
    assert [e.name for e in cache.rglob("*")] == [], "a build temporary is left in the cache"


@needs_proc
@needs_cc
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_a_signal_during_the_measure_compile_of_codegen_leaves_nothing(tmp_path, sig):
    """``codegen --measure`` compiles the written C in a temporary folder: stopped while gcc runs there,
    neither that folder, nor gcc's temporaries, nor the output folder or its staging folder remain."""
    out = tmp_path / "gen"
    p, tmpdir, cache = _start(["codegen", str(scenario_path("jitter_fully_coupled_gravity")), "-o", str(out),
                               "--measure", "--no-jacobians"], tmp_path)
    _wait_for(p, lambda: _descendant_named(p.pid, "cc1"), "compiler run")
    status, err, _ = _interrupt(p, sig)
    _assert_stopped(status, err, sig, "codegen")
    assert _leftovers(tmpdir) == []
    assert not out.exists()
    assert sorted(e.name for e in tmp_path.iterdir()) == ["tmpdir"]  # no staging folder beside it


SLOW_SWEEP = jitter_sweep("seed = 5\nN = 400\nlog_every = 1", '"vscmg[0].Omega" = { uniform = [100.0, 600.0] }')


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_a_signal_during_a_running_sweep_stops_it_cleanly(tmp_path, sig):
    """Ctrl-C (SIGINT to the whole foreground group, the worker processes too) or SIGTERM while the
    cases run: one line, 130 or 143, no worker's traceback, no journal left; the cases done so far are
    in the results file, so that the same command resumes."""
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SLOW_SWEEP)
    results = tmp_path / "results.csv"
    p, tmpdir, _ = _start(["sweep", str(sweep), "--out", str(results), "--no-plot", "--no-progress",
                           "--workers", "2", "--backend", "casadi"], tmp_path)
    journal = tmp_path / "results.csv.journal.jsonl"
    _wait_for(p, lambda: journal.exists() and journal.read_text().count("\n") >= 3, "case recorded")
    status, err, _ = _interrupt(p, sig)
    _assert_stopped(status, err, sig, "sweep")
    assert not journal.exists()
    rows = results.read_text().splitlines()
    assert 1 + 3 <= len(rows) < 1 + 800, len(rows)  # the cases done, not all of them
    assert _leftovers(tmpdir) == []


@needs_cc
def test_a_compile_in_a_process_that_blocks_the_signals_finishes(tmp_path):
    """A sweep's worker processes start with SIGINT and SIGTERM blocked (so that Ctrl-C at the terminal
    is this process's to handle), and a blocked mask is inherited by every program they start. The
    compiler's watching shell once stopped its watcher with SIGTERM: blocked, the watcher lived on with
    the compiler's output pipe open, and the compile (a slew case compiling its NLP) never returned."""
    code = ("import signal, sys\n"
            "signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})\n"
            "from vscmg.codegen.build import require_compiler, run_compiler\n"
            "out = run_compiler([require_compiler(), '--version'], sys.argv[1])\n"
            "print('compiled' if out.strip() else 'no output')\n")
    p = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, timeout=30)
    assert p.returncode == 0 and p.stdout.strip() == "compiled", (p.returncode, p.stdout, p.stderr)


@pytest.mark.parametrize("backend", ["casadi", "compiled"])
def test_a_signal_while_a_sample_is_a_billion_steps_away_stops_the_run_at_once(tmp_path, backend):
    """``--log-every 1000000000`` on a run of 1e10 steps: each sample was one call of a billion steps
    (minutes), and a signal waits for the call to return. Steps are now run at most a block at a time."""
    scn = tmp_path / "long.toml"
    text = scenario_path("balanced_wheels").read_text()
    scn.write_text(text.replace("duration = 1.0", "duration = 1e7"))  # 1e10 steps of 1 ms
    assert scn.read_text() != text
    p, tmpdir, _ = _start(["simulate", str(scn), "--no-progress", "--backend", backend,
                           "--log-every", "1000000000"], tmp_path, VSCMG_CACHE_DIR=os.environ["VSCMG_CACHE_DIR"])
    time.sleep(3.0 if backend == "casadi" else 8.0)  # past building (and compiling): stepping
    assert p.poll() is None
    status, err, took = _interrupt(p, signal.SIGINT)
    _assert_stopped(status, err, signal.SIGINT, "simulate")
    assert took < 2.0, took


# A signal handled inside a callback of CasADi's wrapper: its overload resolution calls back into
# casadi's own Python code (``size1``, ``shape``, ``DM_from_csc``) and discards any exception raised there.
# The callback here is SX.shape, replaced by one that raises SIGINT in itself (its code is given
# casadi's module as its globals, as the wrapper's own callbacks have, and shape's name).
IN_A_CALLBACK = """
import signal, sys, time
import casadi as cs, casadi.casadi as cc
calls = [0]
src = '''
def shape(self):
    _calls[0] += 1
    if _calls[0] == 1:
        _signal.raise_signal(_signal.SIGINT)  # handled at the next bytecodes: in this frame
        _x = 0
        _x = _x + 1
    return _shape0.fget(self)
'''
g, made = cc.__dict__, {}
g.update(_calls=calls, _shape0=cc.SX.shape, _signal=signal)
exec(compile(src, cc.__file__, "exec"), g, made)
a, b = cs.SX.sym("a"), cs.SX.sym("b")
cc.SX.shape = property(made["shape"])
if sys.argv[1] == "cli":
    from vscmg.cli.main import _on_signal
    signal.signal(signal.SIGINT, _on_signal)
t0 = time.monotonic()
try:
    y = a * b  # the wrapper calls shape on its arguments
    while time.monotonic() < t0 + 2.0:  # building goes on
        y = y * a + b
    print("lost")
except KeyboardInterrupt:
    print(f"raised after {time.monotonic() - t0:.3f} s")
"""


def test_a_signal_inside_a_callback_of_casadis_wrapper_is_not_lost():
    """With Python's own SIGINT handler the KeyboardInterrupt raised in the callback is discarded and the
    expression building runs on (about 1 run in 10 stopped while its model or MPC was built went on to
    its end); the command line's handler sends the signal again until it lands outside the callback:
    raised within a second (measured 0.01-0.1 s)."""
    runs = {how: subprocess.run([sys.executable, "-c", IN_A_CALLBACK, how], capture_output=True, text=True,
                                timeout=60) for how in ("python", "cli")}
    assert runs["python"].stdout.strip() == "lost", runs["python"]
    out = runs["cli"].stdout.strip()
    assert out.startswith("raised after"), runs["cli"]
    assert float(out.split()[-2]) < 1.0, out
