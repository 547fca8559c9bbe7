"""Check 1: the balanced-limit reductions (seed eqs. 25->26 = 14, 27->28 = 15, 29->36 = 16, 37->38 = 17).

All expressions are symbolic in the state x, the controls u, the accelerations a and the parameter
vector p. The fully coupled model (mode jitter_fully_coupled, residual M a - f with every wheel angle
theta a free symbol) is taken to the *balanced limit* by substituting, in p, for every device

    U_s = 0 (d = 0), U_d = 0 (J13 = 0), l = 0, L = 0, rGcG_G = 0, IG12 = IG13 = IG23 = 0, IW3 = IW2.

Then, for each of the four groups of equations (translation, rotation, gimbal, wheel):

* terms: every named term of the seed's fully coupled equations (``verify.seed_terms``) that should
  vanish is substituted with *only its own* conditions and must then be zero; structural zero
  (CasADi folds it to the constant 0) where it does, otherwise a randomised zero test.
* FC limit = BALANCED model: the project's two models, row by row. Exact where the two expression
  graphs are structurally identical after the substitution (the translation rows), otherwise a
  randomised identity test of the value and of the Jacobian with respect to (x, u, a, q).
* FC limit = seed eqs. 14-17 (and 28): the same against the seed's explicit balanced equations.
* seed eqs. 25/27/29/37 = FC model: the seed's fully coupled equations, term by term, against the
  project's model, away from the limit (this is what makes the term names meaningful).
* BALANCED model = seed eqs. 14-17.
* conditions: relaxing any one condition (keeping the others) must break the reduction, which shows
  that each condition is needed; and the seed's "theta = 0" cannot stand in for IW2 = IW3.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs

from vscmg.model.build import ModelOptions, symbolic_expressions
from vscmg.model.layout import Layout
from vscmg.model.params import Mode, Shape, n_params, param_names

from . import identity, seed_terms
from .result import CheckResult
from .sampling import Sampler
from .seed_terms import ALL_CONDITIONS, CONDITIONS, GROUPS
from .subjects import Subject

TOL = 1e-12  # the bound for randomised identities (magnitude-relative; round-off is ~1e-16)
NEEDED_TOL = 1e-9  # relaxing a needed condition must leave a residual 1000 x the identity bound

FC_EQ = {"translation": "25", "rotation": "27", "gimbal": "29", "wheel": "37"}
BAL_EQ = {"translation": "14", "rotation": "15", "gimbal": "16", "wheel": "17"}
LIMIT_EQ = {"translation": "26", "rotation": "28", "gimbal": "36", "wheel": "38"}

_COND_FIELDS = {"d": ("U_s",), "J13": ("U_d",), "l": ("l",), "L": ("L",),
                "rGcG": ("rGcG_G[0]", "rGcG_G[1]", "rGcG_G[2]"), "IG12": ("IG12",), "IG13": ("IG13",),
                "IG23": ("IG23",)}


def limit(shape: Shape, p: cs.SX, conditions) -> cs.SX:
    """p with the given balanced-limit conditions imposed on every device (an expression of p)."""
    names = param_names(shape)
    idx = {nm: k for k, nm in enumerate(names)}
    entries = [p[k] for k in range(p.numel())]
    for i in range(shape.n):
        for c in conditions:
            if c == "IW2=IW3":
                entries[idx[f"vscmg[{i}].IW3"]] = p[idx[f"vscmg[{i}].IW2"]]
                continue
            for f in _COND_FIELDS[c]:
                entries[idx[f"vscmg[{i}].{f}"]] = cs.SX(0)
    return cs.vertcat(*entries)


def group_slices(layout: Layout) -> dict[str, slice]:
    """The rows of each group of equations (those of the accelerations)."""
    return {"translation": layout.rDDot, "rotation": layout.omegaDot, "gimbal": layout.gammaDDot,
            "wheel": layout.OmegaDot}


def _conds(keys) -> str:
    return ", ".join(CONDITIONS[k].split(" (")[0] for k in keys)


def run(subject: Subject, npts: int = 1000, seed: int = 1, options: ModelOptions = ModelOptions(),
        bal_options: ModelOptions = ModelOptions(), seed_mutate=None, jacobian: bool = True
        ) -> list[CheckResult]:
    sy = _symbolic(subject, options, bal_options, seed_mutate)
    G = group_slices(sy.layF)
    sub = lambda e, pv: cs.substitute(e, sy.ps, pv)  # noqa: E731

    # exact: structurally identical after the substitution?
    exact = {g: identity.structurally_equal(sub(sy.R_FC[sl], sy.pS), sub(sy.R_B[sl], sy.pS)) for g, sl in G.items()}

    # numbers: parameters through the free-parameter map q (frames stay orthonormal)
    S = Sampler(subject.spacecraft(Mode.JITTER_FULLY_COUPLED), seed)
    q = cs.SX.sym("q", S.pmap.nq)
    P = S.pmap.p_of_q(q)
    PS = cs.substitute(sy.pS, sy.ps, P)
    inputs = [sy.x, sy.u, sy.a, q]
    values = [S.states(npts), S.controls(npts), S.accelerations(npts), S.params(npts)]
    exprs = {"FC": sub(sy.R_FC, P), "sFC": sub(sy.R_sF, P), "FC_S": sub(sy.R_FC, PS), "B_S": sub(sy.R_B, PS),
             "s15_S": sub(sy.R_15, PS), "s28_S": sub(sy.R_28, PS)}
    pairs = [("seedfc", "sFC", "FC"), ("fc_bal", "FC_S", "B_S"), ("fc_s15", "FC_S", "s15_S"),
             ("fc_s28", "FC_S", "s28_S"), ("bal_s15", "B_S", "s15_S")]
    main = identity.compare_many(exprs, pairs, inputs, values, jacobian=jacobian)
    term_info, extra_exprs, extra_pairs = _vanishing_terms(sy, P)
    _condition_probes(sy, P, extra_exprs, extra_pairs)
    extra = identity.compare_many(extra_exprs, extra_pairs, inputs, values, jacobian=False)

    out = _group_results(subject, npts, jacobian, G, exact, main, term_info, extra)
    out += _condition_results(subject, npts, G, extra)
    return out


@dataclass(frozen=True)
class _Symbolic:
    """The residuals compared, symbolic in (x, u, a, p): the project's fully coupled (FC) and balanced
    (B) models, the seed's fully coupled equations and its balanced ones (eqs. 15 and 28 forms), and
    p in the full balanced limit (pS)."""

    shF: Shape
    layF: Layout
    x: cs.SX
    u: cs.SX
    a: cs.SX
    ps: cs.SX
    R_FC: cs.SX
    R_B: cs.SX
    eqF: seed_terms.Equations
    R_sF: cs.SX
    R_15: cs.SX
    R_28: cs.SX
    pS: cs.SX


def _symbolic(subject: Subject, options: ModelOptions, bal_options: ModelOptions, seed_mutate) -> _Symbolic:
    scF = subject.spacecraft(Mode.JITTER_FULLY_COUPLED)
    scB = subject.spacecraft(Mode.BALANCED)
    shF, shB = scF.shape, scB.shape
    layF, layB = Layout(shF), Layout(shB)
    assert n_params(shF) == n_params(shB)
    x = cs.SX.sym("x", layF.nx)
    u = cs.SX.sym("u", layF.nu)
    a = cs.SX.sym("a", layF.nq)
    ps = cs.SX.sym("p", n_params(shF))
    exF = symbolic_expressions(shF, x, u, ps, options)
    exB = symbolic_expressions(shB, x[:layB.nx], u, ps, bal_options)
    eqF = seed_terms.fully_coupled(shF, x, u, a, ps, seed_mutate)
    eq15 = seed_terms.balanced(shB, x, u, a, ps, seed_mutate)
    eq28 = seed_terms.balanced(shB, x, u, a, ps, seed_mutate, rotation_form="28")
    return _Symbolic(shF, layF, x, u, a, ps, exF["M"] @ a - exF["f"], exB["M"] @ a - exB["f"], eqF, eqF.residual(),
                     eq15.residual(), eq28.residual(), limit(shF, ps, ALL_CONDITIONS))


def _vanishing_terms(sy: _Symbolic, P: cs.SX) -> tuple[list, dict, list]:
    """The seed's terms that should vanish, with only their own conditions and in the full limit:
    (term, structural zero with its own conditions?, in the full limit?) and the randomised zero tests
    of those that are not structural zeros."""
    term_info = []
    extra_exprs, extra_pairs = {}, []
    for k, t in enumerate(sy.eqF.terms):
        if t.vanish is None:
            continue
        own = cs.substitute(t.expr, sy.ps, limit(sy.shF, sy.ps, t.vanish))
        full = cs.substitute(t.expr, sy.ps, sy.pS)
        s_own, s_full = identity.is_structural_zero(own), identity.is_structural_zero(full)
        term_info.append((k, t, s_own, s_full))
        if not s_own:
            extra_exprs[f"t{k}o"] = cs.substitute(own, sy.ps, P)
            extra_pairs.append((f"t{k}o", f"t{k}o", "0"))
        if not s_full:
            extra_exprs[f"t{k}f"] = cs.substitute(full, sy.ps, P)
            extra_pairs.append((f"t{k}f", f"t{k}f", "0"))
    return term_info, extra_exprs, extra_pairs


def _condition_probes(sy: _Symbolic, P: cs.SX, extra_exprs: dict, extra_pairs: list) -> None:
    """FC against B with one condition relaxed at a time, and with theta = 0 in place of IW2 = IW3."""
    sub = lambda e, pv: cs.substitute(e, sy.ps, pv)  # noqa: E731
    for c in ALL_CONDITIONS:
        pc = cs.substitute(limit(sy.shF, sy.ps, [k for k in ALL_CONDITIONS if k != c]), sy.ps, P)
        extra_exprs[f"needFC_{c}"], extra_exprs[f"needB_{c}"] = sub(sy.R_FC, pc), sub(sy.R_B, pc)
        extra_pairs.append((f"need_{c}", f"needFC_{c}", f"needB_{c}"))
    pc = cs.substitute(limit(sy.shF, sy.ps, [k for k in ALL_CONDITIONS if k != "IW2=IW3"]), sy.ps, P)
    th0 = cs.substitute(sub(sy.R_FC, pc), sy.x[sy.layF.theta], cs.SX.zeros(sy.layF.n_theta))
    extra_exprs["theta0FC"], extra_exprs["theta0B"] = th0, sub(sy.R_B, pc)
    extra_pairs.append(("theta0", "theta0FC", "theta0B"))


def _vanish_result(subject: Subject, npts: int, g: str, term_info: list, extra: dict) -> CheckResult:
    """The terms of group ``g``'s fully coupled equation that vanish, aggregated over the devices."""
    lines, worst, ok = [], 0.0, True
    by_name: dict[str, list] = {}
    for k, t, s_own, s_full in term_info:
        if t.group == g:
            by_name.setdefault(t.name, []).append((k, t, s_own, s_full))
    for name, items in by_name.items():
        rs = []
        for k, t, s_own, s_full in items:
            if not s_own:
                rs.append(float(extra[f"t{k}o"][0].max()))
            if not s_full:
                rs.append(float(extra[f"t{k}f"][0].max()))
        r = max(rs, default=0.0)
        worst = max(worst, r)
        ok &= r <= TOL
        if all(s_own for _, _, s_own, _ in items):
            how = "structural zero"
        else:
            how = f"zero to round-off, randomised ({r:.0e})" if r <= TOL else f"NOT ZERO ({r:.1e})"
        lines.append(f"vanishes  {name}: {_conds(items[0][1].vanish)} -> {how}")
    return CheckResult(f"reduce/{g}: terms of eq. {FC_EQ[g]} that vanish", subject.name,
                       f"exact, else random {npts}: zero", worst, TOL, ok, lines)


