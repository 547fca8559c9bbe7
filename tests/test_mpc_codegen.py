"""`vscmg codegen` of an MPC scenario ([mpc] table): the files it writes beside the model's, the
MPC's header (layout of the prediction state, sizes, work arrays fixed at generation, the API's
binding), the manifest's entry, and the command lines it refuses (one line, exit 2, nothing written)."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest

from vscmg.cli.main import main
from vscmg.codegen.mpc import MpcCode, MpcPlan, beyond_float, check_code
from vscmg.model.build import build_model
from vscmg.model.scenario import load_scenario

from mpc_codegen_support import SHRINKING, small_scenario


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    base = tmp_path_factory.mktemp("mpc-gen")
    scn = small_scenario(base)
    gen = base / "gen"
    assert main(["codegen", str(scn), "-o", str(gen), "--no-jacobians"]) == 0
    return scn, gen, json.loads((gen / "vscmg_manifest.json").read_text())


def test_writes_the_mpc_beside_the_model(out):
    _, gen, manifest = out
    mpc = {"vscmg_mpc.c", "vscmg_mpc.h", "vscmg_api_mpc.c", "vscmg_api_mpc.h"}
    assert mpc <= {p.name for p in gen.iterdir()} and mpc <= set(manifest["files"])
    assert {"vscmg.c", "vscmg.h", "vscmg_api.c"} <= set(manifest["files"])
    assert manifest["mpc"]["functions"] == ["vscmg_mpc_warm_up", "vscmg_mpc_step"]
    c = (gen / "vscmg_mpc.c").read_text()
    assert "int vscmg_mpc_step(" in c and "int vscmg_mpc_warm_up(" in c
    includes = set(re.findall(r"#include\s*<([^>]+)>", c))
    assert includes <= {"math.h"}, includes  # no stdio, no stdlib: no I/O, no heap


def test_header_documents_the_layout_of_x(out):
    """The prediction state is the model's without the translation: sigma_BN, omega_BN_B, gamma,
    gammaDot, Omega, each at the model's offset of the same group."""
    scn_path, gen, manifest = out
    scn = load_scenario(scn_path)
    lay = build_model(scn.spacecraft).layout
    h = (gen / "vscmg_mpc.h").read_text()
    n = lay.n
    want = {"sigma_BN": (0, 3), "omega_BN_B": (3, 3), "gamma": (6, n), "gammaDot": (6 + n, n), "Omega": (6 + 2 * n, n)}
    for g, (off, size) in want.items():
        assert f"#define VSCMG_MPC_X_{g} {off}\n" in h and f"#define VSCMG_MPC_N_{g} {size}\n" in h
    index = [i for g in want for i in range(getattr(lay, g).start, getattr(lay, g).stop)]
    assert manifest["mpc"]["state_index"] == index
    assert f"vscmg_mpc_state_index[{len(index)}] = {{ {', '.join(map(str, index))} }}" in \
        (gen / "vscmg_mpc.c").read_text()
    assert f"#define VSCMG_MPC_NX {6 + 3 * n}" in h and f"#define VSCMG_MPC_NU {2 * n}" in h
    assert f"#define VSCMG_MPC_N {scn.mpc.intervals}" in h
    assert f"#define VSCMG_MPC_STEPS_PER_PERIOD {scn.mpc.steps_per_period}" in h
    assert "#define VSCMG_MPC {" in h and ".step = vscmg_mpc_step" in h


def test_work_arrays_are_the_generated_functions(out):
    """<NAME>_MPC_WORK_* are the larger of the two functions' own sizes (CasADi's SZ_ macros), the plan
    memory 2 (nx (N+1) + nu N)."""
    _, gen, manifest = out
    h = (gen / "vscmg_mpc.h").read_text()
    sz = {(f, k): int(v) for f, k, v in re.findall(r"#define vscmg_mpc_(step|warm_up)_SZ_(ARG|RES|IW|W) (\d+)", h)}
    for k in ("ARG", "RES", "IW", "W"):
        assert f"#define VSCMG_MPC_WORK_{k} {max(sz['step', k], sz['warm_up', k])}\n" in h
    s = manifest["mpc"]["sizes"]
    assert manifest["mpc"]["mem"] == 2 * (s["nx"] * (s["N"] + 1) + s["nu"] * s["N"])
    assert f"#define VSCMG_MPC_MEM {manifest['mpc']['mem']}" in h


