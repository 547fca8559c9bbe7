"""Checks 2-5: back-substitution, the mass matrix, power and momentum balance, Kane's method.

Each check builds the project's model symbolically (parameters through the free-parameter map of
``verify.sampling``), evaluates it on random points with a CasADi ``map`` and returns
:class:`~vscmg.verify.result.CheckResult` rows. ``options`` (a ``ModelOptions``) lets the tests hand
in a deliberately wrong model through its test-only ``mutate`` hook.

Tolerances (docs/verification.md):
* identities without a linear solve on either side: 1e-12, magnitude-relative (``verify.identity``);
* anything that compares the solutions of linear systems (back-substitution against LDL, Kane's
  accelerations against the model's, rates along xdot): 1e-10. Both sides are backward-stable solves
  of systems with cond(M) ~ 3e4 here, so they agree to ~cond(M) eps ~ 1e-11 and not better;
* positive definiteness: the smallest eigenvalue of the diagonally scaled M must be > 0 (Cholesky).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Iterator

import casadi as cs
import numpy as np

from vscmg.model.build import ModelOptions, symbolic_expressions
from vscmg.model.energy import centre_of_mass_state
from vscmg.model.layout import Layout
from vscmg.model.linalg import dcm_BN
from vscmg.model.params import Mode, Spacecraft
from vscmg.model.pview import ParamView

from . import identity, kane
from .frames import gimbal_frame, wheel_frame
from .result import CheckResult
from .sampling import Sampler
from .subjects import Subject

EPS = float(np.finfo(float).eps)
TOL_IDENTITY = 1e-12
TOL_SOLVE = 1e-10
TOL_SYMMETRY = 1e-12
TIDAL_MAX = 1e-6  # per-body gravity differs from the field at C by tidal terms only: far below this
CONVENTION_MIN = 1e-9  # the reference's gravity convention must visibly differ from a uniform field


def variants(subject: Subject) -> list[tuple[str, tuple[Mode, ...]]]:
    """The mode variants a check runs on: every device in one mode, and mixed (n >= 2)."""
    out = [(m.value, (m,) * subject.n) for m in Mode]
    if subject.n >= 2:
        out.append(("mixed", subject.mixed_modes()))
    return out


@dataclass
class Setup:
    sc: Spacecraft
    sampler: Sampler
    layout: Layout
    x: cs.SX
    u: cs.SX
    q: cs.SX
    P: cs.SX
    ex: dict

    @property
    def shape(self):
        return self.sc.shape


def setup(sc: Spacecraft, seed: int, options: ModelOptions, extra_theta: int = 0,
          axisymmetric: bool = True) -> Setup:
    S = Sampler(sc, seed, axisymmetric)
    lay = Layout(sc.shape)
    x = cs.SX.sym("x", lay.nx + extra_theta)
    u = cs.SX.sym("u", lay.nu)
    q = cs.SX.sym("q", S.pmap.nq)
    P = S.pmap.p_of_q(q)
    ex = symbolic_expressions(sc.shape, x[:lay.nx], u, P, options)
    return Setup(sc, S, lay, x, u, q, P, ex)


def variant_setups(subject: Subject, seed: int, options: ModelOptions, gravity: bool | None = None
                   ) -> Iterator[tuple[str, Setup]]:
    """(label, :func:`setup`) of each mode variant of ``subject`` (:func:`variants`); ``gravity``: the
    subject's unless given."""
    for label, modes in variants(subject):
        yield label, setup(subject.spacecraft(modes, gravity), seed, options)


def _batch(exprs, inputs, values):
    """Evaluate on all points; vectors come back (npts, k), matrices (npts, r, c)."""
    npts = values[0].shape[1]
    F = cs.Function("batch", inputs, [cs.densify(cs.SX(e)) for e in exprs]).map(npts)
    res = F(*values)
    res = res if isinstance(res, (list, tuple)) else [res]
    out = []
    for e, r in zip(exprs, res):
        r = np.asarray(r)
        rows, cols = cs.SX(e).shape
        out.append(r.T if cols == 1 else r.reshape(rows, npts, cols).transpose(1, 0, 2))
    return out


def _m_norm_rel(d: np.ndarray, z: np.ndarray, M: np.ndarray) -> np.ndarray:
    """sqrt(d^T M d / z^T M z) per point: the energy norm, so that every component counts in its units."""
    num = np.einsum("pi,pij,pj->p", d, M, d)
    den = np.einsum("pi,pij,pj->p", z, M, z)
    return np.sqrt(np.abs(num) / np.where(den > 0, den, 1.0))


# --------------------------------------------------------------------------------------------------
# Check 2: back-substitution (seed eqs. 1-13, 19-24, 39-62) equals the mass-matrix solve