def _group_results(subject: Subject, npts: int, jacobian: bool, G: dict, exact: dict, main: dict,
                   term_info: list, extra: dict) -> list[CheckResult]:
    out: list[CheckResult] = []
    rnd = f"random {npts}: value+Jacobian" if jacobian else f"random {npts}: value"

    def identity_result(check: str, pair: str, g: str) -> CheckResult:
        rel, jrel = main[pair]
        r = float(rel[G[g]].max())
        j = float(jrel[G[g]].max()) if jrel is not None else 0.0
        return CheckResult(check, subject.name, rnd, max(r, j), TOL, max(r, j) <= TOL,
                           [f"value {r:.1e}, Jacobian {j:.1e}"])

    for g in GROUPS:
        out.append(_vanish_result(subject, npts, g, term_info, extra))
        fc_bal = identity_result(f"reduce/{g}: FC limit = BALANCED model", "fc_bal", g)
        if exact[g]:  # structurally identical: exact, randomised as well
            fc_bal = CheckResult(fc_bal.check, subject.name, "exact (structural)", 0.0, TOL, True,
                                 [f"randomised as well: {fc_bal.detail[0]}"])
        out.append(fc_bal)
        out.append(identity_result(f"reduce/{g}: FC limit = seed eq. {BAL_EQ[g]}", "fc_s15", g))
        if g == "rotation":
            out.append(identity_result("reduce/rotation: FC limit = seed eq. 28", "fc_s28", g))
        out.append(identity_result(f"seed-form/{g}: seed eq. {FC_EQ[g]} = FC model", "seedfc", g))
        out.append(identity_result(f"balanced/{g}: BALANCED model = seed eq. {BAL_EQ[g]}", "bal_s15", g))
    return out


