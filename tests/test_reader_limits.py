"""The input reader's limits: what no input file can make it do (grow without bound, wait for ever,
recurse until the interpreter gives up), each refused in one line with exit status 2. Scenario, slew
and sweep files share the one reader, so each limit is checked on a scenario and on a sweep file."""

from __future__ import annotations

import os
import threading

import pytest

from cli_support import assert_refused, run_main
from conftest import scenario_path
from sweep_common import jitter_sweep

from vscmg.model.scenario import MAX_DEPTH, MAX_FILE_BYTES, load_scenario
from vscmg.model.validate import InputError

SCENARIO = scenario_path("balanced_wheels").read_text()
SWEEP = jitter_sweep("seed = 1\nN = 1", '"vscmg[0].Omega" = { uniform = [150.0, 400.0] }')

# (name, text added to a valid file, words of the refusal)
ATTACKS = [
    ("huge_integer", "huge = " + "9" * 5000 + "\n", ("integer", "digits")),
    ("deep_arrays", "deep = " + "[" * 100000 + "]" * 100000 + "\n", ("nested", "deep")),
    ("deep_inline_tables", "deep = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n", ("nested", "deep")),
    # parsed by the TOML reader without trouble, refused before anything else walks it
    ("moderately_deep_arrays", "deep = " + "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1) + "\n",
     ("nested", "deep")),
]


@pytest.mark.parametrize("name,extra,words", ATTACKS, ids=[a[0] for a in ATTACKS])
def test_a_scenario_beyond_the_reader_limits_is_one_line(tmp_path, name, extra, words):
    f = tmp_path / f"{name}.toml"
    f.write_text(extra + SCENARIO)
    assert_refused(*run_main(["simulate", str(f), "--backend", "casadi", "--no-progress"]), str(f), *words)


@pytest.mark.parametrize("name,extra,words", ATTACKS, ids=[a[0] for a in ATTACKS])
def test_a_sweep_beyond_the_reader_limits_is_one_line(tmp_path, name, extra, words):
    f = tmp_path / f"{name}.toml"
    f.write_text(extra + SWEEP)
    out = tmp_path / "r.csv"
    assert_refused(*run_main(["sweep", str(f), "--out", str(out), "--dry-run"]), str(f), *words)
    assert not out.exists()


def test_nesting_within_the_limit_is_read():
    """The depth limit refuses only what no vscmg file needs (a matrix is 2 deep); the key is named."""
    from vscmg.model.scenario import check_depth

    check_depth("f", {"a": {"b": _nest(MAX_DEPTH - 1)}})
    with pytest.raises(InputError, match=r"f: a\.b: .*nested"):
        check_depth("f", {"a": {"b": _nest(MAX_DEPTH)}})


def _nest(depth: int):
    v: object = 0
    for _ in range(depth):
        v = [v]
    return v


def test_a_device_is_refused_without_reading_it():
    """/dev/zero never ends: reading it would grow until memory runs out."""
    assert_refused(*run_main(["simulate", "/dev/zero", "--no-progress"]), "/dev/zero", "not a regular file")


def test_a_fifo_without_a_writer_is_refused_at_once(tmp_path):
    """Opening a FIFO waits for a writer: the reader must not even open it."""
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    result: list = []
    t = threading.Thread(target=lambda: result.append(run_main(["simulate", str(fifo), "--no-progress"])),
                         daemon=True)
    t.start()
    t.join(10.0)
    if t.is_alive():  # unblock the reader so the test process can end, then fail
        with open(fifo, "w"):
            pass
        t.join(10.0)
        pytest.fail("the reader waited for the FIFO's writer")
    assert_refused(*result[0], str(fifo), "not a regular file")


def test_a_file_larger_than_the_limit_is_refused_before_it_is_read(tmp_path):
    f = tmp_path / "big.toml"
    with open(f, "wb") as fh:  # sparse: the size is there, the bytes are not
        fh.truncate(MAX_FILE_BYTES + 1)
    assert_refused(*run_main(["simulate", str(f), "--no-progress"]), str(f), "larger than", "MB")


def test_a_file_at_the_limit_is_read(tmp_path):
    """The limit is on size, not a guess: a valid file padded with comments up to it loads."""
    f = tmp_path / "padded.toml"
    body = SCENARIO.encode()
    pad = MAX_FILE_BYTES - len(body)
    line = b"#" + b"x" * 998 + b"\n"
    f.write_bytes(body + line * (pad // len(line)) + b"#" * (pad % len(line)))
    assert f.stat().st_size == MAX_FILE_BYTES
    assert load_scenario(f).spacecraft.n == 3
