"""One answer whatever the path: the same scenario run every public way gives the same final state.

The matrix (issue 18): compiled C and the CasADi VM; baked and vector parameters; a log cadence of 1,
a prime (7) and one longer than the run; ``keep`` None, 2 and a count; runs of one block and of many
(a small block size, and a run longer than the real block); ``--out`` csv and npz; ``--plot``; the
closed loop; one sweep case; the C API example.

Tolerances, and why:
* between cadences, keeps, block sizes and outputs of one backend: bit for bit. They run the same
  operations on the same numbers in the same order; only what is logged differs.
* between backends (compiled C and the CasADi VM) and between baked and vector parameters: 1e-13
  relative per state group. Both evaluate the same expression graph in IEEE double; the generated C
  and the VM may order a few sums differently, and a vector build reads constants a baked build
  folded, so each operation may round differently (~1e-16); these runs are well conditioned (a 1e-12
  perturbation of the start moves their end by less than 1e-11, docs/verification.md), so 1000 steps
  stay within 1e-13.
* the C API example: 1e-13 for the same reason (the API adds its increment with a compensated sum).
* the MPC's closed loop, with either Hessian (its step and warm-up compiled and the plant compiled,
  against both on the VM): 1e-11 of each quantity's largest entry, the torques of every call and every
  logged state group. One call of the compiled MPC equals the VM's to 1e-12 from the same inputs (tests/test_mpc_codegen_compiled.py:
  the same IEEE operations in the same order, room for the last bits), the plant's steps to 1e-13
  (above); the closed loop feeds each difference back through the next sample, and on this flight it
  amplifies a perturbation of its state by less than 10 (a 1e-13 rad/s change of the start rate moves
  the torques by 4e-12 of their size over its 9 calls: checked below), so 1e-11. (Measured: bit for
  bit, gcc on x86-64.)

Reference values: the seed's truth for the final position and attitude (1e-7 relative, the seed's
tolerance), so that the paths do not merely agree with one another on a wrong answer.
"""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from vscmg.codegen import compiler_available
from vscmg.model.params import ParamMode
from vscmg.model.scenario import load_scenario, scenario_from_dict
from vscmg.sim import Backend, prepare_model, simulate
from vscmg.sim import closed_loop as closed_loop_module
from vscmg.sim import simulator as simulator_module

from cli_support import run_main
from conftest import ROOT, SEED_TRUTH, scenario_path
from toml_edit import edit

pytestmark = pytest.mark.skipif(not compiler_available(), reason="no C compiler: the matrix runs both backends")

SCENARIO = "jitter_fully_coupled_gravity"  # every mode's terms that the seed's gravity scenario has
STEPS = 1000
GROUPS = ("r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B", "gamma", "gammaDot", "Omega", "theta")
BACKEND_TOL = 1e-13
SEED_TOL = 1e-7
CADENCES = (1, 7, STEPS + 1)  # every step, a prime (a partial last block), longer than the run
KEEPS = (None, 2, 37)
SMALL_BLOCK_STEPS = 5  # samples per Python call: 200 blocks of 5 steps at log_every 1


def _groups(layout, x: np.ndarray) -> dict[str, np.ndarray]:
    return {g: np.asarray(x)[getattr(layout, g)] for g in GROUPS if np.asarray(x)[getattr(layout, g)].size}


def _assert_close(a: dict, b: dict, tol: float, what: str) -> None:
    for g, ref in b.items():
        scale = max(np.linalg.norm(ref), 1e-300)
        err = np.linalg.norm(np.asarray(a[g]) - ref) / scale
        assert err <= tol, f"{what}: {g} differs by {err:.3e} relative (tolerance {tol:g})"


def _from_text(text: str, source: str):
    return scenario_from_dict(tomllib.loads(text), source)


def _final(res) -> np.ndarray:
    return np.asarray(res.x[-1]).copy()


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(scenario_path(SCENARIO))


@pytest.fixture(scope="module")
def models(scenario):
    """(backend, param mode) -> model: built once for the module."""
    out = {}
    for backend in (Backend.COMPILED, Backend.CASADI):
        for mode in (ParamMode.BAKED, ParamMode.VECTOR):
            out[backend, mode] = prepare_model(scenario, backend, mode)[0]
    return out


@pytest.fixture(scope="module")
def reference(scenario, models):
    """The compiled baked run, every step logged, every sample kept: what every other path must give."""
    res = simulate(scenario, Backend.COMPILED, log_every=1, progress=False, model=models[Backend.COMPILED,
                                                                                          ParamMode.BAKED])
    assert res.steps == STEPS
    r, s = SEED_TRUTH[SCENARIO]
    assert np.linalg.norm(res.state("r_BN_N") - r) / np.linalg.norm(r) < SEED_TOL
    assert np.linalg.norm(res.state("sigma_BN") - s) / np.linalg.norm(s) < SEED_TOL
    return res