def _condition_results(subject: Subject, npts: int, G: dict, extra: dict) -> list[CheckResult]:
    """Relaxing any one condition must break the reduction; theta = 0 cannot replace IW2 = IW3."""
    out = []
    for c in ALL_CONDITIONS:
        rel = extra[f"need_{c}"][0]
        per = {g: float(rel[sl].max()) for g, sl in G.items()}
        worst = max(per.values())
        broken = [g for g, v in per.items() if v > NEEDED_TOL]
        out.append(CheckResult(
            f"reduce/needs {CONDITIONS[c].split(' (')[0]}", subject.name,
            f"random {npts}: must fail", worst, NEEDED_TOL,
            worst > NEEDED_TOL, [f"{CONDITIONS[c]}: relaxing only this one breaks {', '.join(broken) or 'nothing'}; "
                                 + ", ".join(f"{g} {v:.1e}" for g, v in per.items())]))
    rel = extra["theta0"][0]
    per = {g: float(rel[sl].max()) for g, sl in G.items()}
    worst = max(per.values())
    out.append(CheckResult(
        "reduce/theta = 0 does not replace IW2 = IW3", subject.name,
        f"random {npts}: must fail", worst, NEEDED_TOL,
        worst > NEEDED_TOL, ["IW2 != IW3 with every theta = 0 (the seed's 'recall theta = 0'): "
                             + ", ".join(f"{g} {v:.1e}" for g, v in per.items())]))
    return out
