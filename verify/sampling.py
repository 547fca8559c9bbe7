"""Random points for the randomised checks: states, controls, accelerations and parameters.

Parameters are symbolic too. They enter through a smaller vector ``q`` of *free* parameters that maps
onto the model's parameter vector ``p`` (order ``params.param_names``) by :meth:`ParamMap.p_of_q`:

* the hub: mHub, r_BcB_B, the six distinct entries of IHubPntBc_B (so the inertia stays symmetric);
* mu (with gravity);
* per device: rGB_B, a rotation ``phi`` (MRP) of the device's nominal gimbal frame, rGcG_G, IW1..IW3,
  IG1..IG3, IG12, IG13, IG23, U_s, U_d, l, L, massW, massG.

The gimbal frame is ``[gsHat0, gtHat0, ggHat] = dcm_BN(phi)^T G0_nominal``: right-handed and
orthonormal for every ``phi``, so a Jacobian with respect to ``q`` moves only along directions the
model is meant for (an identity that needs gs x gt = gg cannot hold off that set, and must not be
asked to). Command conditioning is off (its fields are constants).

Sampling (:class:`Sampler`) perturbs a spacecraft's numbers: positive scalars by a factor
exp(N(0, 0.25^2)), positions by N(0, 0.05^2) m, frames by a random MRP of size ~0.3 (about 70 deg);
point 0 is the spacecraft's own numbers. Balanced and simple-jitter devices keep IW3 = IW2 (those
modes assume an axisymmetric rotor, docs/verification.md); fully coupled devices draw IW3 on its own.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs
import numpy as np

from vscmg.model.layout import Layout
from vscmg.model.linalg import dcm_BN
from vscmg.model.params import CONDITIONING_FIELDS, Mode, Shape, Spacecraft, n_params

HUB_Q = ("mHub", "r_BcB_B[0]", "r_BcB_B[1]", "r_BcB_B[2]", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
DEV_Q = ("rGB_B[0]", "rGB_B[1]", "rGB_B[2]", "phi[0]", "phi[1]", "phi[2]",
         "rGcG_G[0]", "rGcG_G[1]", "rGcG_G[2]", "IW1", "IW2", "IW3", "IG1", "IG2", "IG3",
         "IG12", "IG13", "IG23", "U_s", "U_d", "l", "L", "massW", "massG")


class ParamMap:
    """Free parameters q of a spacecraft shape and the map q -> p (symbolic)."""

    def __init__(self, sc: Spacecraft, axisymmetric: bool = True):
        """``axisymmetric``: balanced and simple-jitter devices take IW3 = IW2 (their q entry IW3 is
        ignored), the rotor those modes assume."""
        self.sc = sc
        self.axisymmetric = axisymmetric
        self.shape: Shape = sc.shape
        names = list(HUB_Q) + (["mu"] if self.shape.gravity else [])
        for i in range(self.shape.n):
            names += [f"vscmg[{i}].{k}" for k in DEV_Q]
        self.names = names
        self.nq = len(names)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def dev_index(self, i: int, field: str) -> int:
        return self.index(f"vscmg[{i}].{field}")

    def p_of_q(self, q: cs.SX) -> cs.SX:
        """The model's parameter vector as an expression of q."""
        out = [q[0], q[1], q[2], q[3]]
        Ixx, Iyy, Izz, Ixy, Ixz, Iyz = (q[k] for k in range(4, 10))
        out += [Ixx, Ixy, Ixz, Ixy, Iyy, Iyz, Ixz, Iyz, Izz]  # row-major, as params.pack
        k = 10
        if self.shape.gravity:
            out.append(q[k])
            k += 1
        for v in self.sc.vscmgs:
            d = {name: q[k + j] for j, name in enumerate(DEV_Q)}
            k += len(DEV_Q)
            R = dcm_BN(cs.vertcat(d["phi[0]"], d["phi[1]"], d["phi[2]"])).T
            frames = [R @ cs.DM(getattr(v, f)) for f in ("gsHat0_B", "gtHat0_B", "ggHat_B")]
            out += [d["rGB_B[0]"], d["rGB_B[1]"], d["rGB_B[2]"]]
            for fr in frames:
                out += [fr[0], fr[1], fr[2]]
            out += [d["rGcG_G[0]"], d["rGcG_G[1]"], d["rGcG_G[2]"]]
            tie = self.axisymmetric and v.mode is not Mode.JITTER_FULLY_COUPLED
            out += [d["IW1"], d["IW2"], d["IW2"] if tie else d["IW3"]]
            out += [d[f] for f in ("IG1", "IG2", "IG3", "IG12", "IG13", "IG23", "U_s", "U_d", "l", "L",
                                   "massW", "massG")]
            out += [cs.SX(float(getattr(v, f))) for f in CONDITIONING_FIELDS]
        p = cs.vertcat(*out)
        assert p.numel() == n_params(self.shape)
        return p

    def nominal(self) -> np.ndarray:
        """q of the spacecraft's own numbers (phi = 0)."""
        h = self.sc.hub
        I = np.asarray(h.IHubPntBc_B, dtype=float)
        q = [h.mHub, *h.r_BcB_B, I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
        if self.shape.gravity:
            q.append(self.sc.mu)
        for v in self.sc.vscmgs:
            q += [*v.rGB_B, 0.0, 0.0, 0.0, *v.rGcG_G, v.IW1, v.IW2, v.IW3, v.IG1, v.IG2, v.IG3,
                  v.IG12, v.IG13, v.IG23, v.U_s, v.U_d, v.l, v.L, v.massW, v.massG]
        return np.asarray(q, dtype=float)


def mrp_dcm(s) -> np.ndarray:
    """[BN] of an MRP, numerically (the same formula as ``linalg.dcm_BN``)."""
    s = np.asarray(s, dtype=float)
    s2 = float(s @ s)
    st = np.array([[0, -s[2], s[1]], [s[2], 0, -s[0]], [-s[1], s[0], 0]])
    return np.eye(3) + (8 * st @ st - 4 * (1 - s2) * st) / (1 + s2) ** 2


def _random_unit(rng, n):
    v = rng.normal(size=(3, n))
    return v / np.linalg.norm(v, axis=0)


@dataclass
class Sampler:
    """Random (x, u, a, q) around a spacecraft, for one model shape."""

    sc: Spacecraft
    seed: int = 0
    axisymmetric: bool = True

    def __post_init__(self):
        self.pmap = ParamMap(self.sc, self.axisymmetric)
        self.layout = Layout(self.sc.shape)
        self.rng = np.random.default_rng(self.seed)

    def params(self, n: int) -> np.ndarray:
        """(nq, n) free parameters; column 0 is the spacecraft's own numbers."""
        rng, pm = self.rng, self.pmap
        q0 = pm.nominal()
        Q = np.repeat(q0[:, None], n, axis=1)

        def fac(size):
            return np.exp(rng.normal(0.0, 0.25, size))

        Q[0] *= fac(n)
        Q[1:4] += rng.normal(0.0, 0.05, (3, n))
        I0 = np.asarray(self.sc.hub.IHubPntBc_B, dtype=float)
        lam0, V0 = np.linalg.eigh(I0)
        for j in range(n):
            phi = rng.normal(0.0, 0.15, 3)
            R = mrp_dcm(phi).T
            I = (R @ V0) @ np.diag(lam0 * fac(3)) @ (R @ V0).T
            Q[4:10, j] = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
        for i, v in enumerate(self.sc.vscmgs):
            k = lambda f: pm.dev_index(i, f)  # noqa: E731
            fc = v.mode is Mode.JITTER_FULLY_COUPLED
            for c in range(3):
                Q[k(f"rGB_B[{c}]")] += rng.normal(0.0, 0.05, n)
                Q[k(f"phi[{c}]")] = rng.normal(0.0, 0.3, n)
                Q[k(f"rGcG_G[{c}]")] += rng.normal(0.0, 0.02, n)
            for f in ("IW1", "IG1", "IG2", "IG3", "U_s", "U_d", "l", "L", "massW", "massG"):
                Q[k(f)] *= fac(n)
            Q[k("IW2")] = Q[k("IW1")] * rng.uniform(0.3, 0.7, n)
            free = fc or not self.axisymmetric
            Q[k("IW3")] = Q[k("IW1")] * rng.uniform(0.3, 0.7, n) if free else Q[k("IW2")]
            # products of inertia: small, and kept so that the gimbal inertia stays positive definite
            ig_min = np.min(Q[[k("IG1"), k("IG2"), k("IG3")]], axis=0)
            for f in ("IG12", "IG13", "IG23"):
                Q[k(f)] = rng.uniform(-0.25, 0.25, n) * ig_min
            # J13 = U_d must keep the wheel inertia positive definite: |U_d| < sqrt(IW1 IW3)
            Q[k("U_d")] = np.minimum(Q[k("U_d")], 0.5 * np.sqrt(Q[k("IW1")] * Q[k("IW3")]))
        Q[:, 0] = q0
        return Q

    def states(self, n: int, extra_theta: int = 0) -> np.ndarray:
        """(nx + extra_theta, n) states; extra_theta free wheel angles are appended (Kane's balanced)."""
        rng, lay, sh = self.rng, self.layout, self.sc.shape
        X = np.zeros((lay.nx + extra_theta, n))
        if sh.gravity:
            X[lay.r_BN_N] = _random_unit(rng, n) * rng.uniform(6.8e6, 8.0e6, n)
            X[lay.v_BN_N] = rng.normal(0.0, 4000.0, (3, n))
        else:
            X[lay.r_BN_N] = rng.normal(0.0, 1.0, (3, n))
            X[lay.v_BN_N] = rng.normal(0.0, 1.0, (3, n))
        X[lay.sigma_BN] = _random_unit(rng, n) * rng.uniform(0.0, 1.0, n)
        X[lay.omega_BN_B] = rng.normal(0.0, 0.2, (3, n))
        X[lay.gamma] = rng.uniform(-np.pi, np.pi, (sh.n, n))
        X[lay.gammaDot] = rng.normal(0.0, 0.3, (sh.n, n))
        X[lay.Omega] = rng.uniform(-400.0, 400.0, (sh.n, n))
        X[lay.theta] = rng.uniform(-np.pi, np.pi, (lay.n_theta, n))
        X[lay.nx:] = rng.uniform(-np.pi, np.pi, (extra_theta, n))
        return X

    def controls(self, n: int) -> np.ndarray:
        return self.rng.normal(0.0, 0.02, (self.layout.nu, n))

    def accelerations(self, n: int) -> np.ndarray:
        lay, rng = self.layout, self.rng
        A = np.empty((lay.nq, n))
        A[lay.rDDot] = rng.normal(0.0, 1.0, (3, n))
        A[lay.omegaDot] = rng.normal(0.0, 0.1, (3, n))
        A[lay.gammaDDot] = rng.normal(0.0, 1.0, (lay.n, n))
        A[lay.OmegaDot] = rng.normal(0.0, 10.0, (lay.n, n))
        return A
