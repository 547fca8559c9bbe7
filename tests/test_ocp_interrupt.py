"""`vscmg slew` stopped by SIGTERM or SIGINT during a multi-start: it ends within 2 s (queued starts
dropped, running ones stopped at their next IPOPT iteration), exit 143 / 130, one line, no traceback,
nothing written; and the cap on starts is the same on the command line as in the file."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from vscmg.codegen import Backend, compiler_available
from vscmg.ocp import MultipleShooting, load_problem
from vscmg.ocp.problem import MAX_STARTS

from cli_support import run_main
from ocp_common import PROBLEM, TEST_OPT
from toml_edit import edit

STOP_WITHIN = 2.0  # [s] the limit from the signal to the process's end

# the command line's own main(), with one line on stderr when the first start begins to solve (so the
# signal is sent during the multi-start, not while loading)
DRIVER = """
import sys
import vscmg.ocp.method as m
run = m.MultipleShooting.run_request
def announced(self, *a, **k):
    sys.stderr.write("solving a start\\n")  # one write: two starts announcing at once give two whole lines
    sys.stderr.flush()
    return run(self, *a, **k)
m.MultipleShooting.run_request = announced
from vscmg.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.fixture(scope="module")
def warm_cache():
    """The interval library compiled once (the session's cache), so the runs below reach the solve."""
    if compiler_available():
        MultipleShooting(Backend.COMPILED, opt=TEST_OPT).transcribe(load_problem(PROBLEM))


@pytest.mark.parametrize("sig, status, word, starts", [(signal.SIGTERM, 143, "terminated", ["--starts", "9"]),
                                                      (signal.SIGINT, 130, "interrupted", ["--starts", "9"]),
                                                      (signal.SIGTERM, 143, "terminated", [])])  # the global search
def test_a_signal_stops_a_multi_start_within_2_s(warm_cache, tmp_path, sig, status, word, starts):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "slew.npz"
    env = {**os.environ, "TMPDIR": str(tmp)}
    # 9 starts: about 30 s of CPU on two threads uninterrupted (docs/slew.md)
    proc = subprocess.Popen([sys.executable, "-c", DRIVER, "slew", str(PROBLEM), *starts, "--workers", "2",
                             f"--opt={TEST_OPT}", "--no-progress", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    try:
        first = proc.stderr.readline()
        assert "solving a start" in first, first
        time.sleep(0.5)  # well inside the first starts
        t0 = time.perf_counter()
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=30)
        took = time.perf_counter() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == status
    assert took <= STOP_WITHIN, took
    lines = [ln for ln in stderr.splitlines() if "solving a start" not in ln]
    assert lines == [f"vscmg slew: {word}"], stderr
    assert "Traceback" not in stderr and stdout == ""
    assert not out.exists() and list(tmp.iterdir()) == []


def test_starts_beyond_the_files_cap_are_refused_on_the_command_line_too(tmp_path):
    over = str(MAX_STARTS + 1)
    code, _, err = run_main(["slew", str(PROBLEM), "--starts", over, "--no-progress"])
    assert code == 2 and "--starts" in err and over in err and str(MAX_STARTS) in err
    assert len(err.strip().splitlines()) == 1
    f = tmp_path / "p.toml"
    f.write_text(edit(PROBLEM.read_text(), "slew", "starts", over))
    code, _, err_file = run_main(["slew", str(f), "--no-progress"])
    assert code == 2 and "slew.starts" in err_file and str(MAX_STARTS) in err_file
    # the same words either way: one rule
    assert err.split("--starts")[1] == err_file.split("slew.starts")[1]
    with pytest.raises(ValueError, match=str(MAX_STARTS)):
        MultipleShooting(Backend.CASADI).solve(load_problem(PROBLEM), starts=MAX_STARTS + 1)
