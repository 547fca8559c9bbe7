"""Shared by the codegen tests: a spacecraft that exercises every code path, random inputs, C builds."""

from __future__ import annotations

import dataclasses
import subprocess
from pathlib import Path

import numpy as np

from vscmg.model import library
from vscmg.model.layout import Layout
from vscmg.model.params import Mode, Spacecraft

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_DIR = ROOT / "codegen" / "c" / "example"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
# CasADi's generated functions leave iw, w and mem unused: the one warning turned off, for them only.
STRICT_GENERATED = STRICT + ["-Wno-unused-parameter"]


def mixed_spacecraft(seed: int = 3) -> Spacecraft:
    """Three random devices, one per mode, with gravity and every command-conditioning option on
    somewhere (saturation and deadband on device 0, speed cut-off and both friction bands on device 1),
    so that the generated code holds every kind of operation the model can produce."""
    sc = library.random_spacecraft(np.random.default_rng(seed), 3,
                                   (Mode.BALANCED, Mode.JITTER_SIMPLE, Mode.JITTER_FULLY_COUPLED), gravity=True)
    d0, d1, d2 = sc.vscmgs
    d0 = dataclasses.replace(d0, u_s_max=0.05, u_g_max=0.05, u_s_min=0.002, u_g_min=0.002)
    d1 = dataclasses.replace(d1, Omega_max=500.0, u_s_f=0.001, u_g_f=0.002, wheelLinearFrictionRatio=0.1,
                             gimbalLinearFrictionRatio=0.2, gammaDot_max=0.5)
    return dataclasses.replace(sc, vscmgs=(d0, d1, d2))


def random_inputs(lay: Layout, n: int, rng: np.random.Generator, gravity: bool) -> dict[str, np.ndarray]:
    """n random states, controls and step sizes (columns), spread over the conditioning branches.

    Position near the seed's orbit when gravity is on; MRPs anywhere in the unit ball, a tenth of them
    near its surface with large rates so that the RK4 step's shadow-set switch is taken; wheel speeds
    up to past Omega_max (500 rad/s); gimbal rates across the friction bands; torques across the
    saturation (0.05 N m) and deadband (0.002 N m) limits. ``sigma_BN``: MRPs for ``mrp_switch``.
    """
    x = np.zeros((lay.nx, n))
    r0 = np.array(library.SEED_HUB.r_CN_NInit) if gravity else np.zeros(3)
    x[lay.r_BN_N] = r0[:, None] + rng.uniform(-1e5, 1e5, (3, n))
    x[lay.v_BN_N] = rng.uniform(-8e3, 8e3, (3, n))
    d = rng.normal(size=(3, n))
    d /= np.linalg.norm(d, axis=0)
    radius = rng.uniform(0, 1, n) ** (1 / 3)
    k = n // 10
    radius[:k] = rng.uniform(0.97, 0.999, k)
    x[lay.sigma_BN] = d * radius
    x[lay.omega_BN_B] = rng.uniform(-0.3, 0.3, (3, n))
    x[lay.omega_BN_B, :k] *= 30  # with dt up to 0.1 s these cross |sigma| = 1 within the step
    x[lay.gamma] = rng.uniform(-np.pi, np.pi, (lay.n, n))
    x[lay.gammaDot] = rng.uniform(-0.6, 0.6, (lay.n, n))
    x[lay.Omega] = rng.uniform(-600, 600, (lay.n, n))
    x[lay.theta] = rng.uniform(-np.pi, np.pi, (lay.n_theta, n))
    u = rng.uniform(-0.1, 0.1, (lay.nu, n))
    u[:, : n // 10] *= 0.02  # some inside the deadband
    dt = 10 ** rng.uniform(-4, -1, (1, n))
    sigma = d * rng.uniform(0.5, 2, n)  # the MRP switch's input: on either side of the unit sphere
    return {"x": x, "u": u, "dt": dt, "sigma_BN": sigma}


def run_checked(cmd: list[str], cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run a command; on failure, fail with its output (not just the exit status)."""
    res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    assert res.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{res.stdout}\n{res.stderr}"
    return res


def parse_example_output(text: str) -> dict[str, np.ndarray]:
    """The example's ``key = values`` lines as arrays (strings kept for the text fields)."""
    out: dict[str, np.ndarray] = {}
    for line in text.splitlines():
        key, _, vals = line.partition(" = ")
        try:
            out[key] = np.array([float(v) for v in vals.split()])
        except ValueError:
            out[key] = vals
    return out
