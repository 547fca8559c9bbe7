"""bench/casadi_transfer.py: an SX Function moved as its instruction list comes back as the same Function.

The acados peer (bench/acados_peer.py) runs under another casadi and gets our dynamics this way, so
its predictions are ours only if the rebuilt Functions return the same bits. Checks, in our casadi:
the reference pyramid's interval map (3 RK4 steps of the 18 carried states' xdot, expanded to SX),
exported to JSON text and rebuilt, equals the original bit for bit at random points (no tolerance: the
rebuild performs the same IEEE operations in the same order); the MX RK4 of the rebuilt xdot that the
peer hands to acados (bench/acados_nmpc.py's ``rk4_map``) equals the project's interval map bit for
bit too, and so does everything in the spec the peer is sent (its prediction map, residuals, plant
step and the plant folded over a period, against the project's step-by-step flight); the sparsity of a
sparse output survives; and the comparison notices one changed constant
(one ulp) or one swapped operation, so the equality is not vacuous. An export that cannot be replayed
(an MX Function, an unknown operation) is refused with a message.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import casadi as cs
import numpy as np
import pytest

from vscmg.model.build import build_model
from vscmg.model.scenario import load_scenario
from vscmg.ocp.interval import carried_states, interval_functions

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "control" / "pyramid_slew60.toml"
H = 0.25  # s: the reference NMPC's interval
STEPS = 3


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


transfer = _load("casadi_transfer")
nmpc = _load("acados_nmpc")
peer = _load("acados_peer")


@pytest.fixture(scope="module")
def pyramid():
    model = build_model(load_scenario(SCENARIO).spacecraft)
    states = carried_states(model)
    return model, states, interval_functions(model, STEPS, name="transfer", states=states)


def points(model, states, count: int = 50):
    """Random (x, u) around the reference spacecraft's state: attitudes, rates, gimbal angles, wheel
    speeds and torques of the size a slew sees."""
    rng = np.random.default_rng(7)
    n = model.layout.n
    scale = np.r_[[0.3] * 3, [0.05] * 3, [3.0] * n, [1.0] * n, [400.0] * n]
    out = []
    for _ in range(count):
        x = rng.normal(0, 1, len(states)) * scale
        x[-n:] += 418.879
        u = rng.uniform(-1, 1, 2 * n) * np.r_[[20.0] * n, [0.5] * n]
        out.append((x, u))
    return out


def roundtrip(f: cs.Function) -> cs.Function:
    """Export, through JSON text (what crosses to the other interpreter), and rebuild."""
    return transfer.rebuild_function(json.loads(json.dumps(transfer.export_function(f))))


def test_interval_map_rebuilt_bit_identical(pyramid):
    model, states, fun = pyramid
    F = fun.F.expand()
    G = roundtrip(F)
    assert G.name_in() == F.name_in() and G.name_out() == F.name_out()
    for x, u in points(model, states):
        a, b = np.asarray(F(x, u, H)).ravel(), np.asarray(G(x, u, H)).ravel()
        assert np.all(np.isfinite(a))
        assert np.array_equal(a, b)  # bitwise: the same operations in the same order


def test_peer_prediction_map_is_ours(pyramid):
    """acados is handed the MX RK4 of the rebuilt xdot: it must be the project's interval map exactly."""
    model, states, fun = pyramid
    ode = roundtrip(fun.ode)
    x, u = cs.MX.sym("x", len(states)), cs.MX.sym("u", model.layout.nu)
    peer = cs.Function("peer_F", [x, u], [nmpc.rk4_map(cs, ode, x, u, H, STEPS)])
    for xp, up in points(model, states, 20):
        assert np.array_equal(np.asarray(peer(xp, up)).ravel(), np.asarray(fun.F(xp, up, H)).ravel())


def test_sparse_output_keeps_its_pattern():
    x = cs.SX.sym("x", 3)
    f = cs.Function("f", [x], [cs.jacobian(cs.vertcat(x[0] * x[1], cs.sin(x[2])), x)], ["x"], ["J"])
    g = roundtrip(f)
    assert g.sparsity_out(0) == f.sparsity_out(0)
    v = [0.3, -1.2, 2.0]
    assert np.array_equal(np.asarray(cs.densify(g(v))), np.asarray(cs.densify(f(v))))


def test_a_changed_instruction_is_seen(pyramid):
    """The bitwise comparison fails on a wrong rebuild: one constant one ulp off, one operation swapped."""
    model, states, fun = pyramid
    data = transfer.export_function(fun.ode)
    xs = points(model, states, 5)

    def differs(d) -> bool:
        g = transfer.rebuild_function(d)
        return any(not np.array_equal(np.asarray(g(x, u)), np.asarray(fun.ode(x, u))) for x, u in xs)

    assert not differs(data)
    const = next(k for k, ins in enumerate(data["code"]) if ins[0] == "OP_CONST" and ins[2] not in (0.0, 1.0))
    nudged = json.loads(json.dumps(data))
    nudged["code"][const][2] = math.nextafter(nudged["code"][const][2], math.inf)
    assert differs(nudged)
    mul = next(k for k, ins in enumerate(data["code"]) if ins[0] == "OP_MUL")
    swapped = json.loads(json.dumps(data))
    swapped["code"][mul][0] = "OP_ADD"
    assert differs(swapped)


def test_what_cannot_be_replayed_is_refused(pyramid):
    _, _, fun = pyramid
    with pytest.raises(ValueError, match="not an SX Function"):
        transfer.export_function(fun.F)
    data = transfer.export_function(fun.ode)
    data["code"][5] = ["OP_NOT_AN_OPERATION", 0, 0]
    with pytest.raises(ValueError, match="OP_NOT_AN_OPERATION"):
        transfer.rebuild_function(data)
    with pytest.raises(ValueError, match="not a vscmg-sx-instructions"):
        transfer.rebuild_function({"format": "something else"})


def test_peer_spec_rebuilds_to_our_numbers():
    """The reference NMPC spec, rebuilt as the peer's script rebuilds it (here in our casadi): every
    check it carries holds exactly, and acados' cost convention on its W reproduces the spec's cost."""
    spec = json.loads(json.dumps(peer.reference_spec(40, duration=1.0)))
    fns = nmpc.rebuild(spec)
    diff, fdiff = nmpc.checks(spec, fns)
    assert diff == 0.0
    assert set(fdiff) == {"ode", "residual", "residual_e", "plant_step", "plant", "manipulability"}
    assert all(v == 0.0 for v in fdiff.values()), fdiff
    # 0.5 |y|^2_W scaled by h for a stage is h (1e4 |sigma_BR|^2 + 1e3 |omega|^2 + 2 |u|^2) (to 1e-15:
    # the same sum rounded in another order)
    p = spec["check_F"][0]
    y = np.asarray(fns["residual"](p["x"], p["u"])).ravel()
    w = spec["cost_weights"]
    want = spec["h"] * (w["sigma"] * y[:3] @ y[:3] + w["omega"] * y[3:6] @ y[3:6] + w["u"] * y[6:] @ y[6:])
    assert spec["stage_cost_scaling"] * 0.5 * y @ (np.asarray(spec["W"]) * y) == pytest.approx(want, rel=1e-15)
    ye = y[:6]
    assert spec["terminal_cost_scaling"] * 0.5 * ye @ (np.asarray(spec["W_e"]) * ye) == pytest.approx(
        w["sigma"] * ye[:3] @ ye[:3] + w["omega"] * ye[3:] @ ye[3:], rel=1e-15)
