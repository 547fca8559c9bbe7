"""Identity tests of symbolic expressions: exact (structural) and randomised (with the Jacobian).

* :func:`structurally_equal` - two SX expressions are the same expression graph (CasADi ``is_equal``
  to full depth): an exact identity, no numbers involved.
* :func:`is_structural_zero` - every entry is the constant 0 after CasADi's simplifications.
* :func:`randomised` - A and B evaluated on many random points (a CasADi ``map``), with the residual
  relative to the size of the terms, and, optionally, the Jacobian of A - B with respect to every
  input, relative to the size of the Jacobians.

Relative to what. Two correct expressions of the same quantity differ by round-off, and round-off is
proportional not to the value of an expression but to the size of what it adds up on the way: the wheel
equation's value is ~1 N m while its gyroscopic terms are ~|I_W| Omega^2 ~ 1e4 N m that cancel. So
every expression E also gets its *magnitude* |E|_abs (:func:`magnitude`): E re-evaluated with every
sum and difference replaced by the sum of the magnitudes of its operands, every product by the
product of magnitudes (the classical running error bound: |fl(E) - E| <~ n eps |E|_abs). The
relative residual of entry k at one point is
    |A_k - B_k| / (|A_k|_abs + |B_k|_abs)
and that of the Jacobian the same per entry, with the Jacobians' own magnitudes; an entry that is
exactly zero on both sides counts as 0. The largest over entries and points is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs
import numpy as np

EQUAL_DEPTH = 1_000_000  # is_equal depth: far beyond any expression here


_UNARY_SAME = {cs.OP_NEG, cs.OP_FABS, cs.OP_ASSIGN}
_UNARY_VALUE = {cs.OP_SIN, cs.OP_COS, cs.OP_TAN, cs.OP_EXP, cs.OP_LOG, cs.OP_ATAN, cs.OP_ASIN, cs.OP_ACOS,
                cs.OP_SINH, cs.OP_COSH, cs.OP_TANH, cs.OP_SIGN, cs.OP_FLOOR, cs.OP_CEIL, cs.OP_NOT,
                cs.OP_ERF, cs.OP_LOG1P, cs.OP_EXPM1}
_SLOPE = {cs.OP_SIN: cs.cos, cs.OP_COS: cs.sin, cs.OP_EXP: cs.exp, cs.OP_TANH: lambda a: 1 - cs.tanh(a) ** 2,
          cs.OP_ATAN: lambda a: 1 / (1 + a ** 2), cs.OP_TAN: lambda a: 1 + cs.tan(a) ** 2}
_BINARY_LOGIC = {cs.OP_LT, cs.OP_LE, cs.OP_EQ, cs.OP_NE, cs.OP_AND, cs.OP_OR}


def magnitude(exprs: list[cs.SX], inputs: list[cs.SX], leaves: list[cs.SX] | None = None) -> list[cs.SX]:
    """|E|_abs of each expression (same shape, dense), as expressions of the same inputs.

    Walks CasADi's instruction list of Function(inputs, exprs): sums and differences add the
    magnitudes of their operands, products multiply them, a quotient divides by the value of the
    divisor, elementary functions of exact arguments (angles) take the magnitude of their value.
    ``leaves`` (symbols shaped as the inputs) stand for the inputs' magnitudes if given, else |input|.
    """
    exprs = [cs.densify(cs.SX(e)) for e in exprs]
    f = cs.Function("magnitude", inputs, exprs)
    vals = f.instructions_sx()
    B, U = cs.SX.binary, cs.SX.unary
    ADD, MUL, DIV, FABS = cs.OP_ADD, cs.OP_MUL, cs.OP_DIV, cs.OP_FABS
    m: dict[int, cs.SX] = {}
    val: dict[int, cs.SX] = {}
    outs = [cs.SX.zeros(e.shape) for e in exprs]
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        i, o = f.instruction_input(k), f.instruction_output(k)
        if op == cs.OP_OUTPUT:
            outs[o[0]].nz[o[1]] = m[i[0]]
            continue
        if op == cs.OP_INPUT:
            x = inputs[i[0]].nz[i[1]]
            val[o[0]] = x
            m[o[0]] = U(FABS, x) if leaves is None else leaves[i[0]].nz[i[1]]
            continue
        val[o[0]] = vals.nz[k]
        if op == cs.OP_CONST:
            mk = cs.SX(abs(float(f.instruction_constant(k))))
        elif op in (cs.OP_ADD, cs.OP_SUB):
            mk = B(ADD, m[i[0]], m[i[1]])
        elif op == cs.OP_MUL:
            mk = B(MUL, m[i[0]], m[i[1]])
        elif op == cs.OP_DIV:  # |a|_abs |b|_abs / b^2: |a/b| for an exact b, and sensitive to both
            mk = B(DIV, B(MUL, m[i[0]], m[i[1]]), U(cs.OP_SQ, val[i[1]]))
        elif op in _UNARY_SAME:
            mk = m[i[0]]
        elif op == cs.OP_TWICE:
            mk = B(ADD, m[i[0]], m[i[0]])
        elif op == cs.OP_SQ:
            mk = B(MUL, m[i[0]], m[i[0]])
        elif op == cs.OP_SQRT:
            mk = U(cs.OP_SQRT, m[i[0]])
        elif op == cs.OP_INV:
            mk = B(DIV, m[i[0]], U(cs.OP_SQ, val[i[0]]))
        elif op in (cs.OP_POW, cs.OP_CONSTPOW):
            mk = B(op, m[i[0]], val[i[1]])
        elif op in (cs.OP_FMIN, cs.OP_FMAX):
            mk = B(cs.OP_FMAX, m[i[0]], m[i[1]])
        elif op == cs.OP_IF_ELSE_ZERO:
            mk = B(op, val[i[0]], m[i[1]])
        elif op in _SLOPE:  # |f(a)| + |f'(a)| (|a|_abs - |a|): first order in the operand's excess
            a = val[i[0]]
            mk = B(ADD, U(FABS, val[o[0]]),
                   B(MUL, U(FABS, _SLOPE[op](a)), B(cs.OP_SUB, m[i[0]], U(FABS, a))))
        elif op in _UNARY_VALUE or op == cs.OP_ATAN2:
            mk = U(FABS, val[o[0]])
        elif op in _BINARY_LOGIC:
            mk = cs.SX(0)
        else:
            raise NotImplementedError(f"magnitude: CasADi operation {op} not handled")
        m[o[0]] = mk
    return outs


def jacobian_magnitudes(exprs: list[cs.SX], inputs: list[cs.SX]) -> list[cs.SX]:
    """Scale of the round-off in the Jacobian of each E with respect to all inputs: d |E|_abs / d|v|.

    The magnitude is built on leaves t standing for |v|, differentiated with respect to t, and
    evaluated at t = |v| (so that an input that happens to be 0 still counts with slope 1).
    """
    leaves = [cs.SX.sym(f"abs{k}", x.sparsity()) for k, x in enumerate(inputs)]
    mags = magnitude(exprs, inputs, leaves)
    t, absv = cs.vertcat(*leaves), cs.fabs(cs.vertcat(*inputs))
    return [cs.substitute(cs.fabs(cs.densify(cs.jacobian(cs.vec(mE), t))), t, absv) for mE in mags]


def structurally_equal(A: cs.SX, B: cs.SX) -> bool:
    A, B = cs.SX(A), cs.SX(B)
    if A.shape != B.shape:
        return False
    return all(cs.is_equal(A[k], B[k], EQUAL_DEPTH) for k in range(A.numel()))


def is_structural_zero(A: cs.SX) -> bool:
    A = cs.SX(A)
    return all(A[k].is_zero() for k in range(A.numel()))


@dataclass
class Stat:
    residual: float  # largest relative residual
    jacobian: float | None  # largest relative Jacobian residual (None: not asked)
    points: int
    worst_point: int
    absolute: float  # largest absolute residual

    @property
    def worst(self) -> float:
        return max(self.residual, self.jacobian or 0.0)


def relative(diff: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """diff / scale entrywise, 0 where both are 0, inf where only the scale is 0."""
    out = np.zeros(np.shape(diff))
    nz = scale > 0
    out[nz] = diff[nz] / scale[nz]
    out[~nz & (diff > 0)] = np.inf
    return out


def randomised(A: cs.SX, B: cs.SX, inputs: list[cs.SX], values: list[np.ndarray], jacobian: bool = True,
               parallel: bool = True) -> Stat:
    """Compare A and B (same shape, expressions of ``inputs``) on the points ``values``.

    ``values[i]`` is an (inputs[i].numel(), npts) array. The Jacobian is taken with respect to all the
    inputs together.
    """
    A, B = cs.densify(cs.vec(cs.SX(A))), cs.densify(cs.vec(cs.SX(B)))
    npts = values[0].shape[1]
    mA, mB = magnitude([A, B], inputs)
    outs = [cs.fabs(A - B), mA + mB]
    if jacobian:
        v = cs.vertcat(*inputs)
        JA, JB = cs.densify(cs.jacobian(A, v)), cs.densify(cs.jacobian(B, v))
        mJA, mJB = jacobian_magnitudes([A, B], inputs)
        ratio = cs.fabs(JA - JB) / cs.fmax(mJA + mJB, 1e-300)
        outs.append(cs.vertcat(*(cs.mmax(ratio[k, :]) for k in range(A.numel()))))
    F = cs.Function("identity", inputs, outs)
    Fm = F.map(npts, "thread", 2) if parallel else F.map(npts)
    res = [np.asarray(r) for r in Fm(*values)]
    rel = relative(res[0], res[1])
    worst_pt = int(np.unravel_index(np.argmax(rel), rel.shape)[1]) if rel.size else 0
    jrel = float(res[2].max()) if jacobian and res[2].size else (0.0 if jacobian else None)
    return Stat(float(rel.max()) if rel.size else 0.0, jrel, npts, worst_pt,
                float(res[0].max()) if res[0].size else 0.0)


def compare_many(exprs: dict[str, cs.SX], pairs: list[tuple[str, str, str]], inputs: list[cs.SX],
                 values: list[np.ndarray], jacobian: bool = True, parallel: bool = False):
    """Several randomised comparisons in one mapped Function (shared subexpressions are computed once).

    ``exprs`` names the expressions; ``pairs`` lists (pair name, name of A, name of B), B may be
    "0" (A must vanish). Returns {pair name: (rel (rows,), jrel (rows,) or None)}: for every row the
    largest relative residual over the points (magnitude-relative, see the module docstring).
    """
    names = sorted({a for _, a, _ in pairs} | {b for _, _, b in pairs if b != "0"})
    E = {k: cs.densify(cs.vec(cs.SX(exprs[k]))) for k in names}
    mags = dict(zip(names, magnitude([E[k] for k in names], inputs)))
    v = cs.vertcat(*inputs)
    if jacobian:
        J = {k: cs.densify(cs.jacobian(E[k], v)) for k in names}
        mJ = dict(zip(names, jacobian_magnitudes([E[k] for k in names], inputs)))
    outs = []
    for _, a, b in pairs:
        A = E[a]
        Bv = cs.SX.zeros(A.shape) if b == "0" else E[b]
        mB = cs.SX.zeros(A.shape) if b == "0" else mags[b]
        outs += [cs.fabs(A - Bv), mags[a] + mB]
        if jacobian and b != "0":
            JB, mJB = J[b], mJ[b]
            ratio = cs.fabs(J[a] - JB) / cs.fmax(mJ[a] + mJB, 1e-300)
            outs.append(cs.vertcat(*(cs.mmax(ratio[k, :]) for k in range(A.numel()))))
    F = cs.Function("compare_many", inputs, outs)
    npts = values[0].shape[1]
    Fm = F.map(npts, "thread", 2) if parallel else F.map(npts)
    res = Fm(*values)
    res = [np.asarray(r) for r in (res if isinstance(res, (list, tuple)) else [res])]
    out, k = {}, 0
    for name, a, b in pairs:
        rel = relative(res[k], res[k + 1]).max(axis=1)
        k += 2
        jrel = None
        if jacobian and b != "0":
            jrel = res[k].max(axis=1)
            k += 1
        out[name] = (rel, jrel)
    return out
