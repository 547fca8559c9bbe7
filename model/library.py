"""Standard spacecraft, reused by tests, examples and benchmarks.

* :func:`seed_spacecraft` - the seed's three-device spacecraft (Tables 1-6 as the reference corrects
  them: docs/scenarios.md, "The seed's scenarios"), in any mode per device, with or without gravity.
* :func:`pyramid` - N devices on a pyramid (skew angle beta), as in the reference slew problem.
* :func:`random_spacecraft` - random right-handed gimbal frames, positions and inertias.
"""

from __future__ import annotations

import math

import numpy as np

from .params import Hub, Mode, Spacecraft, Vscmg

MU_EARTH = 398600441500000.0  # [m^3/s^2] Basilisk's Earth mu
IW1_SEED = 100.0 / (6000.0 * math.pi * 2.0 / 60.0)  # [kg m^2] 100 N m s at 6000 rpm

SEED_HUB = Hub(
    mHub=750.0, r_BcB_B=(-0.0002, 0.0001, 0.1),
    IHubPntBc_B=((900.0, 0.0, 0.0), (0.0, 800.0, 0.0), (0.0, 0.0, 600.0)),
    r_CN_NInit=(-4020338.690396649, 7490566.741852513, 5248299.211589362),
    v_CN_NInit=(-5199.77710904224, -3436.681645356935, 1041.576797498721),
    sigma_BNInit=(0.0, 0.0, 0.0), omega_BN_BInit=(0.08, 0.01, 0.0),
)

_C, _S = math.cos(math.radians(54.75)), math.sin(math.radians(54.75))
_SEED_FRAMES = (
    # (rGB_B, gsHat0_B, gtHat0_B, ggHat_B, Omega, gammaDot)
    ((0.1, 0.002, -0.02), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), 2000 * math.pi / 30, 0.06),
    ((0.0, -0.05, 0.0), (0.0, 1.0, 0.0), (-_S, 0.0, _C), (_C, 0.0, _S), 350 * math.pi / 30, 0.011),
    ((-0.1, 0.05, 0.05), (0.0, -1.0, 0.0), (_S, 0.0, _C), (-_C, 0.0, _S), -900 * math.pi / 30, -0.003),
)


def seed_device(k: int, mode: Mode = Mode.BALANCED, **changes) -> Vscmg:
    """Device k (0, 1, 2) of the seed spacecraft (Table 3 numbers with the reference's U_s, U_d)."""
    rGB, gs, gt, gg, Om, gd = _SEED_FRAMES[k]
    base = dict(mode=mode, rGB_B=rGB, gsHat0_B=gs, gtHat0_B=gt, ggHat_B=gg, Omega=Om, gamma=0.0,
                gammaDot=gd, IW1=IW1_SEED, IW2=IW1_SEED / 2, IW3=IW1_SEED / 2, IG1=0.1, IG2=0.2, IG3=0.3,
                U_s=0.048, U_d=0.0154, l=0.01, L=0.1, rGcG_G=(0.0001, -0.02, 0.1), massW=6.0, massG=6.0)
    base.update(changes)
    return Vscmg(**base)


def seed_spacecraft(modes: Mode | tuple[Mode, ...] = Mode.BALANCED, gravity: bool = True,
                    devices: tuple[int, ...] = (0, 1, 2)) -> Spacecraft:
    if isinstance(modes, Mode):
        modes = (modes,) * len(devices)
    vs = tuple(seed_device(k, m) for k, m in zip(devices, modes))
    return Spacecraft(SEED_HUB, vs, MU_EARTH if gravity else None)


def pyramid_geometry(n: int, skew_deg: float, radius: float = 0.5, height: float = -0.3):
    """Per device (rGB_B, gsHat0_B, gtHat0_B, ggHat_B) of an N-device pyramid of skew angle ``skew_deg``.

    Device i sits at azimuth 2 pi i / N, radius ``radius``, height ``height``; its gimbal axis is tilted
    by the skew angle from b3 towards its radial direction; its spin axis at gamma = 0 is azimuthal.
    """
    b = math.radians(skew_deg)
    out = []
    for i in range(n):
        a = 2 * math.pi * i / n
        e_r = np.array([math.cos(a), math.sin(a), 0.0])
        e_a = np.array([-math.sin(a), math.cos(a), 0.0])
        gg = math.sin(b) * e_r + math.cos(b) * np.array([0, 0, 1.0])
        gs = e_a
        gt = np.cross(gg, gs)
        out.append((tuple(radius * e_r + [0, 0, height]), tuple(gs), tuple(gt), tuple(gg)))
    return out


