"""The result of one verification check, and the table and JSON that ``vscmg verify`` prints."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field


@dataclass
class CheckResult:
    check: str  # what is shown, e.g. "reduction/rotation: FC|balanced limit = BALANCED"
    subject: str  # the spacecraft, e.g. "seed3" or "random4"
    method: str  # how, e.g. "randomised, 1000 points, value + Jacobian"
    residual: float  # the largest residual (relative, see the method)
    tol: float
    passed: bool
    detail: list[str] = field(default_factory=list)  # findings: terms that vanish and why, conditions

    @property
    def status(self) -> str:
        return "pass" if self.passed else "FAIL"


LEGEND = [
    "methods: exact (structural) = the two expression graphs are identical after substitution;",
    "  random N: value+Jacobian = randomised identity on N points, largest of value and Jacobian residual,",
    "    each relative to the expressions' floating-point magnitude (docs/verification.md);",
    "  exact, else random N: zero = each named seed term is a structural zero, or zero to round-off;",
    "  must fail = a deliberately broken condition: the residual must EXCEED tol;",
    "  energy norm = sqrt(d^T M d / a^T M a) between two solutions of the equations of motion;",
    "  jtimes = d/dt along xdot by CasADi jtimes, relative to sum |dQ/dx| |xdot|;",
    "  min eig > tol = smallest eigenvalue of D^-1/2 M D^-1/2 (D = diag M), Cholesky must succeed.",
]


def _fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if x == 0:
        return "0"
    return f"{x:.1e}"


def table(results: list[CheckResult], details: bool = True) -> str:
    rows = [("subject", "check", "method", "largest residual", "tol", "result")]
    rows += [(r.subject, r.check, r.method, _fmt(r.residual), _fmt(r.tol), r.status) for r in results]
    widths = [max(len(row[k]) for row in rows) for k in range(len(rows[0]))]
    lines = []
    for j, row in enumerate(rows):
        lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip())
        if j == 0:
            lines.append("  ".join("-" * w for w in widths))
    if details:
        for r in results:
            if r.detail:
                lines.append("")
                lines.append(f"[{r.subject}] {r.check}:")
                lines += [f"  {d}" for d in r.detail]
    lines.append("")
    lines += LEGEND
    n_fail = sum(not r.passed for r in results)
    lines.append("")
    lines.append(f"{len(results)} checks, {n_fail} failed")
    return "\n".join(lines)


def to_json(results: list[CheckResult], extra: dict | None = None) -> str:
    out = {"checks": [dict(asdict(r), status=r.status) for r in results],
           "passed": all(r.passed for r in results)}
    if extra:
        out.update(extra)
    from vscmg.model.files import finite

    return json.dumps(finite(out), indent=2, default=float, allow_nan=False)  # strict JSON: no NaN
