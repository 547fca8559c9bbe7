"""Parameters: plain, immutable, validated data for the hub and each VSCMG.

Names and units follow Basilisk's ``spacecraft`` hub and ``VSCMGConfigMsgPayload`` (SI units, angles in
rad, rates in rad/s). Nothing here is symbolic: the symbolic model (``vscmg.model.build``) reads these
numbers, either baked in as constants or packed into a parameter vector (:func:`pack`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field, replace

import numpy as np

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


class Mode(enum.Enum):
    """How a device's wheel is modelled (seed, "Model Description")."""

    BALANCED = "balanced"
    """Principal axes along the spin axis, centre of mass on it (seed eqs. 14-17)."""
    JITTER_SIMPLE = "jitter_simple"
    """Balanced dynamics plus an external force U_s Omega^2 w2Hat and torque U_d Omega^2 w2Hat."""
    JITTER_FULLY_COUPLED = "jitter_fully_coupled"
    """Static and dynamic imbalance as internal forces (seed eqs. 25, 27, 29, 37)."""

    @property
    def has_theta(self) -> bool:
        """Whether the device carries the wheel angle theta as a state."""
        return self is not Mode.BALANCED


class ParamMode(enum.Enum):
    """How the numbers of a spacecraft enter the symbolic model."""

    BAKED = "baked"
    """Numbers are constants in the expression graph (fastest code, one build per spacecraft)."""
    VECTOR = "vector"
    """Numbers are a symbolic input ``p`` (one build serves every spacecraft of the same shape)."""


@dataclass(frozen=True)
class Hub:
    """The rigid hub (Basilisk ``spacecraft.hub``)."""

    mHub: float  # [kg]
    r_BcB_B: Vec3  # [m] hub centre of mass from B, in B
    IHubPntBc_B: Mat3  # [kg m^2] hub inertia about Bc, in B
    r_CN_NInit: Vec3  # [m] initial position of the total centre of mass C, in N
    v_CN_NInit: Vec3  # [m/s] initial inertial velocity of C, in N
    sigma_BNInit: Vec3  # [-] initial MRP of B relative to N
    omega_BN_BInit: Vec3  # [rad/s] initial body rate, in B


@dataclass(frozen=True)
class Vscmg:
    """One variable-speed CMG (Basilisk ``VSCMGConfigMsgPayload``)."""

    mode: Mode
    rGB_B: Vec3  # [m] gimbal point G from B, in B
    gsHat0_B: Vec3  # [-] spin axis at gamma = 0, in B
    gtHat0_B: Vec3  # [-] transverse axis at gamma = 0, in B
    ggHat_B: Vec3  # [-] gimbal axis, in B
    Omega: float  # [rad/s] initial wheel speed (relative to the gimbal)
    gamma: float  # [rad] initial gimbal angle
    gammaDot: float  # [rad/s] initial gimbal rate
    IW1: float  # [kg m^2] wheel inertia about its spin axis w1 = gsHat
    IW2: float  # [kg m^2] wheel inertia about w2Hat
    IW3: float  # [kg m^2] wheel inertia about w3Hat
    IG1: float  # [kg m^2] gimbal inertia about gsHat
    IG2: float  # [kg m^2] gimbal inertia about gtHat
    IG3: float  # [kg m^2] gimbal inertia about ggHat
    U_s: float  # [kg m] static imbalance
    U_d: float  # [kg m^2] dynamic imbalance
    l: float  # [m] wheel centre offset along gsHat from G (fully coupled)
    L: float  # [m] wheel centre offset along ggHat from G (fully coupled)
    massW: float  # [kg] wheel mass
    massG: float  # [kg] gimbal mass
    rGcG_G: Vec3 = (0.0, 0.0, 0.0)  # [m] gimbal centre of mass from G, in G (fully coupled)
    IG12: float = 0.0  # [kg m^2] gimbal products of inertia in G (fully coupled)
    IG13: float = 0.0
    IG23: float = 0.0
    u_s: float = 0.0  # [N m] constant commanded wheel torque
    u_g: float = 0.0  # [N m] constant commanded gimbal torque
    # Actuator-command conditioning (Basilisk's ConfigureVSCMGRequests); <= 0 means "off".
    u_s_max: float = -1.0  # [N m] wheel torque saturation
    u_g_max: float = -1.0  # [N m] gimbal torque saturation
    u_s_min: float = 0.0  # [N m] wheel torque deadband
    u_g_min: float = 0.0  # [N m] gimbal torque deadband
    Omega_max: float = -1.0  # [rad/s] no wheel torque at or above this speed
    u_s_f: float = 0.0  # [N m] wheel Coulomb friction
    u_g_f: float = 0.0  # [N m] gimbal Coulomb friction
    wheelLinearFrictionRatio: float = -1.0  # [-] linear friction band, fraction of Omega_max
    gimbalLinearFrictionRatio: float = -1.0  # [-] linear friction band, fraction of gammaDot_max
    gammaDot_max: float = -1.0  # [rad/s] reference gimbal rate for the friction band

    @property
    def d(self) -> float:
        """[m] wheel centre-of-mass offset from the spin axis, d = U_s / massW (seed assumptions)."""
        return self.U_s / self.massW

    @property
    def J13(self) -> float:
        """[kg m^2] wheel product of inertia, J13 = U_d (seed assumptions)."""
        return self.U_d

    @property
    def conditioned(self) -> bool:
        """Whether any command-conditioning option is on."""
        return any(
            v > 0
            for v in (self.u_s_max, self.u_g_max, self.u_s_min, self.u_g_min, self.Omega_max,
                      self.u_s_f, self.u_g_f)
        )


