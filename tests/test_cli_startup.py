"""Start-up of the command line: ``vscmg --help`` imports no sub-command, a sub-command imports only
itself (issue 19: the listing imported every sub-command, all of ocp and verify, 0.76 s).

Checked by what is imported (sys.modules in a fresh interpreter), not by timing."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from vscmg.cli.main import SUBCOMMANDS

PROBE = """
import contextlib, io, json, sys
from vscmg.cli.main import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    try:
        main({argv!r})
    except SystemExit:
        pass
print(json.dumps({{"out": out.getvalue(), "modules": sorted(sys.modules)}}))
"""


def _probe(argv: list[str]) -> tuple[str, set[str]]:
    res = subprocess.run([sys.executable, "-c", PROBE.format(argv=argv)], capture_output=True, text=True, check=True)
    data = json.loads(res.stdout.splitlines()[-1])
    return data["out"], set(data["modules"])


def test_the_listing_imports_no_sub_command():
    out, modules = _probe(["--help"])
    for name, module, summary in SUBCOMMANDS:
        assert name in out and summary.split()[0] in out, name
        assert module not in modules, module
    assert "casadi" not in modules and "numpy" not in modules


@pytest.mark.parametrize("name,module", [(n, m) for n, m, _ in SUBCOMMANDS])
def test_a_sub_command_imports_only_itself(name, module):
    out, modules = _probe([name, "--help"])
    assert f"usage: vscmg {name}" in out
    assert module in modules
    others = {m for n, m, _ in SUBCOMMANDS if n != name}
    assert not modules & others, modules & others
