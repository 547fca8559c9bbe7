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
