"""Move an SX Function from one CasADi version to another as plain data (its instruction list).

``Function.save`` / ``serialize`` of one CasADi release is refused by older ones (3.8 writes a
serialisation version 3.6 cannot read). An SX Function is, however, nothing but a list of scalar
instructions on a work vector: read an input entry, load a constant, apply one unary or binary
operation, write an output entry. :func:`export_function` writes that list as a JSON-able dict (the
operations by their ``OP_*`` names, which are stable across releases, never by their numbers, which
are not), and :func:`rebuild_function` replays it with ``SX.unary`` / ``SX.binary`` in whatever
CasADi imports it, so the rebuilt expression performs the same IEEE operations in the same order and
returns the same bits.

The rebuild side uses only API that CasADi 3.6 already has (it runs in a peer's environment under
casadi 3.6.7); the export side needs a Function with an SX algorithm (``is_a("SXFunction")``): expand an
MX Function first (``Function.expand``).

Constants are written as Python floats, which ``json`` prints exactly (shortest repr that reads back to
the same double), with ``Infinity`` / ``NaN`` for the non-finite ones (``json`` reads those back).
"""

from __future__ import annotations

FORMAT = "vscmg-sx-instructions"
VERSION = 1


def _op_names(cs) -> dict[int, str]:
    """{operation number: OP_ name} of the CasADi module ``cs``."""
    return {getattr(cs, n): n for n in dir(cs) if n.startswith("OP_")}


def _sparsity(sp) -> dict:
    return {"nrow": int(sp.size1()), "ncol": int(sp.size2()), "colind": [int(i) for i in sp.colind()],
            "row": [int(i) for i in sp.row()]}


def export_function(f) -> dict:
    """The instruction list of the SX Function ``f`` as a JSON-able dict (no CasADi object in it)."""
    import casadi as cs

    if not f.is_a("SXFunction"):
        raise ValueError(f"export_function: {f.name()} is not an SX Function (expand it first)")
    names = _op_names(cs)
    code = []
    for k in range(f.n_instructions()):
        op = names.get(f.instruction_id(k))
        if op is None:
            raise ValueError(f"export_function: {f.name()}: instruction {k} has operation number "
                             f"{f.instruction_id(k)}, which has no OP_ name in casadi {cs.__version__}")
        ins = [int(i) for i in f.instruction_input(k)]
        outs = [int(i) for i in f.instruction_output(k)]
        if op == "OP_CONST":
            code.append([op, outs[0], float(f.instruction_constant(k))])
        elif op == "OP_INPUT":
            code.append([op, outs[0], ins[0], ins[1]])
        elif op == "OP_OUTPUT":
            code.append([op, ins[0], outs[0], outs[1]])
        else:
            code.append([op, outs[0], *ins])
    return {"format": FORMAT, "version": VERSION, "casadi": cs.__version__, "name": f.name(),
            "inputs": [{"name": f.name_in(i), "sparsity": _sparsity(f.sparsity_in(i))} for i in range(f.n_in())],
            "outputs": [{"name": f.name_out(i), "sparsity": _sparsity(f.sparsity_out(i))}
                        for i in range(f.n_out())],
            "work": int(f.sz_w()), "code": code}


def _op_numbers(cs) -> dict[str, int]:
    """{OP_ name: operation number} of the CasADi module ``cs``."""
    return {n: getattr(cs, n) for n in dir(cs) if n.startswith("OP_")}


UNARY = frozenset({
    "OP_ASSIGN", "OP_NEG", "OP_EXP", "OP_LOG", "OP_SQ", "OP_SQRT", "OP_SIN", "OP_COS", "OP_TAN",
    "OP_ASIN", "OP_ACOS", "OP_ATAN", "OP_NOT", "OP_FLOOR", "OP_CEIL", "OP_FABS", "OP_SIGN", "OP_ERF",
    "OP_INV", "OP_SINH", "OP_COSH", "OP_TANH", "OP_ASINH", "OP_ACOSH", "OP_ATANH", "OP_ERFINV",
    "OP_TWICE", "OP_LOG1P", "OP_EXPM1",
})
"""Scalar operations of one argument (CasADi's casadi_math classification, the same in 3.6 and 3.8)."""
BINARY = frozenset({
    "OP_ADD", "OP_SUB", "OP_MUL", "OP_DIV", "OP_POW", "OP_CONSTPOW", "OP_EQ", "OP_NE", "OP_LT", "OP_LE",
    "OP_AND", "OP_OR", "OP_IF_ELSE_ZERO", "OP_FMIN", "OP_FMAX", "OP_ATAN2", "OP_PRINTME", "OP_FMOD",
    "OP_COPYSIGN", "OP_HYPOT", "OP_REMAINDER",
})
"""Operations of two arguments."""


def rebuild_expressions(data: dict, inputs: list | None = None):
    """(input symbols, output expressions) of the exported ``data`` replayed in the imported CasADi.

    ``inputs``: SX expressions to substitute for the inputs (their shapes those of the export); None:
    new symbols named as the export's inputs."""
    import casadi as cs

    if data.get("format") != FORMAT or data.get("version") != VERSION:
        raise ValueError(f"rebuild: not a {FORMAT} v{VERSION} export")
    ops = _op_numbers(cs)

    def sparsity(d):
        return cs.Sparsity(d["nrow"], d["ncol"], d["colind"], d["row"])

    if inputs is None:
        inputs = [cs.SX.sym(d["name"], sparsity(d["sparsity"])) for d in data["inputs"]]
    in_nz = []
    for d, s in zip(data["inputs"], inputs):
        s = cs.SX(s)
        if s.size1() != d["sparsity"]["nrow"] or s.size2() != d["sparsity"]["ncol"]:
            raise ValueError(f"rebuild: input {d['name']} has shape {s.shape}, the export "
                             f"({d['sparsity']['nrow']}, {d['sparsity']['ncol']})")
        s = cs.project(s, sparsity(d["sparsity"])) if s.sparsity() != sparsity(d["sparsity"]) else s
        in_nz.append([s.nz[k] for k in range(s.nnz())])
    out_nz = [[cs.SX(0)] * len(d["sparsity"]["row"]) for d in data["outputs"]]
    w = [None] * data["work"]
    for ins in data["code"]:
        op = ins[0]
        if op == "OP_CONST":
            w[ins[1]] = cs.SX(float(ins[2]))
        elif op == "OP_INPUT":
            w[ins[1]] = in_nz[ins[2]][ins[3]]
        elif op == "OP_OUTPUT":
            out_nz[ins[2]][ins[3]] = w[ins[1]]
        elif op not in ops:
            raise ValueError(f"rebuild: operation {op} is unknown to casadi {cs.__version__}")
        elif op in UNARY:
            w[ins[1]] = cs.SX.unary(ops[op], w[ins[2]])
        elif op in BINARY:
            w[ins[1]] = cs.SX.binary(ops[op], w[ins[2]], w[ins[3]])
        else:
            raise ValueError(f"rebuild: operation {op} is not a scalar unary or binary operation")
    outs = []
    for d, nz in zip(data["outputs"], out_nz):
        sp = sparsity(d["sparsity"])
        outs.append(cs.SX(sp, cs.vertcat(*nz)) if nz else cs.SX(sp))
    return inputs, outs


def rebuild_function(data: dict, name: str | None = None):
    """The exported ``data`` as an SX Function of the imported CasADi (same names, same IO)."""
    import casadi as cs

    ins, outs = rebuild_expressions(data)
    return cs.Function(name or data["name"], ins, outs, [d["name"] for d in data["inputs"]],
                       [d["name"] for d in data["outputs"]])