@dataclass(frozen=True)
class Spacecraft:
    """A hub with any number of VSCMGs, each in its own mode, and optional point-mass gravity."""

    hub: Hub
    vscmgs: tuple[Vscmg, ...]
    mu: float | None = None  # [m^3/s^2] point-mass gravity parameter; None: no gravity

    @property
    def n(self) -> int:
        return len(self.vscmgs)

    @property
    def shape(self) -> "Shape":
        return Shape(tuple(v.mode for v in self.vscmgs), self.mu is not None)

    def with_devices(self, **changes) -> "Spacecraft":
        """A copy with the same changes applied to every device."""
        return replace(self, vscmgs=tuple(replace(v, **changes) for v in self.vscmgs))


@dataclass(frozen=True)
class Shape:
    """What fixes the structure of the symbolic model: the devices' modes and whether gravity is on."""

    modes: tuple[Mode, ...]
    gravity: bool

    @property
    def n(self) -> int:
        return len(self.modes)

    @property
    def jitter_indices(self) -> tuple[int, ...]:
        """Indices of the devices that carry a wheel angle theta."""
        return tuple(i for i, m in enumerate(self.modes) if m.has_theta)

    @property
    def key(self) -> str:
        modes = "-".join(m.value for m in self.modes)
        return f"{modes}|gravity={self.gravity}"


@dataclass(frozen=True)
class Integrator:
    method: str  # "rk4"
    dt: float  # [s]
    duration: float  # [s]

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.dt))


@dataclass(frozen=True)
class Scenario:
    spacecraft: Spacecraft
    integrator: Integrator
    source: str = "<memory>"
    name: str = field(default="scenario")
    control: "ControlConfig | None" = None  # noqa: F821  the [control] table (model/control_table.py)
    mpc: "MpcConfig | None" = None  # noqa: F821  the [mpc] table (model/mpc_table.py)


# ---------------------------------------------------------------------------------------------------
# Parameter vector: the numbers of a spacecraft, in a fixed order, for the ParamMode.VECTOR build.

HUB_FIELDS = ("mHub", "r_BcB_B", "IHubPntBc_B")
DEVICE_FIELDS = (
    "rGB_B", "gsHat0_B", "gtHat0_B", "ggHat_B", "rGcG_G",
    "IW1", "IW2", "IW3", "IG1", "IG2", "IG3", "IG12", "IG13", "IG23",
    "U_s", "U_d", "l", "L", "massW", "massG",
)
CONDITIONING_FIELDS = (
    "u_s_max", "u_g_max", "u_s_min", "u_g_min", "Omega_max", "u_s_f", "u_g_f",
    "wheelLinearFrictionRatio", "gimbalLinearFrictionRatio", "gammaDot_max",
)
PARAM_UNITS = {
    "mHub": "kg", "r_BcB_B": "m", "IHubPntBc_B": "kg m^2", "mu": "m^3/s^2",
    "rGB_B": "m", "gsHat0_B": "-", "gtHat0_B": "-", "ggHat_B": "-", "rGcG_G": "m",
    "IW1": "kg m^2", "IW2": "kg m^2", "IW3": "kg m^2", "IG1": "kg m^2", "IG2": "kg m^2", "IG3": "kg m^2",
    "IG12": "kg m^2", "IG13": "kg m^2", "IG23": "kg m^2", "U_s": "kg m", "U_d": "kg m^2", "l": "m", "L": "m",
    "massW": "kg", "massG": "kg", "u_s_max": "N m", "u_g_max": "N m", "u_s_min": "N m", "u_g_min": "N m",
    "Omega_max": "rad/s", "u_s_f": "N m", "u_g_f": "N m", "wheelLinearFrictionRatio": "-",
    "gimbalLinearFrictionRatio": "-", "gammaDot_max": "rad/s",
}
"""Units of every field of the parameter vector (the one table: the generated code and the sweep plots
read it)."""


def field_size(name: str) -> int:
    """Entries of field ``name`` in the parameter vector: 9 for the hub inertia (row-major), 3 for a
    vector (``r_BcB_B`` and every ``*_B`` / ``*_G`` device field), else 1."""
    return {"mHub": 1, "r_BcB_B": 3, "IHubPntBc_B": 9}.get(name, 3 if name.endswith(("_B", "_G")) else 1)


def param_names(shape: Shape) -> list[str]:
    """Names of the entries of the parameter vector, e.g. ``vscmg[0].rGB_B[1]``."""
    names: list[str] = []
    for f in HUB_FIELDS:
        k = field_size(f)
        names += [f"hub.{f}"] if k == 1 else [f"hub.{f}[{j}]" for j in range(k)]
    if shape.gravity:
        names.append("mu")
    for i in range(shape.n):
        for f in DEVICE_FIELDS + CONDITIONING_FIELDS:
            k = field_size(f)
            names += [f"vscmg[{i}].{f}"] if k == 1 else [f"vscmg[{i}].{f}[{j}]" for j in range(k)]
    return names


def pack(sc: Spacecraft) -> np.ndarray:
    """The parameter vector of ``sc`` (order: :func:`param_names`)."""
    out: list[float] = []
    for f in HUB_FIELDS:
        out += np.asarray(getattr(sc.hub, f), dtype=float).ravel().tolist()
    if sc.mu is not None:
        out.append(float(sc.mu))
    for v in sc.vscmgs:
        for f in DEVICE_FIELDS + CONDITIONING_FIELDS:
            out += np.asarray(getattr(v, f), dtype=float).ravel().tolist()
    return np.asarray(out, dtype=float)


def n_params(shape: Shape) -> int:
    return len(param_names(shape))


def initial_command(sc: Spacecraft) -> np.ndarray:
    """Constant commanded torques of the scenario, u = [u_g (N), u_s (N)]."""
    return np.array([v.u_g for v in sc.vscmgs] + [v.u_s for v in sc.vscmgs], dtype=float)
