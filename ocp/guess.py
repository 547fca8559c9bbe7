"""Initial guesses: the eigen-axis rest-to-rest profile, or a trajectory given by the user."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vscmg.model.layout import Layout

from .attitude import EigenAxisPath, smooth_profile


@dataclass(frozen=True)
class Trajectory:
    """States at the N + 1 nodes, (N + 1, nx), and the torques of the N intervals, (N, nu)."""

    x: np.ndarray
    u: np.ndarray

    def check(self, layout: Layout, intervals: int) -> None:
        want_x, want_u = (intervals + 1, layout.nx), (intervals, layout.nu)
        if self.x.shape != want_x or self.u.shape != want_u:
            raise ValueError(f"guess has x {self.x.shape} and u {self.u.shape}; the problem needs x {want_x} "
                             f"and u {want_u}")
        if not (np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.u))):
            raise ValueError("guess has NaN or inf entries")


def eigen_axis_guess(layout: Layout, x0: np.ndarray, path: EigenAxisPath, intervals: int,
                     duration: float) -> Trajectory:
    """The documented initial guess (examples/problems/slew_pyramid.toml).

    The attitude turns about the eigen-axis with the quintic rest-to-rest profile of
    :func:`vscmg.ocp.attitude.smooth_profile` (zero rate and acceleration at both ends), the body rate
    is that rotation's, every other state stays at its initial value and the torques are zero. The
    first node is the start state itself.
    """
    tau = np.linspace(0.0, 1.0, intervals + 1)
    s, ds, _ = smooth_profile(tau)
    x = np.tile(np.asarray(x0, dtype=float), (intervals + 1, 1))
    x[:, layout.sigma_BN] = path.sigma(s)
    x[:, layout.omega_BN_B] = path.omega(ds / duration)
    x[0] = x0
    x[0, layout.sigma_BN] = path.sigma_start
    return Trajectory(x, np.zeros((intervals, layout.nu)))