def backsub(subject: Subject, npts: int = 1000, seed: int = 2, options: ModelOptions = ModelOptions()
            ) -> list[CheckResult]:
    out = []
    for label, st in variant_setups(subject, seed, options):
        S = st.sampler
        vals = [S.states(npts), S.controls(npts), S.params(npts)]
        a, a_bs, M = _batch([st.ex["a"], st.ex["a_bs"], st.ex["M"]], [st.x, st.u, st.q], vals)
        rel = _m_norm_rel(a_bs - a, a, M)
        cond = float(np.linalg.cond(M).max())
        worst = float(rel.max())
        out.append(CheckResult(
            f"backsub/{label}: accel_backsub = M^-1 f", subject.name,
            f"random {npts}: energy norm", worst, TOL_SOLVE, worst <= TOL_SOLVE,
            [f"gravity {'on' if subject.gravity else 'off'}; max cond(M) {cond:.1e} "
             f"(cond eps {cond * EPS:.0e})"]))
    return out


# --------------------------------------------------------------------------------------------------
# Check 3: M symmetric positive definite

def mass_matrix(subject: Subject, npts: int = 1000, seed: int = 3, options: ModelOptions = ModelOptions()
                ) -> list[CheckResult]:
    out = []
    for label, st in variant_setups(subject, seed, options):
        S = st.sampler
        vals = [S.states(npts), S.params(npts)]
        M = st.ex["M"]
        upper = [(i, j) for i in range(M.shape[0]) for j in range(i + 1, M.shape[1])]
        A = cs.vertcat(*[M[i, j] for i, j in upper])
        B = cs.vertcat(*[M[j, i] for i, j in upper])
        inputs = [st.x, st.q]
        sym = identity.compare_many({"A": A, "B": B}, [("s", "A", "B")], inputs, vals, jacobian=False)
        asym = float(sym["s"][0].max())
        Mv, = _batch([M], inputs, vals)
        d = np.sqrt(np.abs(np.einsum("pii->pi", Mv)))
        Ms = Mv / (d[:, :, None] * d[:, None, :])
        Ms = 0.5 * (Ms + Ms.transpose(0, 2, 1))
        lam = np.linalg.eigvalsh(Ms)
        lmin = float(lam[:, 0].min())
        chol = True
        try:
            np.linalg.cholesky(0.5 * (Mv + Mv.transpose(0, 2, 1)))
        except np.linalg.LinAlgError:
            chol = False
        out.append(CheckResult(
            f"massmatrix/{label}: M symmetric", subject.name,
            f"random {npts}: magnitude-rel.", asym, TOL_SYMMETRY, asym <= TOL_SYMMETRY,
            ["rows: translation = force balance m_sc rDDot - m_sc [c~] omegaDot + ... = F (seed eq. 25 "
             "times m_sc, not divided by m_sc as eq. 19); rotation = moments about B (eq. 27); gimbal = "
             "moments of gimbal and wheel about G along ggHat (eq. 29); wheel = moments of the wheel "
             "about its spin axis (eq. 37)"]))
        ok = chol and lmin > 0
        out.append(CheckResult(
            f"massmatrix/{label}: M positive definite", subject.name,
            f"random {npts}: min eig > tol", lmin, 0.0, ok,
            [f"Cholesky {'succeeds' if chol else 'FAILS'} at every point; smallest scaled eigenvalue "
             f"{lmin:.2e}, largest {float(lam[:, -1].max()):.2e}"]))
    return out


# --------------------------------------------------------------------------------------------------
# Check 4: power and momentum balance along xdot (no gravity)

def _jitter_loads(st: Setup):
    """Simple-jitter forces and torques (written here, not taken from the model): power, dH_N, dP_N."""
    lay, x = st.layout, st.x
    pv = ParamView(st.shape, st.P)
    sigma, w = x[lay.sigma_BN], x[lay.omega_BN_B]
    r_BN, v_BN = x[lay.r_BN_N], x[lay.v_BN_N]
    C_NB = dcm_BN(sigma).T
    power, torque_N, force_N = cs.SX(0), cs.SX.zeros(3), cs.SX.zeros(3)
    for i, mode in enumerate(st.shape.modes):
        if mode is not Mode.JITTER_SIMPLE:
            continue
        _, _, _, C_BG = gimbal_frame(pv.dev(i, "gsHat0_B"), pv.dev(i, "gtHat0_B"), pv.dev(i, "ggHat_B"),
                                     x[lay.gamma][i])
        w2, _, _ = wheel_frame(C_BG, x[lay.theta_index(i)])
        Om2 = x[lay.Omega][i] ** 2
        F_B, T_B = pv.dev(i, "U_s") * Om2 * w2, pv.dev(i, "U_d") * Om2 * w2
        rGB = pv.dev(i, "rGB_B")
        v_G_B = C_NB.T @ v_BN + cs.cross(w, rGB)  # the hub point G, where the force acts
        power += cs.dot(F_B, v_G_B) + cs.dot(T_B, w)
        torque_N += cs.cross(r_BN + C_NB @ rGB, C_NB @ F_B) + C_NB @ T_B
        force_N += C_NB @ F_B
    return power, torque_N, force_N