def _run(scenario, models, backend, mode=ParamMode.BAKED, log_every=1, keep=None, block_steps=None,
         monkeypatch=None, **kw):
    if block_steps is not None:
        monkeypatch.setattr(simulator_module, "BLOCK_STEPS", block_steps)
    try:
        return simulate(scenario, backend, log_every=log_every, progress=False, model=models[backend, mode],
                        keep=keep, **kw)
    finally:
        if block_steps is not None:
            monkeypatch.undo()


@pytest.mark.parametrize("backend", [Backend.COMPILED, Backend.CASADI], ids=["compiled", "casadi"])
@pytest.mark.parametrize("log_every", CADENCES, ids=[f"every{k}" for k in CADENCES])
@pytest.mark.parametrize("keep", KEEPS, ids=[f"keep{k}" for k in KEEPS])
@pytest.mark.parametrize("block", ["real", "small"])
def test_cadence_keep_and_block_size_change_nothing(scenario, models, reference, backend, log_every, keep,
                                                    block, monkeypatch):
    """Within one backend: bit for bit whatever is logged, kept, or how the run is cut into blocks.
    (The VM restarting each block from the first state, issue 18, fails every multi-block case here.)"""
    base = _run(scenario, models, backend)
    res = _run(scenario, models, backend, log_every=log_every, keep=keep,
               block_steps=SMALL_BLOCK_STEPS if block == "small" else None, monkeypatch=monkeypatch)
    assert res.steps == STEPS and res.t[-1] == pytest.approx(STEPS * scenario.integrator.dt, rel=1e-15)
    np.testing.assert_array_equal(_final(res), _final(base))
    for k, e in res.energy.items():  # the first and last figures, wherever they were evaluated
        np.testing.assert_array_equal(e[-1], base.energy[k][-1], err_msg=k)
        np.testing.assert_array_equal(e[0], base.energy[k][0], err_msg=k)
    if backend is Backend.CASADI:
        _assert_close(_groups(res.layout, _final(res)), _groups(reference.layout, _final(reference)),
                      BACKEND_TOL, "the VM against compiled C")


@pytest.mark.parametrize("backend", [Backend.COMPILED, Backend.CASADI], ids=["compiled", "casadi"])
def test_vector_parameters_give_the_baked_answer(scenario, models, reference, backend):
    res = _run(scenario, models, backend, ParamMode.VECTOR, log_every=7, keep=2)
    _assert_close(_groups(res.layout, _final(res)), _groups(reference.layout, _final(reference)), BACKEND_TOL,
                  f"vector parameters on {backend.value}")


@pytest.mark.parametrize("backend", [Backend.COMPILED, Backend.CASADI], ids=["compiled", "casadi"])
def test_a_run_longer_than_the_real_block(backend, monkeypatch):
    """Real block sizes: 5000 steps are three blocks of the simulator's own size at log_every 1 and
    two (plus a partial one) at 7; every cadence ends on the same bits as one sample per step."""
    text = edit(scenario_path("balanced_wheels").read_text(), "integrator", "duration", "5.0")
    scn = _from_text(text, "balanced_wheels_5s.toml")
    assert scn.integrator.steps == 5000 > 2 * simulator_module.BLOCK_STEPS
    model = prepare_model(scn, backend)[0]
    runs = {k: simulate(scn, backend, log_every=k, progress=False, model=model, keep=keep)
            for k, keep in ((1, None), (7, 2), (3001, 5))}
    for k, res in runs.items():
        np.testing.assert_array_equal(_final(res), _final(runs[1]), err_msg=f"log_every {k}")


@pytest.mark.parametrize("backend", ["compiled", "casadi"])
@pytest.mark.parametrize("fmt", ["csv", "npz"])
def test_trajectory_files_hold_the_final_state(tmp_path, reference, backend, fmt):
    """``--out`` (and ``--json`` of the same run) end on the in-memory run's state: bit for bit on the
    compiled backend (17 significant digits in csv read back exactly), 1e-13 on the VM."""
    out = tmp_path / f"traj.{fmt}"
    status, stdout, _ = run_main(["simulate", str(scenario_path(SCENARIO)), "--backend", backend, "--json",
                                  "--log-every", "7", "--out", str(out), "--no-progress"])
    assert status == 0
    lay = reference.layout
    if fmt == "csv":
        data = np.loadtxt(out, delimiter=",", skiprows=1)
        x_file = data[-1, 1:1 + lay.nx]
    else:
        with np.load(out) as z:
            x_file = z["x"][-1]
    summary = json.loads(stdout)
    x_json = np.concatenate([np.atleast_1d(summary[g]) for g in ("r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B")])
    np.testing.assert_array_equal(x_json, x_file[:12])
    tol = 0.0 if backend == "compiled" else BACKEND_TOL
    _assert_close(_groups(lay, x_file), _groups(lay, _final(reference)), tol, f"--out {fmt} on {backend}")


