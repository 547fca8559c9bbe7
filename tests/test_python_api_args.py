"""The public Python functions check their arguments: a wrong type is a TypeError naming the function and
the argument (a path where a loaded object is expected says which loader to use), a bad value an
InputError naming the argument, before any work, and never an AttributeError from deep inside. A file
descriptor is not a file name: ``load_scenario(1)`` must not read (and close) the caller's stdout."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from conftest import scenario_path
from ocp_common import PROBLEM

from vscmg.model.build import build_model
from vscmg.model.params import ParamMode
from vscmg.model.scenario import load_scenario, scenario_from_dict
from vscmg.model.validate import InputError
from vscmg.sim import simulate

SCENARIO = scenario_path("balanced_wheels")


@pytest.mark.parametrize("fd", [0, 1, 2, True])
def test_a_file_descriptor_is_not_a_file_name(fd):
    before = [os.fstat(k).st_ino for k in (0, 1, 2)]
    with pytest.raises(TypeError, match=r"load_scenario: path must be a file name"):
        load_scenario(fd)
    assert [os.fstat(k).st_ino for k in (0, 1, 2)] == before  # still open, the same files
    print("stdout still works", file=sys.stdout, flush=True)


def test_load_scenario_takes_str_and_pathlike():
    assert load_scenario(str(SCENARIO)).name == load_scenario(Path(SCENARIO)).name == "balanced_wheels"


@pytest.mark.parametrize("bad", [None, b"x.toml", 3.5, ["a.toml"]])
def test_every_reader_refuses_what_is_not_a_file_name(bad):
    from vscmg.ocp import load_problem
    from vscmg.sweep import load_sweep

    for load in (load_scenario, load_problem, load_sweep):
        with pytest.raises(TypeError, match="path must be a file name"):
            load(bad)


@pytest.mark.parametrize("data", ["text", ["hub"], None, 3])
def test_scenario_from_dict_wants_a_dict(data):
    with pytest.raises(TypeError, match=r"scenario_from_dict: data must be a dict"):
        scenario_from_dict(data)


def test_scenario_from_dict_wants_a_text_source():
    import tomllib

    with pytest.raises(TypeError, match=r"scenario_from_dict: source must be a str"):
        scenario_from_dict(tomllib.loads(SCENARIO.read_text()), source=SCENARIO)


@pytest.mark.parametrize("arg", ["in.toml", Path("in.toml")])
def test_simulate_given_a_path_says_load_it(arg):
    with pytest.raises(TypeError, match=r"simulate: scenario must be a Scenario.*load it with load_scenario"):
        simulate(arg)


@pytest.mark.parametrize("arg", [None, 3, {}])
def test_simulate_given_no_scenario(arg):
    with pytest.raises(TypeError, match=r"simulate: scenario must be a Scenario"):
        simulate(arg)


def test_simulate_given_a_spacecraft_says_which_to_give():
    sc = load_scenario(SCENARIO)
    with pytest.raises(TypeError, match=r"simulate: scenario must be a Scenario.*Spacecraft"):
        simulate(sc.spacecraft)


@pytest.mark.parametrize("kw,words", [
    ({"log_every": 0}, "log_every"), ({"log_every": 2.5}, "log_every"), ({"log_every": True}, "log_every"),
    ({"keep": -1}, "keep"), ({"keep": "all"}, "keep"), ({"backend": "gpu"}, "backend"),
    ({"model": "model"}, "model"), ({"out": 3}, "out"),
])
def test_simulate_checks_its_options(kw, words):
    sc = load_scenario(SCENARIO)
    with pytest.raises((TypeError, InputError), match=rf"simulate: {words}|simulate: .*{words}"):
        simulate(sc, **kw)


@pytest.mark.parametrize("arg,words", [
    (None, "got None"), ("in.toml", "load it with load_scenario"), (3, "got int 3")])
def test_build_model_checks_its_spacecraft(arg, words):
    with pytest.raises(TypeError, match=rf"build_model: sc must be a Spacecraft.*{words}"):
        build_model(arg)


def test_build_model_given_a_scenario_says_give_its_spacecraft():
    with pytest.raises(TypeError, match=r"build_model: sc must be a Spacecraft.*scenario\.spacecraft"):
        build_model(load_scenario(SCENARIO))


def test_build_model_checks_its_param_mode():
    sc = load_scenario(SCENARIO).spacecraft
    with pytest.raises((TypeError, ValueError), match="build_model: param_mode"):
        build_model(sc, "bakd")
    # the word is the mode (before, any word but the enum built the VECTOR model)
    assert build_model(sc, "baked").param_mode is ParamMode.BAKED


@pytest.mark.parametrize("arg,words", [("p.toml", "load it with load_problem"), (PROBLEM, "load it with load_problem"),
                                       (None, "got None")])
def test_multiple_shooting_solve_checks_its_problem(arg, words):
    from vscmg.codegen import Backend
    from vscmg.ocp import MultipleShooting

    with pytest.raises(TypeError, match=rf"MultipleShooting.solve: problem must be a SlewProblem.*{words}"):
        MultipleShooting(Backend.CASADI).solve(arg)


def test_multiple_shooting_solve_given_a_scenario():
    from vscmg.codegen import Backend
    from vscmg.ocp import MultipleShooting

    with pytest.raises(TypeError, match="MultipleShooting.solve: problem must be a SlewProblem"):
        MultipleShooting(Backend.CASADI).solve(load_scenario(SCENARIO))
