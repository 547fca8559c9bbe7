"""Inputs that used to end in a traceback or a raw library warning, each now one line and exit status 2
before any work: an FSW period that overflows the step count, compiler flags that make no library,
a slew grid too coarse for its end conditions, a sweep resumed onto an --out that is not a results
table."""

from __future__ import annotations

import pytest

from cli_support import assert_refused, assert_simulate_refuses, run_main
from control_cases import case_path
from ocp_common import PROBLEM
from sweep_common import jitter_sweep
from toml_edit import edit

from vscmg.codegen import compiler_available
from vscmg.model.validate import InputError


@pytest.mark.parametrize("value", ["1e300", "1e12"])
def test_an_fsw_period_of_more_steps_than_a_run_is_refused(tmp_path, value):
    """1e300 / dt overflowed round() (OverflowError); 1e12 s is 1e15 steps of 1 ms."""
    text = edit(case_path("pyramid_slew60").read_text(), "control", "fsw_dt", value)
    assert_simulate_refuses(tmp_path, "long_period", text, "control.fsw_dt", "steps")


NO_LIBRARY = ["-E", "-S", "-fsyntax-only", "-c", "-O2 -E"]


@pytest.mark.skipif(not compiler_available(), reason="needs a C compiler")
@pytest.mark.parametrize("opt", NO_LIBRARY)
def test_compiler_flags_that_make_no_library_are_refused_before_the_solve(opt):
    """Each flag is one the compiler takes, so the probe of single flags let them through and the build
    then found no library (FileNotFoundError)."""
    status, out, err = run_main(["slew", str(PROBLEM), f"--opt={opt}", "--no-progress"])
    assert_refused(status, out, err, str(PROBLEM), "--opt", "no shared library")


@pytest.mark.skipif(not compiler_available(), reason="needs a C compiler")
def test_the_library_probe_accepts_optimisation_flags():
    from vscmg.codegen.build import find_compiler, makes_library

    cc = find_compiler()
    assert makes_library(cc, "-O1") and makes_library(cc, "-O3 -fno-math-errno")
    assert not makes_library(cc, "-E")


def _problem_text(intervals: int) -> str:
    return edit(PROBLEM.read_text(), "slew", "intervals", str(intervals))


@pytest.mark.parametrize("intervals", [1])
def test_a_slew_grid_too_coarse_for_its_end_is_refused_before_building(tmp_path, intervals):
    """The pyramid (4 devices) fixes 6 + 4 numbers at the end; one interval has 8 torques: CasADi
    printed "NLP is overconstrained" warnings before the failed solve's message."""
    f = tmp_path / "coarse.toml"
    f.write_text(_problem_text(intervals))
    status, out, err = run_main(["slew", str(f), "--no-progress", "--backend", "casadi"])
    assert_refused(status, out, err, str(f), "slew.intervals", "at least 2")
    assert "CasADi" not in err and "WARNING" not in err


def test_the_coarsest_grid_that_can_meet_the_end_is_accepted(tmp_path):
    from vscmg.ocp import load_problem

    f = tmp_path / "two.toml"
    f.write_text(_problem_text(2))
    assert load_problem(f).intervals == 2


@pytest.mark.parametrize("n,free,need", [(1, False, 4), (1, True, 3), (2, False, 2), (3, False, 2), (4, False, 2),
                                         (6, False, 1)])
def test_the_fewest_intervals_count_the_end_against_the_torques(n, free, need):
    """need = ceil((6 + n - free) / (2 n)): the end conditions against the torques (and a free duration)."""
    import dataclasses

    from vscmg.ocp import load_problem

    base = load_problem(PROBLEM)
    sc = _devices(base.spacecraft, n)
    kw = dict(duration_min=10.0, duration_max=40.0, time_weight=0.1) if free else {}
    ok = dataclasses.replace(base, spacecraft=sc, intervals=need, **kw)
    assert ok.intervals == need
    if need > 1:
        with pytest.raises(InputError, match=f"slew.intervals: .*at least {need} needed"):
            dataclasses.replace(base, spacecraft=sc, intervals=need - 1, **kw)


def _devices(sc, n: int):
    import dataclasses

    devs = list(sc.vscmgs)
    while len(devs) < n:
        devs.append(devs[len(devs) % len(sc.vscmgs)])
    return dataclasses.replace(sc, vscmgs=tuple(devs[:n]))


@pytest.mark.parametrize("suffix,content", [(".parquet", b"this is not parquet\n"), (".csv", b"\xff\xfe\x00bin")])
def test_resuming_onto_an_out_that_is_not_a_results_table_is_refused(tmp_path, suffix, content):
    pytest.importorskip("distributed")
    if suffix == ".parquet":
        pytest.importorskip("pyarrow")
    sw = tmp_path / "s.toml"
    sw.write_text(jitter_sweep("seed = 1\nN = 1", '"vscmg[0].Omega" = { uniform = [150.0, 400.0] }'))
    out = tmp_path / f"r{suffix}"
    out.write_bytes(content)
    status, stdout, err = run_main(["sweep", str(sw), "--out", str(out), "--no-plot", "--no-progress"])
    assert_refused(status, stdout, err, str(out), "--out", "cannot be read", "results table")
    assert out.read_bytes() == content  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["s.toml", out.name])
