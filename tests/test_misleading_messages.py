"""Messages that must say what is wrong: a scheduler port out of range or an empty address, a file
name or key holding a newline (the message stays one line), the start-state figure that overflows
named by the rate or velocity that makes it overflow, not by the inertia or mass."""

from __future__ import annotations

import pytest

from cli_support import assert_refused, run_main
from conftest import scenario_path
from sweep_common import jitter_sweep
from toml_edit import edit

SCENARIO = scenario_path("balanced_wheels")
SWEEP = jitter_sweep("seed = 1\nN = 1", '"vscmg[0].Omega" = { uniform = [150.0, 400.0] }')


def _sweep(tmp_path, *extra):
    sw = tmp_path / "s.toml"
    sw.write_text(SWEEP)
    out = tmp_path / "r.csv"
    res = run_main(["sweep", str(sw), "--out", str(out), "--no-progress", *extra])
    return res, out


@pytest.mark.parametrize("port", ["99999", "65536", "0"])
def test_a_scheduler_port_out_of_range_is_named(tmp_path, port):
    pytest.importorskip("distributed")
    address = f"tcp://127.0.0.1:{port}"
    res, out = _sweep(tmp_path, "--scheduler", address)
    assert_refused(*res, "--scheduler", address, "port", "1-65535")
    assert "no answer" not in res[2] and not out.exists()


@pytest.mark.parametrize("address", ["", "   "])
def test_an_empty_scheduler_address_is_refused(tmp_path, address):
    """``--scheduler ''`` used to run the sweep on a LocalCluster and exit 0."""
    res, out = _sweep(tmp_path, "--scheduler", address)
    assert_refused(*res, "--scheduler", "empty")
    assert not out.exists()


def test_a_file_name_with_a_newline_stays_on_one_line(tmp_path):
    f = tmp_path / "two\nlines.toml"
    f.write_text(edit(SCENARIO.read_text(), "hub", "mHub", "-1"))
    status, out, err = run_main(["simulate", str(f), "--backend", "casadi", "--no-progress"])
    assert_refused(status, out, err, "two\\nlines.toml", "hub.mHub")


def test_a_missing_file_with_a_newline_stays_on_one_line(tmp_path):
    assert_refused(*run_main(["simulate", str(tmp_path / "a\nb\rc.toml")]), "a\\nb\\rc.toml", "not found")


def test_a_key_with_a_newline_stays_on_one_line(tmp_path):
    f = tmp_path / "key.toml"
    f.write_text(SCENARIO.read_text().replace("[hub]", '[hub]\n"bad\\nkey\\u2028x" = 1', 1))
    assert_refused(*run_main(["simulate", str(f), "--backend", "casadi", "--no-progress"]), str(f),
                   "hub.bad\\nkey\\u2028x", "unknown key")


def test_an_option_value_with_a_newline_stays_on_one_line():
    assert_refused(*run_main(["simulate", str(SCENARIO), "--log-every", "1\n2"]), "--log-every", "1\\n2")


def test_the_input_error_text_is_escaped_but_its_fields_are_not():
    from vscmg.model.validate import InputError

    e = InputError("a\nb", "k\tx", "bad\nvalue")
    assert str(e) == "a\\nb: k\\tx: bad\\nvalue"
    assert (e.source, e.key, e.problem) == ("a\nb", "k\tx", "bad\nvalue")


# (key, value): a start state whose figure overflows a double because of this rate or velocity
OVERFLOWING = [
    ("hub.omega_BN_BInit", "[1e160, 0.0, 0.0]", "rotational energy"),
    ("hub.v_CN_NInit", "[1e160, 0.0, 0.0]", "orbital energy"),
    ("hub.r_CN_NInit", "[1e306, 0.0, 0.0]", "orbital angular momentum"),
]


@pytest.mark.parametrize("key,value,what", OVERFLOWING, ids=[k for k, _, _ in OVERFLOWING])
def test_an_overflowing_start_state_names_the_rate_or_velocity(tmp_path, key, value, what):
    table, name = key.split(".")
    text = edit(SCENARIO.read_text(), table, name, value)
    if name == "r_CN_NInit":
        text = edit(text, "hub", "v_CN_NInit", "[0.0, 1e10, 0.0]")
    f = tmp_path / "fast.toml"
    f.write_text(text)
    status, out, err = run_main(["simulate", str(f), "--backend", "casadi", "--no-progress"])
    assert_refused(status, out, err, str(f), key, what, "overflows")
    assert "mHub" not in err and "IHubPntBc_B" not in err


def test_an_overflowing_mass_still_names_the_mass(tmp_path):
    f = tmp_path / "heavy.toml"
    f.write_text(edit(SCENARIO.read_text(), "hub", "mHub", "1e300"))
    assert_refused(*run_main(["simulate", str(f), "--backend", "casadi", "--no-progress"]), "hub.mHub", "overflows")
