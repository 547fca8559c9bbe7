"""The MPC's QP solver (vscmg.mpc.qp): a Riccati interior-point method with a fixed iteration count, on
random stage-structured QPs, against a dense KKT solve (no bounds) and IPOPT (with bounds)."""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest

from vscmg.mpc.qp import QPShape, RiccatiIPM

NX, NU, N, M, MN = 4, 2, 10, 3, 2
NZ = NX + NU


def random_qp(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    H, g, A, B, c, C = [], [], [], [], [], []
    for _ in range(N):
        L = rng.normal(size=(NZ, NZ))
        H.append(L @ L.T / NZ + 0.1 * np.eye(NZ))
        g.append(rng.normal(size=NZ))
        A.append(np.eye(NX) + 0.1 * rng.normal(size=(NX, NX)))
        B.append(0.3 * rng.normal(size=(NX, NU)))
        c.append(0.1 * rng.normal(size=NX))
        C.append(rng.normal(size=(M, NZ)))
    col = lambda mats: np.column_stack([m.ravel(order="F") for m in mats])  # noqa: E731
    return {"H": col(H), "g": np.column_stack(g), "A": col(A), "B": col(B), "c": np.column_stack(c), "C": col(C),
            "lo": np.full((M, N), -0.5), "up": np.full((M, N), 0.3), "HN": np.eye(NX).ravel(),
            "gN": rng.normal(size=NX), "CN": rng.normal(size=(MN, NX)).ravel(order="F"), "loN": np.full(MN, -0.2),
            "upN": np.full(MN, 0.2), "e0": 0.1 * rng.normal(size=NX)}


def solver(iterations: int) -> cs.Function:
    d = cs.Sparsity.dense
    return RiccatiIPM(QPShape(NX, NU, N, d(NZ, NZ), d(M, NZ), d(NX, NX), d(MN, NX)), iterations).function()


def reference(q: dict, bounds: bool) -> tuple[np.ndarray, float]:
    """The same QP stated whole (w = [z_0 .. z_{N-1}, x_N]) and solved by IPOPT (tolerance 1e-10)."""
    w = cs.MX.sym("w", NZ * N + NX)
    z = [w[k * NZ:(k + 1) * NZ] for k in range(N)]
    xN = w[NZ * N:]
    mat = lambda v, r, c_: np.reshape(v, (r, c_), order="F")  # noqa: E731
    f = sum(0.5 * cs.bilin(mat(q["H"][:, k], NZ, NZ), z[k], z[k]) + cs.dot(q["g"][:, k], z[k]) for k in range(N))
    f += 0.5 * cs.bilin(mat(q["HN"], NX, NX), xN, xN) + cs.dot(q["gN"], xN)
    g, lbg, ubg = [z[0][:NX] - q["e0"]], [0.0] * NX, [0.0] * NX
    for k in range(N):
        nxt = z[k + 1][:NX] if k < N - 1 else xN
        g.append(cs.mtimes(mat(q["A"][:, k], NX, NX), z[k][:NX]) + cs.mtimes(mat(q["B"][:, k], NX, NU), z[k][NX:])
                 + q["c"][:, k] - nxt)
        lbg, ubg = lbg + [0.0] * NX, ubg + [0.0] * NX
    if bounds:
        for k in range(N):
            g.append(cs.mtimes(mat(q["C"][:, k], M, NZ), z[k]))
            lbg, ubg = lbg + list(q["lo"][:, k]), ubg + list(q["up"][:, k])
        g.append(cs.mtimes(mat(q["CN"], MN, NX), xN))
        lbg, ubg = lbg + list(q["loN"]), ubg + list(q["upN"])
    S = cs.nlpsol("S", "ipopt", {"x": w, "f": f, "g": cs.vertcat(*g)},
                  {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-10, "ipopt.sb": "yes"})
    sol = S(lbg=lbg, ubg=ubg)
    assert S.stats()["success"]
    return np.array(sol["x"]).ravel(), float(sol["f"])


def solved(q: dict, iterations: int) -> np.ndarray:
    r = solver(iterations)(**q)
    return np.concatenate([np.array(r["z"]).ravel(order="F"), np.array(r["xN"]).ravel()]), r


def test_without_bounds_one_iteration_is_the_kkt_solution():
    """Bounds far away: the first (unbounded) Riccati solve is the QP's solution, to rounding."""
    q = random_qp(0)
    for k in ("lo", "loN"):
        q[k] = np.full_like(q[k], -1e6)
    for k in ("up", "upN"):
        q[k] = np.full_like(q[k], 1e6)
    w, _ = solved(q, 1)
    ref, _ = reference(q, bounds=False)
    assert np.abs(w - ref).max() < 1e-7  # IPOPT's tolerance 1e-10 on an O(1) problem


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_with_bounds_it_converges_to_ipopts_solution(seed):
    """Active bounds at several stages: within 25 iterations the mean complementarity is below 1e-8, the
    objective IPOPT's to 1e-6 relative and the solution its to 1e-4 (the interior point stops at that
    complementarity; the bounds are O(1))."""
    q = random_qp(seed)
    w, r = solved(q, 25)
    ref, f_ref = reference(q, bounds=True)
    assert float(r["mu"]) < 1e-8 and float(r["infeasibility"]) < 1e-8
    assert np.abs(w - ref).max() < 1e-4
    z, xN = w[:NZ * N], w[NZ * N:]
    mat = lambda v, r_, c_: np.reshape(v, (r_, c_), order="F")  # noqa: E731
    f = sum(0.5 * z[k * NZ:(k + 1) * NZ] @ mat(q["H"][:, k], NZ, NZ) @ z[k * NZ:(k + 1) * NZ]
            + q["g"][:, k] @ z[k * NZ:(k + 1) * NZ] for k in range(N))
    f += 0.5 * xN @ mat(q["HN"], NX, NX) @ xN + q["gN"] @ xN
    assert abs(f - f_ref) < 1e-6 * max(1.0, abs(f_ref))


def test_too_few_iterations_are_not_converged():
    """The check above can fail: three iterations leave the same QP far from its solution."""
    q = random_qp(0)
    w, r = solved(q, 3)
    ref, _ = reference(q, bounds=True)
    assert float(r["mu"]) > 1e-4 and np.abs(w - ref).max() > 1e-2