@pytest.mark.parametrize("backend", ["compiled", "casadi"])
def test_plotting_changes_nothing(tmp_path, reference, backend):
    """``--plot`` keeps more samples (evenly spaced, for the figure): the final state is the same."""
    outs = {}
    for plot in (False, True):
        argv = ["simulate", str(scenario_path(SCENARIO)), "--backend", backend, "--json", "--no-progress"]
        if plot:
            argv += ["--plot", str(tmp_path / "run.png"), "--log-every", "3"]
        status, stdout, _ = run_main(argv)
        assert status == 0
        outs[plot] = json.loads(stdout)
    assert (tmp_path / "run.png").stat().st_size > 0
    for k in ("r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B", "gamma", "gammaDot", "Omega"):
        assert outs[True][k] == outs[False][k], k
    if backend == "compiled":
        assert outs[True]["omega_BN_B"] == reference.state("omega_BN_B").tolist()


CLOSED_LOOP = ROOT / "examples" / "control" / "seed3_slew30.toml"


@pytest.fixture(scope="module")
def closed_loop_scenario():
    """The seed spacecraft's closed-loop slew, shortened to 1.5 s (1500 RK4 steps, 150 FSW calls)."""
    text = edit(CLOSED_LOOP.read_text(), "integrator", "duration", "1.5")
    return _from_text(text, "seed3_slew30_1.5s.toml")


def test_the_closed_loop_on_every_path(closed_loop_scenario, monkeypatch):
    """The FSW chain flown on compiled C and the VM, logged every step and every 7th, cut into blocks
    of the real size and of 7 steps: bit for bit within a backend, 1e-13 between them."""
    finals = {}
    for backend in (Backend.COMPILED, Backend.CASADI):
        for log_every in (1, 7):
            for block in (None, 7):
                if block is not None:
                    monkeypatch.setattr(closed_loop_module, "STEPS_PER_CALL", block)
                res = simulate(closed_loop_scenario, backend, log_every=log_every, progress=False)
                monkeypatch.undo()
                assert res.steps == 1500
                finals[backend, log_every, block] = (_final(res), res.sigma_BR_final.copy(),
                                                    res.fsw["u"][-1].copy())
    lay = res.layout
    for backend in (Backend.COMPILED, Backend.CASADI):
        base = finals[backend, 1, None]
        for key, got in finals.items():
            if key[0] is backend:
                for a, b in zip(got, base):
                    np.testing.assert_array_equal(a, b, err_msg=str(key))
    _assert_close(_groups(lay, finals[Backend.CASADI, 1, None][0]), _groups(lay, finals[Backend.COMPILED, 1, None][0]),
                  BACKEND_TOL, "closed loop: the VM against compiled C")


def test_a_sweep_case_equals_the_scenario_run_alone(tmp_path):
    """One case of a sweep (through the sweep's own case runner, as a Dask worker runs it) ends where
    ``simulate`` of the same scenario does, bit for bit on the same backend."""
    from vscmg.sweep import load_sweep
    from vscmg.sweep.engine import run_alone

    spec = tmp_path / "one.toml"
    spec.write_text(f"""
scenario = "{scenario_path(SCENARIO).as_posix()}"
[sweep]
[sweep.grid]
"integrator.duration" = [0.01]
[collect]
figures = ["final_state"]
""")
    sweep = load_sweep(spec)
    (case,) = sweep.cases()
    row = run_alone(sweep, case, Backend.COMPILED)
    assert row["status"] == "ok", row["error"]
    res = simulate(load_scenario(scenario_path(SCENARIO)), Backend.COMPILED, progress=False, keep=2)
    for name, v in zip(res.layout.state_names(), res.x[-1]):
        assert row[f"final.{name}"] == v, name


def test_the_c_api_example_gives_the_simulator_answer(tmp_path, reference):
    """``vscmg codegen`` of the scenario, the shipped example built with its Makefile and run: its final
    state against the simulator's (1e-13: the API adds the increment with a compensated sum)."""
    from vscmg.codegen.build import find_compiler

    from codegen_support import EXAMPLE_DIR, parse_example_output, run_checked

    gen = tmp_path / "gen"
    status, _, _ = run_main(["codegen", str(scenario_path(SCENARIO)), "-o", str(gen), "--no-jacobians"])
    assert status == 0
    run_checked(["make", "-s", "-C", str(EXAMPLE_DIR), f"GEN={gen}", f"BUILD={gen / 'build'}", "OPT=-O1",
                 f"CC={find_compiler()}"])
    out = parse_example_output(run_checked([str(gen / "build" / "example")]).stdout)
    ref = _groups(reference.layout, _final(reference))
    got = {g: out[g] for g in ref if g in out}
    assert set(got) >= {"r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B", "gamma", "gammaDot", "Omega"}
    _assert_close(got, {g: ref[g] for g in got}, BACKEND_TOL, "the C API example")


