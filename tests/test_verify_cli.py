"""`vscmg verify [--json] [--devices N]`: the table or JSON, exit 0 when every check passes, 1 if any fails.

The real command runs for N = 1, 4 (the default subjects, seed3 and random4) and 6.
"""

from __future__ import annotations

import json
import subprocess
import sys
from types import SimpleNamespace

import pytest

from vscmg.verify import cli
from vscmg.verify.result import CheckResult


def _run(*args):
    return subprocess.run([sys.executable, "-m", "vscmg.cli.main", "verify", *args], capture_output=True,
                          text=True, timeout=600)


def test_verify_json_one_device_passes():
    p = _run("--json", "--devices", "1")
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    out = json.loads(p.stdout)
    assert out["passed"] is True and out["subjects"] == ["seed3", "random1"] and out["points"] == 1000
    kinds = {c["check"].split("/")[0] for c in out["checks"]}
    assert kinds == {"reduce", "seed-form", "balanced", "backsub", "massmatrix", "balance", "kane"}
    for c in out["checks"]:
        assert set(c) >= {"check", "subject", "method", "residual", "tol", "status", "detail"}
        assert c["status"] == "pass"


def test_table_and_exit_status_on_a_failure(monkeypatch, capsys):
    bad = [CheckResult("reduce/rotation: FC limit = BALANCED model", "seed3", "random 1000: value+Jacobian",
                       3e-3, 1e-12, False, ["value 3e-3"]),
           CheckResult("backsub/balanced: accel_backsub = M^-1 f", "seed3", "random 1000: energy norm",
                       1e-16, 1e-10, True)]
    monkeypatch.setattr(cli, "run", lambda subjects, npts, progress=None: (bad, {}))
    rc = cli.main(SimpleNamespace(json=False, devices=2, no_details=False))
    text = capsys.readouterr().out
    assert rc == 1
    assert "largest residual" in text and "FAIL" in text and "2 checks, 1 failed" in text
    rc = cli.main(SimpleNamespace(json=True, devices=2, no_details=False))
    assert rc == 1 and json.loads(capsys.readouterr().out)["passed"] is False


def test_bad_device_count():
    assert cli.main(SimpleNamespace(json=False, devices=0, no_details=False)) == 2


@pytest.mark.parametrize("n", [4, 6])
def test_verify_passes_for_four_and_six_devices(n):
    p = _run("--json", "--devices", str(n))
    assert p.returncode == 0 and json.loads(p.stdout)["passed"] is True