def test_a_jitter_plant_keeps_the_prediction_layout(tmp_path):
    """A plant in jitter_fully_coupled mode carries the wheel angles theta; the MPC predicts with the
    balanced model: its index table still points at the plant's sigma_BN ... Omega."""
    src = small_scenario(tmp_path, SHRINKING)
    jit = tmp_path / "jitter.toml"
    jit.write_text(src.read_text().replace('model = "balanced"', 'model = "jitter_fully_coupled"'))
    gen = tmp_path / "gen"
    assert main(["codegen", str(jit), "-o", str(gen), "--no-jacobians", "--functions", "rk4_step"]) == 0
    m = json.loads((gen / "vscmg_manifest.json").read_text())
    lay = build_model(load_scenario(jit).spacecraft).layout
    assert lay.n_theta == 4
    want = [i for g in ("sigma_BN", "omega_BN_B", "gamma", "gammaDot", "Omega")
            for i in range(getattr(lay, g).start, getattr(lay, g).stop)]
    assert m["mpc"]["state_index"] == want and m["mpc"]["form"] == "shrinking"


@pytest.mark.parametrize("extra, key", [(["--fmu", "x.fmu"], "--fmu"), (["--params", "vector"], "--params")])
def test_refused_command_lines(tmp_path, capsys, extra, key):
    scn = small_scenario(tmp_path)
    extra = [str(tmp_path / e) if e.endswith(".fmu") else e for e in extra]
    assert main(["codegen", str(scn), "-o", str(tmp_path / "o"), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0] and "small.toml" in err[0] and "mpc" in err[0]
    assert not (tmp_path / "o").exists() and not (tmp_path / "x.fmu").exists()


def test_fmu_alone_is_refused(tmp_path, capsys):
    scn = small_scenario(tmp_path)
    assert main(["codegen", str(scn), "--fmu", str(tmp_path / "x.fmu")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--fmu" in err[0]
    assert not (tmp_path / "x.fmu").exists()


def test_the_generic_entry_checks_what_it_is_given(out):
    """codegen's entry takes any CasADi Functions: it refuses a misnamed one, a wrong shape, an index
    table outside the model's state and a ground plan of another shape or with a NaN."""
    import casadi as cs

    x, X, U, k = cs.MX.sym("x", 2), cs.MX.sym("X", 2, 3), cs.MX.sym("U", 1, 2), cs.MX.sym("k")
    Y = cs.MX.sym("Y", 0, 3)
    outs = [U[:, 0], X, U, k, k, k, k, X, U, k, Y, Y]
    names = ["u", "X_next", "U_next", "status", "mu", "infeasibility", "cost", "X_plan", "U_plan", "qp_iterations",
             "Y_next", "Y_plan"]
    step = cs.Function("t_mpc_step", [x, X, U, k, Y], outs, ["x", "X", "U", "k", "Y"], names)
    warm = cs.Function("t_mpc_warm_up", [x], [cs.repmat(x, 1, 3), cs.MX.zeros(1, 2), cs.MX(0, 3)], ["x"],
                       ["X_plan", "U_plan", "Y_plan"])
    good = MpcCode(step, warm, (0, 1), (("sigma_BN", (0, 1)),), 0.1, 10, "receding", "a test")
    check_code(good, "t", 4)
    with pytest.raises(ValueError, match="named"):
        check_code(good, "other", 4)
    with pytest.raises(ValueError, match="state_index"):
        check_code(MpcCode(step, warm, (0, 9), good.groups, 0.1, 10, "receding", "a test"), "t", 4)
    bad_warm = cs.Function("t_mpc_warm_up", [x], [cs.repmat(x, 1, 2), cs.MX.zeros(1, 2), cs.MX(0, 3)], ["x"],
                           ["X_plan", "U_plan", "Y_plan"])
    with pytest.raises(ValueError, match="X_plan"):
        check_code(MpcCode(step, bad_warm, (0, 1), good.groups, 0.1, 10, "receding", "a test"), "t", 4)
    plan = MpcPlan(np.ones((2, 3)), np.zeros((1, 2)), np.zeros((0, 3)), "slew", 0.0)
    check_code(dataclasses.replace(good, plan=plan), "t", 4)
    with pytest.raises(ValueError, match="ground plan's X is 3x2, expected 2x3"):
        check_code(dataclasses.replace(good, plan=dataclasses.replace(plan, X=np.ones((3, 2)))), "t", 4)
    with pytest.raises(ValueError, match="ground plan's U holds a NaN"):
        check_code(dataclasses.replace(good, plan=dataclasses.replace(plan, U=np.array([[0.0, np.nan]]))), "t", 4)


def test_float_literals_beyond_float_become_infinity():
    """The QP's "no step limit" 1e300 has no float: the float build writes HUGE_VALF (what the
    conversion gives), and leaves every literal a float holds as it is."""
    text = "  a1=casadi_fmin(a0,1.0000000000000000e+300f);\n  a2=3.4000000000000000e+38f;\n/* 1e300f */\n"
    got = beyond_float(text)
    assert "casadi_fmin(a0,HUGE_VALF)" in got and "a2=3.4000000000000000e+38f" in got and "/* 1e300f */" in got
    assert np.float32(3.4e38) < np.inf  # (the kept literal is a finite float)