def balance(subject: Subject, npts: int = 1000, seed: int = 4, options: ModelOptions = ModelOptions()
            ) -> list[CheckResult]:
    out = []
    for label, st in variant_setups(subject, seed, options, gravity=False):
        S, lay, x, u, n = st.sampler, st.layout, st.x, st.u, st.shape.n
        em, xd, mp = st.ex["em"], st.ex["xdot"], st.ex["mp"]
        E = em["totOrbEnergy"] + em["totRotEnergy"]
        H = em["totRotAngMomPntC_N"] + em["totOrbAngMomPntN_N"]
        _, v_CN = centre_of_mass_state(x[lay.r_BN_N], x[lay.v_BN_N], x[lay.sigma_BN], x[lay.omega_BN_B], mp)
        Pm = mp["m_sc"] * v_CN
        Pj, Tj, Fj = _jitter_loads(st)
        power = cs.dot(u[n:], x[lay.Omega]) + cs.dot(u[:n], x[lay.gammaDot]) + Pj
        dE, dH, dP = cs.jtimes(E, x, xd), cs.jtimes(H, x, xd), cs.jtimes(Pm, x, xd)
        # scale: sum_k |dQ/dx_k| |xdot_k| + |expected| (the size of what the rate adds up)
        scE = cs.dot(cs.fabs(cs.gradient(E, x)), cs.fabs(xd)) + cs.fabs(power)
        scH = cs.fabs(cs.jacobian(H, x)) @ cs.fabs(xd) + cs.fabs(Tj)
        scP = cs.fabs(cs.jacobian(Pm, x)) @ cs.fabs(xd) + cs.fabs(Fj)
        vals = [S.states(npts), S.controls(npts), S.params(npts)]
        rE, rH, rP = _batch([cs.fabs(dE - power) / scE, cs.fabs(dH - Tj) / scH, cs.fabs(dP - Fj) / scP],
                            [x, u, st.q], vals)
        has_jitter = any(m is Mode.JITTER_SIMPLE for m in st.shape.modes)
        what = "jitter torque" if has_jitter else "0"
        whatP = "jitter force" if has_jitter else "0"
        whatE = "u.rates" + (" + jitter power" if has_jitter else "")
        method = f"random {npts}: jtimes"
        notes = {
            "E": "E = totOrbEnergy + totRotEnergy, power = sum u_s Omega + u_g gammaDot"
                 + (" + F_j . v_G + T_j . omega (jitter force at the hub point G, torque on the hub)"
                    if has_jitter else ""),
            "H": "H = totRotAngMomPntC_N + totOrbAngMomPntN_N" + (
                "; jitter torque about N: (r_BN + [NB] rGB) x [NB] F_j + [NB] T_j" if has_jitter else ""),
            "P": "P = m_sc v_CN_N" + ("; jitter force [NB] F_j, F_j = U_s Omega^2 w2Hat" if has_jitter else ""),
        }
        for key, name, r, expect in (("E", "dE/dt", rE, whatE), ("H", "dH/dt", rH, what),
                                     ("P", "dP/dt", rP, whatP)):
            worst = float(np.max(r))
            out.append(CheckResult(f"balance/{label}: {name} = {expect}", subject.name, method, worst,
                                   TOL_SOLVE, worst <= TOL_SOLVE, ["no gravity; " + notes[key]]))
    return out


# --------------------------------------------------------------------------------------------------
# Check 5: Kane's method

def _kane_variant(subject, modes, gravity_on, options, npts, seed, axisymmetric=True):
    """Kane's (M_K, f_K per gravity model) and the model's zdot (default and gimbal_gravity_of_wheel)."""
    sc = subject.spacecraft(modes, gravity=gravity_on)
    kl = kane.KaneLayout(sc.shape)
    st = setup(sc, seed, options, extra_theta=len(kl.extra), axisymmetric=axisymmetric)
    S = st.sampler
    models = ("reference", "uniform", "per_body") if gravity_on else ("reference",)
    systems = {g: kane.kane_system(sc.shape, st.x, st.u, st.P, g) for g in models}
    MK = systems["reference"][0]  # gravity enters f_K only
    exprs = [MK] + [systems[g][1] for g in models] + [kane.model_speeds_rates(st.layout, st.ex["xdot"])]
    if gravity_on:
        opt_u = replace(options, gimbal_gravity_of_wheel=True)
        ex_u = symbolic_expressions(sc.shape, st.x[:st.layout.nx], st.u, st.P, opt_u)
        exprs.append(kane.model_speeds_rates(st.layout, ex_u["xdot"]))
    vals = [S.states(npts, extra_theta=len(kl.extra)), S.controls(npts), S.params(npts)]
    res = _batch(exprs, [st.x, st.u, st.q], vals)
    MKv = res[0]
    f = dict(zip(models, res[1:1 + len(models)]))
    z = {g: np.linalg.solve(MKv, f[g][..., None])[..., 0] for g in models}
    zM = {"default": res[1 + len(models)]}
    if gravity_on:
        zM["gimbal_gravity_of_wheel"] = res[2 + len(models)]
    return MKv, f, z, zM, float(np.linalg.cond(MKv).max())


