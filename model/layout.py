"""State and control layouts: the order of every entry of x, u and the generalised accelerations."""

from __future__ import annotations

from dataclasses import dataclass

from .params import Shape

HUB_GROUPS = ("r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B")
"""The hub's groups of the state x, 3 entries each, in order."""
DEVICE_GROUPS = ("gamma", "gammaDot", "Omega")
"""The groups of one entry per device, in order, after the hub's."""
STATE_GROUPS = HUB_GROUPS + DEVICE_GROUPS + ("theta",)
"""Every group of x in order (theta: one entry per jitter device; empty when there is none)."""

STATE_UNITS = {"r_BN_N": "m", "v_BN_N": "m/s", "sigma_BN": "-", "omega_BN_B": "rad/s", "gamma": "rad",
               "gammaDot": "rad/s", "Omega": "rad/s", "theta": "rad"}
"""Units of each group of the state x."""


def _per_device(start: int, block: int) -> property:
    """The slice of the ``block``-th group of one entry per device after the first ``start`` entries."""
    return property(lambda self: slice(start + block * self.n, start + (block + 1) * self.n))


@dataclass(frozen=True)
class Layout:
    """x = [r_BN_N, v_BN_N, sigma_BN, omega_BN_B, gamma(N), gammaDot(N), Omega(N), theta(J)].

    theta is kept only for the J devices in a jitter mode (file order). u = [u_g(N), u_s(N)].
    The generalised accelerations are a = [rDDot_BN_B, omegaDot_BN_B, gammaDDot(N), OmegaDot(N)].
    """

    shape: Shape

    @property
    def n(self) -> int:
        return self.shape.n

    @property
    def n_theta(self) -> int:
        return len(self.shape.jitter_indices)

    @property
    def nx(self) -> int:
        return self.HUB_STATES + 3 * self.n + self.n_theta

    @property
    def nu(self) -> int:
        return 2 * self.n

    @property
    def nq(self) -> int:
        """Number of generalised accelerations (degrees of freedom)."""
        return self.OmegaDot.stop

    # the state x
    HUB_STATES = 12
    """r_BN_N, v_BN_N, sigma_BN, omega_BN_B: the hub's entries, before the devices'."""
    r_BN_N, v_BN_N, sigma_BN, omega_BN_B = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
    hub = slice(0, HUB_STATES)
    """The hub's entries of x (translation, then rotation)."""
    translation = slice(0, 6)
    """r_BN_N and v_BN_N."""
    rotation = slice(6, HUB_STATES)
    """sigma_BN and omega_BN_B."""
    gamma, gammaDot, Omega = (_per_device(HUB_STATES, 0), _per_device(HUB_STATES, 1),
                              _per_device(HUB_STATES, 2))

    @property
    def devices(self) -> slice:
        """gamma, gammaDot, Omega of every device: contiguous in x."""
        return slice(self.gamma.start, self.Omega.stop)

    @property
    def theta(self) -> slice:
        return slice(self.HUB_STATES + 3 * self.n, self.nx)

    # the controls u
    u_g, u_s = _per_device(0, 0), _per_device(0, 1)
    # the generalised accelerations a (and the rows of M a = f, in the same order)
    rDDot, omegaDot = slice(0, 3), slice(3, 6)
    gammaDDot, OmegaDot = _per_device(6, 0), _per_device(6, 1)

    def gimbal_row(self, device: int) -> int:
        """Index into a (and row of M a = f) of ``device``'s gammaDDot."""
        return self.gammaDDot.start + device

    def wheel_row(self, device: int) -> int:
        """Index into a (and row of M a = f) of ``device``'s OmegaDot."""
        return self.OmegaDot.start + device

    def theta_index(self, device: int) -> int | None:
        """Index into x of device's theta, or None for a balanced device."""
        jit = self.shape.jitter_indices
        return self.theta.start + jit.index(device) if device in jit else None

    def state_names(self) -> list[str]:
        names = [f"{k}[{j}]" for k in HUB_GROUPS for j in range(3)]
        for k in DEVICE_GROUPS:
            names += [f"{k}[{i}]" for i in range(self.n)]
        names += [f"theta[{i}]" for i in self.shape.jitter_indices]
        return names

    def control_names(self) -> list[str]:
        return [f"u_g[{i}]" for i in range(self.n)] + [f"u_s[{i}]" for i in range(self.n)]

    def accel_names(self) -> list[str]:
        names = [f"rDDot_BN_B[{j}]" for j in range(3)] + [f"omegaDot_BN_B[{j}]" for j in range(3)]
        names += [f"gammaDDot[{i}]" for i in range(self.n)] + [f"OmegaDot[{i}]" for i in range(self.n)]
        return names
