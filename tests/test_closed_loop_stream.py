"""The closed loop's ``--out``, streamed as the open loop's is (vscmg.sim.stream.TrajectoryFile): written
to a temporary folder beside the target while the run flies, moved into place when it is complete,
and equal to the result held in memory (the columns of ``ClosedLoopResult.columns``, the arrays of
``extra_arrays``); an interrupt leaves nothing. (A non-finite state: tests/test_control_cli.py; a full
disk: tests/test_full_disk.py.)"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vscmg.model.control_table import Schedule
from vscmg.model.scenario import load_scenario
from vscmg.sim.closed_loop import simulate_closed_loop

from control_cases import case_path


def _scenario(schedule: Schedule, duration: float = 1.5):
    sc = load_scenario(case_path("pyramid_slew60"))
    return dataclasses.replace(sc, control=dataclasses.replace(sc.control, schedule=schedule),
                               integrator=dataclasses.replace(sc.integrator, duration=duration))


@pytest.mark.parametrize("schedule", list(Schedule), ids=lambda s: s.value)
@pytest.mark.parametrize("log_every", [1, 7])
def test_the_streamed_file_equals_the_result(tmp_path, schedule, log_every):
    """Every logged row (t, state, figures, the commands held from it; 17 significant digits read back
    to the same doubles) and, in the .npz, every FSW call's outputs, as the result holds them."""
    sc = _scenario(schedule)
    csv, npz = tmp_path / "run.csv", tmp_path / "run.npz"
    res = simulate_closed_loop(sc, "casadi", log_every, progress=False, out=str(csv))
    names, table = res.columns()
    header = csv.read_text().splitlines()[0].split(",")
    assert header == names
    np.testing.assert_array_equal(np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2), table)
    assert np.isnan(table[-1, names.index("delta")]) == (schedule is Schedule.FSW_FIRST)  # no call at the end
    res = simulate_closed_loop(sc, "casadi", log_every, progress=False, out=str(npz))
    with np.load(npz) as d:
        want = {"t": res.t, "x": res.x, "state_names": np.array(res.layout.state_names()), **res.energy,
                **res.extra_arrays()}
        assert list(d.keys()) == list(want)
        for k, v in want.items():
            np.testing.assert_array_equal(d[k], v, err_msg=k)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.npz"]


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_written_while_flying_and_nothing_left_by_an_interrupt(tmp_path, suffix):
    """After the first block of FSW periods (128 of them here) its rows are in the temporary folder
    (more than a file buffer of them: on disk), not yet in the target; a KeyboardInterrupt then (as
    SIGINT raises it) removes the folder and writes nothing."""
    from vscmg.model.build import build_model
    from vscmg.sim.closed_loop import ClosedLoop

    out = tmp_path / f"run{suffix}"
    sc = _scenario(Schedule.DYN_FIRST)
    model = build_model(sc.spacecraft)
    rows_bytes = 128 * 8 * model.layout.nx  # the states alone of the first block's rows, as doubles

    def progress(_steps):
        part = [p for p in tmp_path.iterdir() if p.name.startswith(".vscmg-out-")]
        assert len(part) == 1 and not out.exists()
        assert sum(f.stat().st_size for f in part[0].iterdir()) > rows_bytes
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        ClosedLoop(model, sc).run(progress=progress, out=out)
    assert list(tmp_path.iterdir()) == []
