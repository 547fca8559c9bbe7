"""Running the command line in tests: in this process (fast) or as a child process (signals, pipes,
file permissions), and the checks every refusal must pass."""

from __future__ import annotations

import contextlib
import ctypes
import io
import os
import subprocess
import sys
from pathlib import Path

from vscmg.cli.main import main

ROOT = Path(__file__).resolve().parents[1]

PR_CAPBSET_DROP = 24
CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH = 1, 2


def run_main(argv: list[str]) -> tuple[int, str, str]:
    """``vscmg ARGV`` in this process: (status, stdout, stderr); argparse's exits become a status."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as exc:
            status = exc.code
    return status, out.getvalue(), err.getvalue()


def without_root_file_access() -> None:
    """In a child before exec: as root, drop the capabilities that read and write any file regardless of
    its mode, so that chmod 000 and read-only folders refuse as they do for every other user."""
    if os.geteuid() != 0:
        return
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH):
        if libc.prctl(PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP) failed")


def vscmg_process(argv: list[str], *, unprivileged: bool = False, **kw) -> subprocess.Popen:
    """``python -m vscmg.cli.main ARGV`` as a child process (text pipes unless given)."""
    kw.setdefault("stdout", subprocess.PIPE)
    kw.setdefault("stderr", subprocess.PIPE)
    kw.setdefault("text", True)
    return subprocess.Popen([sys.executable, "-m", "vscmg.cli.main", *argv],
                            preexec_fn=without_root_file_access if unprivileged else None, **kw)


def run_process(argv: list[str], *, unprivileged: bool = False, timeout: float = 300, **kw) -> tuple[int, str, str]:
    p = vscmg_process(argv, unprivileged=unprivileged, **kw)
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


def assert_simulate_refuses(tmp_path: Path, name: str, text: str, *words: str) -> None:
    """``vscmg simulate`` of a scenario file holding ``text`` is refused (:func:`assert_refused`, the
    file's path and ``words`` in the line) and writes nothing."""
    f = tmp_path / f"{name}.toml"
    f.write_text(text)
    out = tmp_path / "traj.csv"
    status, stdout, stderr = run_main(["simulate", str(f), "--backend", "casadi", "--out", str(out), "--no-progress"])
    assert_refused(status, stdout, stderr, str(f), *words)
    assert not out.exists()


def assert_refused(status: int, out: str, err: str, *words: str) -> None:
    """Exit status 2, nothing on stdout, one line on stderr holding every one of ``words``, no traceback."""
    assert status == 2, (status, err)
    assert out == "", out
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])
