"""`vscmg simulate` on a closed-loop scenario: the JSON keys it adds, the commands in --out, the plot."""

from __future__ import annotations

import json

import numpy as np

from vscmg.cli.main import main

from control_cases import case_path


def test_closed_loop_json_out_and_plot(tmp_path, capsys):
    out, npz, png = tmp_path / "run.csv", tmp_path / "run.npz", tmp_path / "run.png"
    f = str(case_path("pyramid_slew60"))
    assert main(["simulate", f, "--backend", "casadi", "--json", "--out", str(out), "--no-progress",
                 "--plot", str(png)]) == 0
    summary = json.loads(capsys.readouterr().out)
    for k in ("sigma_BR", "peak_gimbal_torque", "peak_wheel_torque", "peak_gammaDot", "fsw_steps"):
        assert k in summary
    assert set(summary["attitude_error_deg"]) == {"final", "peak"}
    assert png.stat().st_size > 10_000
    header = out.read_text().splitlines()[0].split(",")
    assert {"u_g[0]", "u_s[3]", "delta", "W_s[3]"} <= set(header)
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert table.shape[0] == 6001  # dyn_first: one row per FSW call, the last at t = 60 s
    assert np.isfinite(table[:, header.index("delta")]).all()
    assert main(["simulate", f, "--backend", "casadi", "--out", str(npz), "--no-progress", "--log-every", "100"]) == 0
    d = np.load(npz)
    assert d["x"].shape[0] == 61 and d["fsw_u"].shape == (6001, 8) and d["u"].shape == (61, 8)
    assert d["fsw_t"][-1] == 60.0


def test_a_singular_steering_stops_the_run_and_writes_nothing(tmp_path, capsys):
    """Every gimbal at pi/2 (the pyramid's singular array: no gimbal torque about b3), a target about b3
    and a wheel-mode weight of 1e-300: the 3x3 solve is singular, the commands are not finite, and
    the run stops at the first FSW period with the step and time named (exit 1), writing nothing."""
    from toml_edit import edit

    text = case_path("pyramid_slew60").read_text()
    for i in range(4):
        text = edit(text, "vscmg", "gamma", "1.5707963267948966", i)
    text = edit(edit(text, "control", "W0_s", "1e-300"), "control", "sigma_RN", "[0.0, 0.0, 0.2]")
    f = tmp_path / "singular.toml"
    f.write_text(text)
    out = tmp_path / "run.csv"
    status = main(["simulate", str(f), "--backend", "casadi", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 1 and len(err) == 1 and "not finite after step 10" in err[0] and "nothing written" in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["singular.toml"]  # no output, no temporary folder
