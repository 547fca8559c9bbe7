"""The simulator's loop: the generated C loop against the CasADi path, trajectories streamed to --out
with bounded memory, and a non-finite state stopping the run (exit 1, step and time named, nothing
written, never NaN in JSON).

Reference values: the seed's truth for the final state (tolerance 1e-7 relative, the seed's own);
the CasADi virtual machine's fold for the compiled loop (the same operations: 1e-13 relative).
"""

from __future__ import annotations

import contextlib
import io
import json
import tracemalloc

import numpy as np
import pytest

from vscmg.cli.main import main
from vscmg.codegen import compiler_available
from vscmg.model.build import model_initial_state
from vscmg.model.params import initial_command
from vscmg.model.scenario import load_scenario
from vscmg.sim import Backend, NonFiniteState, Simulator, prepare_model, simulate

from conftest import SEED_TRUTH, scenario_path
from toml_edit import edit

needs_cc = pytest.mark.skipif(not compiler_available(), reason="no C compiler")
SEED_TOL = 1e-7  # the seed's tolerance on position and attitude (relative)
SAME_OPS_TOL = 1e-13  # compiled loop against the VM: the same IEEE operations (the codegen bound)


def _rel(a, b) -> float:
    return float(np.linalg.norm(np.subtract(a, b)) / np.linalg.norm(b))


