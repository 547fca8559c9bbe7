"""Sweep files: keys, grids, random draws, case hashes and bad input (no Dask needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vscmg.model.library import pyramid
from vscmg.model.scenario import scenario_from_dict
from vscmg.model.validate import InputError
from vscmg.sweep.spec import load_sweep

from conftest import ROOT, scenario_path

EXAMPLES = ROOT / "examples" / "sweeps"
PROBLEM = ROOT / "examples" / "problems" / "slew_pyramid.toml"


def write(tmp_path, text: str, name: str = "sweep.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = f'scenario = "{scenario_path("jitter_fully_coupled").as_posix()}"\n'


def test_grid_times_random_draws_paired(tmp_path):
    sw = load_sweep(write(tmp_path, BASE + """
[sweep]
seed = 3
N = 4
[sweep.grid]
"vscmg[*].model" = ["jitter_simple", "jitter_fully_coupled"]
"hub.mHub" = [700.0, 800.0]
[sweep.random]
"vscmg[0].Omega" = { uniform = [100.0, 200.0] }
"vscmg[1].U_d" = { normal = [0.01, 0.001] }
"vscmg[1].U_s" = { loguniform = [1e-6, 1e-2] }
"""))
    cases = sw.cases()
    assert len(cases) == sw.n_cases == 2 * 2 * 4
    assert [c.index for c in cases] == list(range(16))
    # every grid point sees the same draws
    by_draw = {}
    for c in cases:
        d = {k: v for k, v in c.values.items() if k.startswith("vscmg[0]") or k.startswith("vscmg[1]")}
        by_draw.setdefault(c.draw, []).append(d)
    assert all(all(x == v[0] for x in v) for v in by_draw.values())
    om = [c.values["vscmg[0].Omega"] for c in cases]
    assert all(100.0 <= x <= 200.0 for x in om)
    us = [c.values["vscmg[1].U_s"] for c in cases]
    assert all(1e-6 <= x <= 1e-2 for x in us)
    assert len({c.hash for c in cases}) == 16
    # the tables of a case: values written in, for every device with [*]
    data, ref = sw.case_tables(cases[5].values)
    assert ref is None
    assert data["hub"]["mHub"] == cases[5].values["hub.mHub"]
    assert all(d["model"] == cases[5].values["vscmg[*].model"] for d in data["vscmg"])
    assert data["vscmg"][0]["Omega"] == cases[5].values["vscmg[0].Omega"]
    scenario_from_dict(data, "case")  # a valid scenario


def test_draws_do_not_depend_on_N_and_hashes_are_stable(tmp_path):
    text = BASE + """
[sweep]
seed = 11
N = {N}
[sweep.random]
"vscmg[0].Omega" = {{ uniform = [100.0, 200.0] }}
"hub.omega_BN_BInit[2]" = {{ normal = [0.0, 0.01] }}
"""
    a = load_sweep(write(tmp_path, text.format(N=5), "a.toml")).cases()
    b = load_sweep(write(tmp_path, text.format(N=9), "b.toml")).cases()
    assert [c.values for c in a] == [c.values for c in b[:5]]
    assert [c.hash for c in a] == [c.hash for c in b[:5]]  # a larger N extends the same sweep
    c = load_sweep(write(tmp_path, text.format(N=5).replace("seed = 11", "seed = 12"), "c.toml")).cases()
    assert [x.hash for x in c] != [x.hash for x in a]


def test_vector_element_and_reference(tmp_path):
    sw = load_sweep(write(tmp_path, BASE + """
