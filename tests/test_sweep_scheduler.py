"""`vscmg sweep --scheduler`: an address that is not a scheduler is one line and exit status 2 within
--connect-timeout, before any case is prepared; nothing is written. Only 127.0.0.1 is used."""

from __future__ import annotations

import socket
import threading
import time

import pytest

pytest.importorskip("distributed", reason="sweeps need dask[distributed]: pip install -e .[test]")

from cli_support import assert_refused, run_main  # noqa: E402
from conftest import scenario_path  # noqa: E402

SWEEP = f"""scenario = "{scenario_path("balanced_wheels").as_posix()}"
[sweep.grid]
"hub.mHub" = [740.0, 760.0]
"""


class Server:
    """A TCP server on 127.0.0.1 that is not a Dask scheduler: ``silent`` accepts and never answers,
    ``ssh`` sends an SSH banner, ``http`` answers like a web server."""

    def __init__(self, kind: str):
        self.kind = kind
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.conns = []
        threading.Thread(target=self.serve, daemon=True).start()

    def serve(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.kind == "ssh":
                c.sendall(b"SSH-2.0-OpenSSH_9.6p1 Ubuntu-3ubuntu13\r\n")
            elif self.kind == "http":
                c.recv(1024)
                c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


def free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def sweep_with(tmp_path, address: str, *extra: str) -> tuple[tuple[int, str, str], float]:
    sw = tmp_path / "s.toml"
    sw.write_text(SWEEP)
    t0 = time.perf_counter()
    res = run_main(["sweep", str(sw), "--out", str(tmp_path / "r.csv"), "--scheduler", address, "--no-progress",
                    *extra])
    return res, time.perf_counter() - t0


@pytest.mark.parametrize("address,words", [
    ("foo", "not a scheduler address"),
    ("tcp://127.0.0.1", "not a scheduler address"),
])
def test_not_an_address(tmp_path, address, words):
    res, _ = sweep_with(tmp_path, address)
    assert_refused(*res, "--scheduler", address, words)
    assert not (tmp_path / "r.csv").exists() and not (tmp_path / "r.png").exists()


def test_a_refused_connection(tmp_path):
    address = f"tcp://127.0.0.1:{free_port()}"
    res, seconds = sweep_with(tmp_path, address, "--connect-timeout", "3")
    assert_refused(*res, "--scheduler", address)
    assert "refused" in res[2] or "no answer" in res[2]
    assert seconds < 10 and not (tmp_path / "r.csv").exists()


@pytest.mark.parametrize("kind", ["silent", "ssh", "http"])
def test_a_service_that_is_not_a_scheduler(tmp_path, kind):
    server = Server(kind)
    try:
        address = f"tcp://127.0.0.1:{server.port}"
        res, seconds = sweep_with(tmp_path, address, "--connect-timeout", "1.5")
    finally:
        server.close()
    assert_refused(*res, "--scheduler", address)
    if kind == "silent":
        assert "no answer within 1.5 s" in res[2]
    else:
        assert "not as a Dask scheduler" in res[2] and "EiB" not in res[2]
    assert seconds < 10 and not (tmp_path / "r.csv").exists()


def test_the_timeout_must_be_positive(tmp_path):
    res, _ = sweep_with(tmp_path, "tcp://127.0.0.1:1", "--connect-timeout", "0")
    assert_refused(*res, "--connect-timeout")


def test_a_real_scheduler_runs_the_sweep(tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        (status, out, err), _ = sweep_with(tmp_path, cluster.scheduler_address, "--no-plot")
    assert status == 0, err
    assert "2 cases; ran 2" in out and (tmp_path / "r.csv").read_text().count("\n") == 3