def _cli(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, out.getvalue(), err.getvalue()


@needs_cc
@pytest.mark.parametrize("log_every", [1, 7])
def test_compiled_loop_equals_the_casadi_path(log_every):
    """The generated rk4_run (steps, logging, energy at the logged samples) against fold/mapaccum and
    the energy map on the symbolic Functions, with a partial last block (1000 = 142*7 + 6)."""
    scn = load_scenario(scenario_path("jitter_fully_coupled_gravity"))
    comp = simulate(scn, Backend.COMPILED, log_every=log_every, progress=False)
    vm = simulate(scn, Backend.CASADI, log_every=log_every, progress=False)
    np.testing.assert_array_equal(comp.t, vm.t)
    assert comp.x.shape == vm.x.shape == (1 + 1000 // log_every + (1000 % log_every > 0), comp.layout.nx)
    scale = np.abs(vm.x).max(axis=0)
    assert np.max(np.abs(comp.x - vm.x) / np.where(scale > 0, scale, 1)) < SAME_OPS_TOL
    for k, e in vm.energy.items():
        assert np.max(np.abs(comp.energy[k] - e)) <= SAME_OPS_TOL * np.abs(e).max(), k
    r, s = SEED_TRUTH["jitter_fully_coupled_gravity"]
    assert _rel(comp.state("r_BN_N"), r) < SEED_TOL and _rel(comp.state("sigma_BN"), s) < SEED_TOL


@pytest.mark.parametrize("backend", [Backend.COMPILED, Backend.CASADI])
def test_energy_only_where_kept(backend, monkeypatch):
    """With nothing streaming the trajectory, the energy figures are evaluated at the kept samples only
    (the command line's keep=2: the first, the last and one between of 1001; the loop runs without them), with the same numbers as a run that
    evaluates them at every sample (the same Function at the same states: bit for bit)."""
    if backend is Backend.COMPILED and not compiler_available():
        pytest.skip("no C compiler")
    scn = load_scenario(scenario_path("jitter_fully_coupled_gravity"))
    asked = []
    blocks = Simulator.blocks

    def spy(self, *args, **kw):
        asked.append(kw.get("energy", True))
        return blocks(self, *args, **kw)

    monkeypatch.setattr(Simulator, "blocks", spy)
    few = simulate(scn, backend, progress=False, keep=2)
    every = simulate(scn, backend, progress=False)
    assert asked == [False, True]
    assert len(few.t) == 3 and len(every.t) == 1001
    idx = np.searchsorted(every.t, few.t)
    np.testing.assert_array_equal(every.t[idx], few.t)
    np.testing.assert_array_equal(few.x, every.x[idx])
    for k, e in every.energy.items():
        np.testing.assert_array_equal(few.energy[k], e[idx], err_msg=k)


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_streamed_file_holds_every_sample(tmp_path, suffix):
    """--out streams the trajectory: every logged sample, the seed's truth in its last row."""
    out = tmp_path / f"traj{suffix}"
    status, _, _ = _cli(["simulate", str(scenario_path("balanced_wheels")), "--out", str(out), "--log-every", "3",
                         "--no-progress", "--json"])
    assert status == 0
    if suffix == ".csv":
        names = out.read_text().splitlines()[0].split(",")
        data = np.loadtxt(out, delimiter=",", skiprows=1)
        t, x = data[:, 0], data[:, 1:1 + 21]
        rot = data[:, names.index("totRotEnergy")]
    else:
        z = np.load(out)
        assert list(z["state_names"])[:3] == ["r_BN_N[0]", "r_BN_N[1]", "r_BN_N[2]"]
        t, x, rot = z["t"], z["x"], z["totRotEnergy"]
        assert z["totRotAngMomPntC_N"].shape == (len(t), 3)
    assert len(t) == 1 + 333 + 1 and t[0] == 0 and t[-1] == pytest.approx(1.0)  # 1000 = 333*3 + 1
    assert np.all(np.diff(t) > 0)
    r, s = SEED_TRUTH["balanced_wheels"]
    assert _rel(x[-1, 0:3], r) < SEED_TOL and _rel(x[-1, 6:9], s) < SEED_TOL
    assert abs(rot[-1] - rot[0]) < 1e-10 * abs(rot[0])  # balanced_wheels conserves it (the seed's bound)
    assert [p.name for p in tmp_path.iterdir()] == [out.name]  # no temporary left


@needs_cc
def test_memory_stays_bounded_by_a_block(tmp_path):
    """`vscmg simulate --out long.npz` of 200000 steps logged at every step: the trajectory is 48 MB
    (200001 samples of 30 reals); the run's Python allocations peak at a few blocks (each at most 2000
    samples, 0.5 MB). (Before streaming the whole trajectory was held, stacked and copied: several
    times 48 MB.)"""
    scn = tmp_path / "long.toml"
    scn.write_text(edit(scenario_path("balanced_wheels").read_text(), "integrator", "duration", "200.0"))
    out = tmp_path / "long.npz"
    _cli(["simulate", str(scn), "--out", str(out), "--no-progress", "--backend", "compiled"])  # compile first
    tracemalloc.start()
    try:
        status, stdout, _ = _cli(["simulate", str(scn), "--out", str(out), "--no-progress", "--json",
                                  "--backend", "compiled"])
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert status == 0
    size = out.stat().st_size
    assert size > 200001 * 30 * 8
    assert peak < 8e6, f"peak {peak / 1e6:.1f} MB for a {size / 1e6:.0f} MB trajectory"
    z = np.load(out, mmap_mode="r")
    assert z["x"].shape == (200001, 21)
    np.testing.assert_array_equal(z["x"][-1, 0:3], json.loads(stdout)["r_BN_N"])


def _diverging(tmp_path, duration: float) -> str:
    """balanced_wheels with 1 s steps: RK4 is unstable on the 209 rad/s wheels' gyroscopic mode and the
    state grows past the largest double within a few tens of steps."""
    text = scenario_path("balanced_wheels").read_text()
    text = edit(edit(text, "integrator", "dt", "1.0"), "integrator", "duration", repr(duration))
    p = tmp_path / f"diverging_{int(duration)}.toml"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("backend", ["compiled", "casadi"])
def test_huge_wheel_speed_stops_the_run(tmp_path, backend):
    """Omega = 1e300 (issue 14): the wheel's energy at the start (J Omega^2) is already inf, and the first
    step is not finite. Exit 1, one line naming the first of them (the start's figure, step 0) and its
    time, no trajectory file, no JSON (no NaN on stdout)."""
    if backend == "compiled" and not compiler_available():
        pytest.skip("no C compiler")
    text = edit(scenario_path("balanced_wheels").read_text(), "vscmg", "Omega", "1e300")
    scn = tmp_path / "omega.toml"
    scn.write_text(text)
    out = tmp_path / "t.csv"
    status, stdout, stderr = _cli(["simulate", str(scn), "--json", "--out", str(out), "--backend", backend,
                                   "--no-progress"])
    assert status == 1
    assert stdout == "" and "NaN" not in stderr
    assert stderr.count("\n") == 1 and "omega.toml" in stderr
    assert "the totRotEnergy figure is not finite at step 0 (t = 0 s)" in stderr
    assert list(tmp_path.iterdir()) == [scn]


def test_divergence_is_caught_at_its_step(tmp_path):
    """The step named is the first non-finite one, found inside a logged block (log every 10): the
    run to the step before ends finite, and both backends name the same step."""
    steps = {}
    for backend in (["compiled"] if compiler_available() else []) + ["casadi"]:
        with pytest.raises(NonFiniteState) as exc:
            simulate(load_scenario(_diverging(tmp_path, 100.0)), Backend(backend), log_every=10, progress=False)
        steps[backend] = exc.value.step
        assert exc.value.t == pytest.approx(exc.value.step * 1.0)
    k = steps["casadi"]
    assert len(set(steps.values())) == 1 and 1 < k < 100 and k % 10 != 0
    before = simulate(load_scenario(_diverging(tmp_path, float(k - 1))), Backend.CASADI, log_every=10,
                      progress=False)
    assert np.isfinite(before.x).all() and before.steps == k - 1


@needs_cc
def test_simulator_blocks_stop_before_the_bad_sample():
    """Simulator.blocks yields the finite samples, then raises: nothing non-finite is ever yielded. (The
    state check, without energy figures: with them, the start's wheel energy, inf, stops it at step 0.)"""
    scn = load_scenario(scenario_path("balanced_wheels"))
    model, _ = prepare_model(scn, Backend.COMPILED)
    x0 = model_initial_state(model, scn.spacecraft)
    x0[model.layout.Omega] = 1e300
    sim = Simulator(model, log_every=1)
    got = []
    with pytest.raises(NonFiniteState, match=r"step 1 \(t = 0.5 s\): "):
        for blk in sim.blocks(x0, initial_command(scn.spacecraft), 0.5, 10, energy=False):
            got.append(blk)
    assert all(np.isfinite(b.x).all() for b in got)
    with pytest.raises(NonFiniteState, match=r"totRotEnergy figure is not finite at step 0 \(t = 0 s\)"):
        next(iter(sim.blocks(x0, initial_command(scn.spacecraft), 0.5, 10)))


def test_json_never_holds_nan(tmp_path):
    """A finite run's JSON parses with a strict parser (no NaN or Infinity tokens)."""
    status, stdout, _ = _cli(["simulate", str(scenario_path("jitter_simple")), "--json", "--backend", "casadi",
                              "--no-progress"])
    assert status == 0
    json.loads(stdout, parse_constant=lambda c: pytest.fail(f"{c} in JSON"))


@pytest.mark.parametrize("backend", ["compiled", "casadi"])
def test_a_simulator_reused_for_another_spacecraft_uses_its_numbers(backend):
    """A sweep keeps one Simulator per shape and swaps its model (same shape, new parameter vector p)
    between cases: each run must use the p of the model it holds now, as a fresh Simulator does
    (the compiled C loop once kept the first case's p)."""
    if backend == "compiled" and not compiler_available():
        pytest.skip("no C compiler")
    from dataclasses import replace

    from vscmg.model.params import ParamMode, pack

    scn = load_scenario(scenario_path("jitter_fully_coupled"))
    model, _ = prepare_model(scn, Backend(backend), ParamMode.VECTOR)
    other = scn.spacecraft.with_devices(U_s=0.01, U_d=0.002, massW=7.0)
    a, b = replace(model, p=pack(scn.spacecraft)), replace(model, p=pack(other))
    x0, u = model_initial_state(a, scn.spacecraft), initial_command(scn.spacecraft)
    shared = Simulator(a, log_every=100)
    shared.run(x0, u, 1e-5, 1000)
    shared.model = b
    reused = shared.run(x0, u, 1e-5, 1000).x[-1]
    fresh = Simulator(b, log_every=100).run(x0, u, 1e-5, 1000).x[-1]
    assert np.array_equal(reused, fresh)  # the same operations on the same numbers: bit for bit
    first = Simulator(a, log_every=100).run(x0, u, 1e-5, 1000).x[-1]
    assert not np.allclose(first, fresh, rtol=1e-9, atol=0)  # and the two spacecraft do differ