def kane_check(subject: Subject, npts: int = 1000, seed: int = 5, options: ModelOptions = ModelOptions(),
               gravity_convention: bool = True) -> list[CheckResult]:
    out = []
    method = f"random {npts}: energy norm"
    for label, modes in variants(subject):
        jit = "; simple jitter: balanced dynamics + jitter force at G and torque on the hub" \
            if any(m is Mode.JITTER_SIMPLE for m in modes) else ""
        fc = any(m is Mode.JITTER_FULLY_COUPLED for m in modes)
        MKv, f, z, zM, cond = _kane_variant(subject, modes, False, options, npts, seed)
        worst = float(_m_norm_rel(z["reference"] - zM["default"], z["reference"], MKv).max())
        out.append(CheckResult(f"kane/{label}: accelerations = model", subject.name, method, worst,
                               TOL_SOLVE, worst <= TOL_SOLVE, [f"no gravity; max cond(M_K) {cond:.1e}{jit}"]))
        if label == "balanced" and gravity_convention:
            # the balanced model holds the wheel inertia in the gimbal frame: a real rotor only if IW2 = IW3
            MKa, _, za, zMa, _ = _kane_variant(subject, modes, False, options, npts, seed, axisymmetric=False)
            worst = float(_m_norm_rel(za["reference"] - zMa["default"], za["reference"], MKa).max())
            out.append(CheckResult(
                "kane/balanced, IW2 != IW3: model != spinning rotor", subject.name, f"random {npts}: must fail",
                worst, CONVENTION_MIN, worst > CONVENTION_MIN,
                ["with IW2 != IW3 a real wheel's inertia turns with theta; the balanced (and simple-jitter) "
                 "model holds diag(IW1, IW2, IW3) in the gimbal frame, so it assumes an axisymmetric rotor"]))
        MKv, f, z, zM, cond = _kane_variant(subject, modes, True, options, npts, seed)
        rel = lambda za, zb: float(_m_norm_rel(za - zb, za, MKv).max())  # noqa: E731
        worst = rel(z["reference"], zM["default"])
        out.append(CheckResult(
            f"kane/{label}+gravity: accelerations = model", subject.name, method, worst, TOL_SOLVE,
            worst <= TOL_SOLVE, [f"gravity as the reference: field g(r_C) on every body's mass, the wheel's "
                                 f"weight left out of its own gimbal's equation; max cond(M_K) {cond:.1e}{jit}"]))
        if not gravity_convention:
            continue
        worst = rel(z["uniform"], zM["gimbal_gravity_of_wheel"])
        out.append(CheckResult(
            f"kane/{label}+gravity uniform = model(gimbal_gravity_of_wheel)", subject.name, method, worst,
            TOL_SOLVE, worst <= TOL_SOLVE, ["uniform field g(r_C) on every body, wheel weight included "
                                            "everywhere = the model with ModelOptions(gimbal_gravity_of_wheel=True)"]))
        worst = rel(z["per_body"], z["uniform"])
        out.append(CheckResult(
            f"kane/{label}+gravity: per-body field ~ uniform (tidal)", subject.name, method, worst,
            TIDAL_MAX, worst < TIDAL_MAX,
            ["point-mass field at each body's own centre against g(r_C) on all: tidal terms ~ mu/r^3 x size"]))
        if fc:
            worst = rel(z["uniform"], zM["default"])
            n = subject.n
            tq = float(np.abs((f["uniform"] - f["reference"])[:, 6:6 + n]).max())
            out.append(CheckResult(
                f"kane/{label}+gravity: reference != uniform field", subject.name,
                f"random {npts}: must fail", worst, CONVENTION_MIN, worst > CONVENTION_MIN,
                ["the reference (Basilisk) omits the wheel's weight moment m_W ggHat.(r_WcG x g) from the "
                 f"gimbal equation: up to {tq:.2e} N m per gimbal at these points (commanded u_g ~ 1e-2 N m); "
                 "in free fall it is not cancelled by the wheel's inertial force. The model follows the "
                 "reference by default (ModelOptions.gimbal_gravity_of_wheel = False)"]))
    return out