MPC_TOL = 1e-11
MPC_GROUPS = ("sigma_BN", "omega_BN_B", "gamma", "gammaDot", "Omega")


EXACT_AMPLIFICATION = 1e-9
"""With the exact Hessian: the largest change of the torques (relative) that a 1e-13 rad/s change of the
initial rate may make over the 2 s: 6.1e-11 measured, 600 times the Gauss-Newton loop's (the multipliers
the plan carries follow the QP's interior point); the bound leaves a factor 16. The backends' agreement
does not rest on it (equal to the bit, measured)."""


@pytest.fixture(scope="module", params=["gauss-newton", "exact"])
def mpc_flights(request, tmp_path_factory):
    """The small MPC of the MPC's codegen tests (the reference pyramid tracking 60 deg with a 5-interval
    horizon, tests/mpc_codegen_support.py), with either Hessian, flown for 2 s (9 calls, 2000 RK4 steps)
    on both backends."""
    from vscmg.mpc.loop import simulate_mpc

    from mpc_codegen_support import small_scenario

    path = small_scenario(tmp_path_factory.mktemp("mpc"), duration=2.0)
    path.write_text(path.read_text().replace("[mpc]\n", f'[mpc]\nhessian = "{request.param}"\n', 1))
    sc = load_scenario(path)
    return sc, {b: simulate_mpc(sc, b) for b in (Backend.COMPILED, Backend.CASADI)}


def _mpc_differences(a, b) -> dict[str, float]:
    """Per quantity: the largest difference of ``a`` from ``b`` over the flight, relative to b's largest
    entry (the torques of every call; each state group at every logged row)."""
    def rel(x, ref):
        return float(np.abs(np.asarray(x) - ref).max() / max(np.abs(ref).max(), 1e-300))

    out = {"u": rel(a.mpc["u"], b.mpc["u"])}
    for g in MPC_GROUPS:
        out[g] = rel(a.x[:, getattr(b.layout, g)], b.x[:, getattr(b.layout, g)])
    return out


def test_the_mpc_closed_loop_on_both_backends(mpc_flights):
    """The compiled MPC flying the compiled plant, and the VM flying the VM: the same calls at the same
    times with the same status and QP iterations, the torques of every call and the flown states within
    MPC_TOL; and the closed loop's amplification of a perturbation, the tolerance's premise, small (with
    the exact Hessian larger: EXACT_AMPLIFICATION)."""
    import dataclasses

    from vscmg.mpc.loop import simulate_mpc

    sc, runs = mpc_flights
    c, v = runs[Backend.COMPILED], runs[Backend.CASADI]
    assert c.steps == v.steps == 2000 and len(v.mpc_t) == 9
    np.testing.assert_array_equal(c.mpc_t, v.mpc_t)
    np.testing.assert_array_equal(c.t, v.t)
    for k in ("status", "qp_iterations"):
        np.testing.assert_array_equal(c.mpc[k], v.mpc[k], err_msg=k)
    assert v.summary()["mpc"]["fallback"] == 0 and np.abs(v.mpc["u"]).max() > 0
    for k, d in _mpc_differences(c, v).items():
        assert d <= MPC_TOL, f"the MPC's closed loop, compiled C against the VM: {k} differs by {d:.3e} of its size"
    hub = dataclasses.replace(sc.spacecraft.hub, omega_BN_BInit=(1e-13, 0.0, 0.0))
    moved = simulate_mpc(dataclasses.replace(sc, spacecraft=dataclasses.replace(sc.spacecraft, hub=hub)), "casadi")
    amplified = _mpc_differences(moved, v)
    assert 0 < amplified["u"] <= (EXACT_AMPLIFICATION if sc.mpc.hessian.value == "exact" else MPC_TOL), amplified


def test_the_mpc_comparison_catches_another_mpc(mpc_flights):
    """The same comparison against the VM flying another MPC (its attitude weight Q_sigma 1 % larger, a
    flight without fallbacks like the first) fails by far."""
    import dataclasses

    from vscmg.mpc.loop import simulate_mpc

    sc, runs = mpc_flights
    other = dataclasses.replace(sc, mpc=dataclasses.replace(sc.mpc, Q_sigma=1.01 * sc.mpc.Q_sigma))
    res = simulate_mpc(other, "casadi")
    assert res.summary()["mpc"]["fallback"] == 0
    d = _mpc_differences(res, runs[Backend.COMPILED])
    assert d["u"] > 1e6 * MPC_TOL and d["sigma_BN"] > 1e5 * MPC_TOL, d