def pyramid(n: int = 4, skew_deg: float = math.degrees(math.acos(1 / math.sqrt(3))),
            mode: Mode = Mode.BALANCED, Omega: float = 4000 * math.pi / 30, radius: float = 0.5,
            height: float = -0.3) -> Spacecraft:
    """N devices spaced evenly in azimuth, gimbal axes tilted by the skew angle from the b3 axis."""
    devs = [seed_device(0, mode, rGB_B=r, gsHat0_B=gs, gtHat0_B=gt, ggHat_B=gg, Omega=Omega, gammaDot=0.0)
            for r, gs, gt, gg in pyramid_geometry(n, skew_deg, radius, height)]
    hub = Hub(mHub=750.0, r_BcB_B=(-0.0002, 0.0001, 0.1),
              IHubPntBc_B=((900.0, 0.0, 0.0), (0.0, 800.0, 0.0), (0.0, 0.0, 600.0)),
              r_CN_NInit=(0.0, 0.0, 0.0), v_CN_NInit=(0.0, 0.0, 0.0), sigma_BNInit=(0.0, 0.0, 0.0),
              omega_BN_BInit=(0.0, 0.0, 0.0))
    return Spacecraft(hub, tuple(devs), None)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random proper rotation matrix (columns right-handed)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    if np.linalg.det(q) < 0:
        q[:, 2] *= -1
    return q


def random_device(rng: np.random.Generator, mode: Mode) -> Vscmg:
    R = random_rotation(rng)
    iw1 = rng.uniform(0.05, 0.3)
    iwt = rng.uniform(0.3, 0.7) * iw1
    return Vscmg(
        mode=mode, rGB_B=tuple(rng.uniform(-0.5, 0.5, 3)), gsHat0_B=tuple(R[:, 0]), gtHat0_B=tuple(R[:, 1]),
        ggHat_B=tuple(R[:, 2]), Omega=float(rng.uniform(-400, 400)), gamma=float(rng.uniform(-math.pi, math.pi)),
        gammaDot=float(rng.uniform(-0.1, 0.1)), IW1=iw1, IW2=iwt, IW3=iwt,
        IG1=float(rng.uniform(0.05, 0.3)), IG2=float(rng.uniform(0.05, 0.3)), IG3=float(rng.uniform(0.05, 0.3)),
        U_s=float(rng.uniform(0.0, 0.06)), U_d=float(rng.uniform(0.0, 0.02)), l=float(rng.uniform(0, 0.02)),
        L=float(rng.uniform(0, 0.15)), rGcG_G=tuple(rng.uniform(-0.05, 0.1, 3)),
        massW=float(rng.uniform(3, 8)), massG=float(rng.uniform(3, 8)),
        u_s=float(rng.uniform(-0.01, 0.01)), u_g=float(rng.uniform(-0.01, 0.01)),
    )


def random_spacecraft(rng: np.random.Generator, n: int, modes: Mode | tuple[Mode, ...] | None = None,
                      gravity: bool = False, omega_scale: float = 0.1) -> Spacecraft:
    """A random spacecraft with ``n`` devices; ``modes`` None draws each device's mode at random."""
    if modes is None:
        modes = tuple(rng.choice(list(Mode)) for _ in range(n))
    elif isinstance(modes, Mode):
        modes = (modes,) * n
    R = random_rotation(rng)
    I = R @ np.diag(rng.uniform(500, 900, 3)) @ R.T  # any two principal moments outweigh the third
    sig = rng.uniform(-0.3, 0.3, 3)
    hub = Hub(
        mHub=float(rng.uniform(300, 1000)), r_BcB_B=tuple(rng.uniform(-0.1, 0.1, 3)),
        IHubPntBc_B=tuple(tuple(r) for r in I), r_CN_NInit=tuple(SEED_HUB.r_CN_NInit) if gravity else
        tuple(rng.uniform(-1, 1, 3)), v_CN_NInit=tuple(SEED_HUB.v_CN_NInit) if gravity else
        tuple(rng.uniform(-0.1, 0.1, 3)), sigma_BNInit=tuple(sig),
        omega_BN_BInit=tuple(rng.uniform(-omega_scale, omega_scale, 3)),
    )
    return Spacecraft(hub, tuple(random_device(rng, m) for m in modes), MU_EARTH if gravity else None)
