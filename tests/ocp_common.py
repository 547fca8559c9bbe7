"""Shared set-up of the slew tests: the reference problem, one method (compiled at -O1), its solution.

The compiled interval library is cached like every build, in the session's cache (conftest.py): the
first test compiles it once (-O1: speed is not what these tests measure).
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "examples" / "problems" / "slew_pyramid.toml"
TEST_OPT = "-O1"
