"""Initial guesses: rest-to-rest attitude profiles, with the gimbals left alone or steered, or a
trajectory given by the user.

Kinds of guess (a multi-start, :meth:`vscmg.ocp.MultipleShooting.solve` with ``starts=K``, takes the
first K of :func:`start_specs`; they differ in kind, not in noise):

* **eigen-axis** (:func:`eigen_axis_guess`): the attitude turns about the eigen-axis with a smooth
  rest-to-rest profile (:data:`PROFILES`), the body rate is that rotation's, every other state stays at
  its initial value, the torques are zero. With the quintic profile this is the documented guess.
* **steered** (:func:`steered_guess`): the same attitude profile, and the gimbal angles that would
  produce it: the devices' angular momentum in B must follow ``h_B(t) = [BN](t) H_N - [I] omega(t)``
  (the total angular momentum H_N is conserved), so the gimbal rates are the singularity-robust
  pseudo-inverse ``gammaDot = A_h' (A_h A_h' + lambda 1)^-1 hDot_B`` of the array's Jacobian
  ``A_h = [h_1 gtHat_1 ... h_N gtHat_N]`` (``h_i = IW1 Omega_i``, wheel speeds held), integrated by RK4
  from the start, optionally plus a null motion along the gradient of the manipulability ``det(A A')``
  (``null_gain`` > 0 away from singular arrays, < 0 towards them): a different path of the gimbals
  for the same hub motion.
* **the long way round**: either of the above about the opposite axis through 360 deg - angle
  (:func:`vscmg.ocp.attitude.long_way`), when its MRPs stay within the transcription's bound.

The rigid-body minimum of the integral of torque squared is the cubic profile (a linear torque); the
quintic one has zero acceleration at both ends.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import casadi as cs
import numpy as np

from vscmg.model.layout import Layout

from .attitude import EigenAxisPath


def _quintic(t):
    return (t ** 3 * (10 - 15 * t + 6 * t ** 2), 30 * t ** 2 * (1 - t) ** 2, 60 * t * (1 - t) * (1 - 2 * t))


def _cubic(t):
    return 3 * t ** 2 - 2 * t ** 3, 6 * t * (1 - t), 6 - 12 * t


def _sine(t):
    return (1 - np.cos(np.pi * t)) / 2, np.pi / 2 * np.sin(np.pi * t), np.pi ** 2 / 2 * np.cos(np.pi * t)


PROFILES: dict[str, Callable] = {"quintic": _quintic, "cubic": _cubic, "sine": _sine}
"""Rest-to-rest profiles s(tau) from 0 to 1 over tau in [0, 1], with ds/dtau and d2s/dtau2: quintic
(zero rate and acceleration at both ends), cubic (zero rate; the rigid body's minimum-torque profile),
sine (half a cosine wave)."""


def profile(name: str, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.asarray(tau, dtype=float)
    return tuple(np.asarray(v, dtype=float) * np.ones_like(t) for v in PROFILES[name](t))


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
                     duration: float, shape: str = "quintic") -> Trajectory:
    """The eigen-axis guess (the documented one with the default quintic profile).

    The attitude turns about the path's axis with the rest-to-rest ``shape`` (:data:`PROFILES`), the
    body rate is that rotation's, every other state stays at its initial value and the torques are
    zero. The first node is the start state itself.
    """
    tau = np.linspace(0.0, 1.0, intervals + 1)
    s, ds, _ = profile(shape, tau)
    x = np.tile(np.asarray(x0, dtype=float), (intervals + 1, 1))
    x[:, layout.sigma_BN] = path.sigma(s)
    x[:, layout.omega_BN_B] = path.omega(ds / duration)
    x[0] = x0
    x[0, layout.sigma_BN] = path.sigma_start
    return Trajectory(x, np.zeros((intervals, layout.nu)))


@dataclass(frozen=True)
class ArrayData:
    """What a steered guess needs of the spacecraft: the torque axes A(gamma) (an SX Function of the
    gimbal angles, 3 x N), each wheel's spin momentum h_i = IW1 Omega_i [N m s], the inertia about B
    [kg m^2] and the total angular momentum H_N [N m s] at the start."""

    axes: cs.Function
    h_wheel: np.ndarray
    inertia: np.ndarray
    H_N: np.ndarray


STEER_SUBSTEPS = 8  # RK4 steps of the steering law per control interval
STEER_DAMPING = 1e-2  # lambda = STEER_DAMPING * max(h_i)^2 in the singularity-robust inverse


def _steering_step(arr: ArrayData, n: int, null_gain: float) -> cs.Function:
    """One RK4 step of the steering law: (gamma, hDot at t, t + dt/2, t + dt, dt) -> gamma, rate."""
    g = cs.SX.sym("gamma", n)
    hd = cs.SX.sym("hDot", 3)
    A = arr.axes(g)
    Ah = A * cs.repmat(cs.DM(arr.h_wheel).T, 3, 1)
    lam = STEER_DAMPING * float(np.max(np.abs(arr.h_wheel))) ** 2
    M = Ah @ Ah.T + lam * cs.DM.eye(3)
    rate = Ah.T @ cs.solve(M, hd)
    if null_gain:
        m = cs.det(A @ A.T)
        P = cs.DM.eye(n) - Ah.T @ cs.solve(M, Ah)
        rate = rate + null_gain * (P @ cs.gradient(m, g))
    f = cs.Function("steer_rate", [g, hd], [rate])
    h0, h1, h2, dt = cs.SX.sym("h0", 3), cs.SX.sym("h1", 3), cs.SX.sym("h2", 3), cs.SX.sym("dt")
    k1 = f(g, h0)
    k2 = f(g + dt / 2 * k1, h1)
    k3 = f(g + dt / 2 * k2, h1)
    k4 = f(g + dt * k3, h2)
    return cs.Function("steer_step", [g, h0, h1, h2, dt], [g + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), k1])


def steered_guess(layout: Layout, x0: np.ndarray, path: EigenAxisPath, intervals: int, duration: float,
                  arr: ArrayData, shape: str = "cubic", null_gain: float = 0.0,
                  gammaDot_max: float = np.inf) -> Trajectory:
    """The eigen-axis attitude profile ``shape`` with the gimbals steered to produce it (module
    docstring); gimbal rates clipped to ``gammaDot_max``, torques zero."""
    base = eigen_axis_guess(layout, x0, path, intervals, duration, shape)
    n = layout.n
    step = _steering_step(arr, n, null_gain)
    K = intervals * STEER_SUBSTEPS
    dt = duration / K
    tau = np.linspace(0.0, 1.0, 2 * K + 1)  # every half step
    s, ds, dds = profile(shape, tau)
    w = np.outer(ds * path.angle / duration, path.axis)  # omega_BN_B
    wd = np.outer(dds * path.angle / duration ** 2, path.axis)
    v = path.dcm_start @ arr.H_N  # H in the start's body frame, turned about the axis (axis_angle_dcm)
    e = path.axis
    c, sn = np.cos(path.angle * s)[:, None], np.sin(path.angle * s)[:, None]
    HB = c * v + (1 - c) * (e @ v) * e - sn * np.cross(e, v)
    hdot = -np.cross(w, HB) - wd @ arr.inertia.T
    x = base.x.copy()
    g0 = np.asarray(x0, dtype=float)[layout.gamma]
    run = step.mapaccum("steer", K)  # every step in one call
    G, R = run(g0, hdot[0:-1:2].T, hdot[1::2].T, hdot[2::2].T, cs.DM.ones(1, K) * dt)
    G, R = np.array(G, dtype=float), np.array(R, dtype=float)  # gamma after each step, rate at its start
    x[1:, layout.gamma] = G[:, STEER_SUBSTEPS - 1::STEER_SUBSTEPS].T
    x[1:-1, layout.gammaDot] = np.clip(R[:, STEER_SUBSTEPS::STEER_SUBSTEPS].T, -gammaDot_max, gammaDot_max)
    x[-1, layout.gammaDot] = 0.0  # the end is at rest
    return Trajectory(x, base.u.copy())


@dataclass(frozen=True)
class StartSpec:
    """One start of a multi-start: its name, how it is made, which way round."""

    name: str
    kind: str  # "eigen-axis" or "steered"
    shape: str  # a key of PROFILES
    null_gain: float = 0.0
    long_way: bool = False


def start_specs(count: int, long_way_possible: bool = True) -> list[StartSpec]:
    """The first ``count`` starts, in a fixed order (the same every run): the documented guess first,
    then the steered profiles, the bare cubic, null motions each way, the sine profile, the long way
    round (when ``long_way_possible``), and then steered null motions of growing gain."""
    fixed = [
        StartSpec("eigen-axis quintic (documented)", "eigen-axis", "quintic"),
        StartSpec("steered cubic", "steered", "cubic"),
        StartSpec("steered quintic", "steered", "quintic"),
        StartSpec("eigen-axis cubic", "eigen-axis", "cubic"),
        StartSpec("steered cubic, null motion away from singular", "steered", "cubic", 0.5),
        StartSpec("steered quintic, null motion towards singular", "steered", "quintic", -0.5),
        StartSpec("steered sine", "steered", "sine"),
    ]
    if long_way_possible:
        fixed += [StartSpec("steered cubic, the long way round", "steered", "cubic", long_way=True),
                  StartSpec("eigen-axis quintic, the long way round", "eigen-axis", "quintic", long_way=True)]
    out = fixed[:count]
    k = 0
    shapes = ("cubic", "quintic", "sine")
    while len(out) < count:
        gain = (1.0 + k // 6) * (1 if k % 2 == 0 else -1)
        shape = shapes[(k // 2) % 3]
        out.append(StartSpec(f"steered {shape}, null motion gain {gain:+g}", "steered", shape, gain))
        k += 1
    return out