[sweep.grid]
"hub.omega_BN_BInit[1]" = { linspace = [0.0, 0.02, 3] }
"vscmg[1].rGB_B" = [[0.0, 0.0, 0.0], [0.1, 0.1, 0.1]]
[collect]
figures = ["jitter"]
reference = { "vscmg[*].U_s" = 0.0, "vscmg[*].U_d" = 0.0 }
"""))
    cases = sw.cases()
    assert len(cases) == 6 and cases[0].draw is None
    data, ref = sw.case_tables(cases[5].values)
    assert data["hub"]["omega_BN_BInit"][1] == pytest.approx(0.02)
    assert data["hub"]["omega_BN_BInit"][0] == sw.base["hub"]["omega_BN_BInit"][0]
    assert data["vscmg"][1]["rGB_B"] == [0.1, 0.1, 0.1]
    assert all(d["U_s"] == 0.0 and d["U_d"] == 0.0 for d in ref["vscmg"])
    assert ref["hub"] == data["hub"]


@pytest.mark.parametrize("skew", [40.0, 54.7356103172453, 70.0])
def test_pyramid_skew_key_matches_the_library_pyramid(tmp_path, skew):
    sw = load_sweep(write(tmp_path, f'problem = "{PROBLEM.as_posix()}"\n[sweep.grid]\n"pyramid.skew_deg" = [{skew}]\n'))
    data, _ = sw.case_tables(sw.cases()[0].values)
    ref = pyramid(4, skew)
    for d, v in zip(data["vscmg"], ref.vscmgs):
        for k in ("rGB_B", "gsHat0_B", "gtHat0_B", "ggHat_B"):
            np.testing.assert_allclose(d[k], getattr(v, k), atol=1e-15)
        gg = np.asarray(d["ggHat_B"])
        assert math.degrees(math.acos(gg[2])) == pytest.approx(skew)


def test_shipped_examples_parse():
    mc = load_sweep(EXAMPLES / "jitter_monte_carlo.toml")
    assert mc.n_cases == 1000 and mc.kind == "scenario" and len(mc.random) == 9
    assert mc.summary["compare"] == "vscmg[*].model"
    trade = load_sweep(EXAMPLES / "slew_skew_trade.toml")
    assert trade.kind == "slew"
    skews = [c.values["pyramid.skew_deg"] for c in trade.cases()]
    assert skews[0] == 40.0 and skews[-1] == 70.0
    data, _ = trade.case_tables(trade.cases()[0].values)
    assert data["slew"]["starts"] == 4 and isinstance(data["slew"]["starts"], int)  # an optional key, added


def test_an_optional_slew_key_not_in_the_base_is_still_refused_when_unknown(tmp_path):
    from vscmg.model.validate import InputError

    with pytest.raises(InputError, match="has no key 'startz'"):
        load_sweep(write(tmp_path, f'problem = "{PROBLEM.as_posix()}"\n[sweep.grid]\n"slew.startz" = [4]\n'))


BAD = [
    ("", "scenario", "exactly one of"),
    ("[sweep.grid]\n\"hub.nope\" = [1.0]\n", "sweep.grid.hub.nope", "unknown key"),
    ("[sweep.grid]\n\"vscmg[7].U_s\" = [1.0]\n", "sweep.grid.vscmg[7].U_s", "no device 7"),
    ("[sweep.grid]\n\"hub.r_BcB_B[3]\" = [1.0]\n", "sweep.grid.hub.r_BcB_B[3]", "no element 3"),
    ("[sweep.grid]\n\"hub.mHub\" = []\n", "sweep.grid.hub.mHub", "non-empty"),
    ("[sweep.grid]\n\"hub.mHub\" = [\"a\"]\n", "sweep.grid.hub.mHub[0]", "finite number"),
    ("[sweep.random]\n\"hub.mHub\" = { uniform = [2.0, 1.0] }\n[sweep]\nN = 3\n", "sweep.random.hub.mHub", "low <= high"),
    ("[sweep.random]\n\"hub.mHub\" = { beta = [2.0, 1.0] }\n", "sweep.random.hub.mHub", "expected"),
    ("[sweep.random]\n\"hub.mHub\" = { uniform = [1.0, 2.0] }\n", "sweep.N", "positive integer"),
    ("[sweep]\nN = 3\n", "sweep", "nothing to vary"),
    ("[sweep.grid]\n\"slew.duration\" = [1.0]\n", "sweep.grid.slew.duration", "need a slew problem"),
    ("[sweep.grid]\n\"hub.mHub\" = [1.0]\n[collect]\nfigures = [\"jitter\"]\n", "collect.reference", "reference"),
    ("[sweep.grid]\n\"hub.mHub\" = [1.0]\n[collect]\nfigures = [\"nope\"]\n", "collect.figures", "unknown figure"),
    ("[sweep.grid]\n\"hub.mHub\" = [1.0]\n[summary]\ncompare = \"hub.mHub\"\n", "summary.compare", "random"),
    ("[sweep.grid]\n\"hub.mHub\" = [1.0]\nextra = 1\n", "sweep.grid.extra", "not a key"),
    ("[sweeps]\n", "sweeps", "unknown key"),
]


@pytest.mark.parametrize("body,key,problem", BAD)
def test_bad_sweep_files_name_the_key(tmp_path, body, key, problem):
    text = (BASE if not body.startswith("[sweep.grid]\n\"slew") else BASE) + body
    if key == "scenario":
        text = body
    p = write(tmp_path, text)
    with pytest.raises(InputError) as e:
        load_sweep(p)
    assert e.value.source == str(p)
    assert e.value.key == key, str(e.value)
    assert problem in e.value.problem, str(e.value)


def test_missing_base_file(tmp_path):
    p = write(tmp_path, 'scenario = "nope.toml"\n[sweep.grid]\n"hub.mHub" = [1.0]\n')
    with pytest.raises(InputError, match="file not found"):
        load_sweep(p)


def test_an_mpc_base_scenario_is_refused(tmp_path):
    """A sweep flies its cases open loop or through [control]; an [mpc] base is refused up front, naming
    the base file and the table, not flown open loop."""
    base = ROOT / "examples" / "mpc" / "pyramid_slew60_receding.toml"
    p = write(tmp_path, f'scenario = "{base}"\n[sweep.grid]\n"hub.mHub" = [700.0, 750.0]\n')
    with pytest.raises(InputError, match=r"\[mpc\]") as e:
        load_sweep(p)
    assert e.value.key == "mpc" and str(base) in str(e.value)
