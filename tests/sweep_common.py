"""Shared sweep file of the sweep tests: the seed's 2-device fully coupled scenario, both jitter models,
1000 RK4 steps, the jitter figures against the same spacecraft without imbalance."""

from __future__ import annotations

from conftest import scenario_path

BASE = scenario_path("jitter_fully_coupled").as_posix()


def jitter_sweep(sweep: str, random: str, head: str = "", tail: str = "") -> str:
    """The sweep file: ``sweep`` the keys of [sweep] (seed, N, log_every), ``random`` the lines of
    [sweep.random], ``head`` keys before the tables (name), ``tail`` tables after [collect]."""
    return f"""
scenario = "{BASE}"
{head}[sweep]
{sweep}
[sweep.grid]
"vscmg[*].model" = ["jitter_simple", "jitter_fully_coupled"]
"integrator.dt" = [1e-4]
"integrator.duration" = [0.1]
[sweep.random]
{random}
[collect]
figures = ["final_state", "drift", "jitter"]
reference = {{ "vscmg[*].U_s" = 0.0, "vscmg[*].U_d" = 0.0 }}
spectrum_bins = 16
{tail}"""
