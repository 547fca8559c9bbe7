"""A structure-exploiting QP solver for the MPC: a primal-dual interior-point method whose Newton systems
are solved by a Riccati recursion over the stages, with a fixed cap on its iterations (docs/mpc.md).

The QP, in the SQP's step d = (dx_0, du_0, ..., dx_N):

    min  sum_k 1/2 z_k' H_k z_k + g_k' z_k  +  1/2 x_N' H_N x_N + g_N' x_N,    z_k = [x_k; u_k]
    s.t. x_{k+1} = A_k x_k + B_k u_k + c_k,   x_0 = e_0,
         lo_k <= C_k z_k <= up_k,   lo_N <= C_N x_N <= up_N.

Each iteration is Mehrotra's predictor-corrector: the barrier-modified stage Hessians
H_k + C_k' W_k C_k (W = lambda / s of both sides) are factored once by the backward recursion
(P_k, the gain K_k and the Cholesky factor of G_k = R + B' P B), and two vector passes (predictor, corrector) reuse the
factors. So an iteration costs O(N (nx^3 + nx^2 nu)) and the solve at most ``iterations`` of them (it
stops once converged, and takes none when the unbounded solution keeps every bound): the time per QP is
bounded, which a flight computer needs, and the whole solver is CasADi Functions (SX stages, mapaccum
over the stages, one iteration Function called per iteration through a Switch) that generate C without
a heap.

Its sizes and sparsity patterns are fixed when it is built (:class:`QPShape`); every number is an input.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs

STEP_TO_BOUNDARY = 0.995
"""Fraction of the step to the boundary of s > 0 and lambda > 0 taken (the usual interior-point tau)."""


@dataclass(frozen=True)
class QPShape:
    """Sizes and sparsity of a stage-structured QP (the stage blocks are the same at every stage)."""

    nx: int
    nu: int
    N: int
    H: cs.Sparsity  # stage Hessian, nz x nz
    C: cs.Sparsity  # stage constraints, m x nz
    HN: cs.Sparsity  # terminal Hessian, nx x nx
    CN: cs.Sparsity  # terminal constraints, mN x nx
    A: cs.Sparsity | None = None  # the dynamics' state Jacobian, nx x nx (None: dense)

    @property
    def A_pattern(self) -> cs.Sparsity:
        return cs.Sparsity.dense(self.nx, self.nx) if self.A is None else self.A

    @property
    def nz(self) -> int:
        return self.nx + self.nu

    @property
    def m(self) -> int:
        return self.C.size1()

    @property
    def mN(self) -> int:
        return self.CN.size1()


def _sym(name: str, sp: cs.Sparsity) -> tuple[cs.SX, cs.SX]:
    """A column of nonzeros and the SX matrix with pattern ``sp`` made of them."""
    v = cs.SX.sym(name, sp.nnz())
    return v, cs.SX(sp, v)


def cholesky(G: cs.SX) -> cs.SX:
    """The lower Cholesky factor L of the symmetric positive definite G (L L' = G), written out
    (CasADi's symbolic inverse expands minors, which loses every digit on an ill-conditioned G)."""
    n = G.size1()
    L = [[cs.SX(0)] * n for _ in range(n)]
    for j in range(n):
        d = G[j, j] - sum((L[j][k] * L[j][k] for k in range(j)), cs.SX(0))
        L[j][j] = cs.sqrt(d)
        for i in range(j + 1, n):
            L[i][j] = (G[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), cs.SX(0))) / L[j][j]
    return cs.vertcat(*[cs.horzcat(*row) for row in L])


def forward_substitution(L: cs.SX, B: cs.SX) -> cs.SX:
    """L^-1 B for a lower-triangular L."""
    n = L.size1()
    rows = []
    for i in range(n):
        acc = B[i, :]
        for k in range(i):
            acc = acc - L[i, k] * rows[k]
        rows.append(acc / L[i, i])
    return cs.vertcat(*rows)


def back_substitution(L: cs.SX, B: cs.SX) -> cs.SX:
    """L'^-1 B for a lower-triangular L."""
    n = L.size1()
    rows: list = [None] * n
    for i in range(n - 1, -1, -1):
        acc = B[i, :]
        for k in range(i + 1, n):
            acc = acc - L[k, i] * rows[k]
        rows[i] = acc / L[i, i]
    return cs.vertcat(*rows)


def _gram(C: cs.SX, w: cs.SX) -> cs.SX:
    """C' diag(w) C, symmetric: its lower triangle computed and mirrored (half the products)."""
    return cs.tril2symm(cs.tril(cs.mtimes(C.T, cs.mtimes(cs.diag(w), C))))


def _mat(name: str, rows: int, cols: int) -> tuple[cs.SX, cs.SX]:
    v = cs.SX.sym(name, rows * cols)
    return v, cs.reshape(v, rows, cols)


class RiccatiIPM:
    """The solver's Functions for one :class:`QPShape`; :meth:`function` is the whole solve."""

    def __init__(self, shape: QPShape, iterations: int, name: str = "mpc_qp"):
        self.s, self.iterations, self.name = shape, int(iterations), name
        nx, nu, nz = shape.nx, shape.nu, shape.nz
        self.Hfull = cs.Sparsity.dense(nz, nz)
        self._stage_functions(nx, nu, nz)

    # ------------------------------------------------------------------ stage Functions (SX)

    def _stage_functions(self, nx: int, nu: int, nz: int) -> None:
        s = self.s
        # barrier-modified Hessian and gradient of a stage: H + C' diag(w) C, g + C' v
        hv, H = _sym("H", s.H)
        cv, C = _sym("C", s.C)
        w, v = cs.SX.sym("w", s.m), cs.SX.sym("v", s.m)
        g = cs.SX.sym("g", nz)
        Hm = cs.densify(H + _gram(C, w))
        self.modify_hess = cs.Function("qp_modify_hess", [hv, cv, w], [cs.vec(Hm)], ["H", "C", "w"], ["Hm"],
                                       {"cse": True})
        self.modify_grad = cs.Function("qp_modify_grad", [cv, g, v], [g + cs.mtimes(C.T, v)], ["C", "g", "v"], ["gm"],
                                       {"cse": True})
        hNv, HN = _sym("HN", s.HN)
        cNv, CN = _sym("CN", s.CN)
        wN, vN, gN = cs.SX.sym("w", s.mN), cs.SX.sym("v", s.mN), cs.SX.sym("g", nx)
        HNm = cs.densify(HN + _gram(CN, wN))
        self.modify_hess_N = cs.Function("qp_modify_hess_N", [hNv, cNv, wN], [cs.vec(HNm)], ["HN", "CN", "w"], ["Hm"],
                                         {"cse": True})
        self.modify_grad_N = cs.Function("qp_modify_grad_N", [cNv, gN, vN], [gN + cs.mtimes(CN.T, vN)],
                                         ["CN", "g", "v"], ["gm"], {"cse": True})
        # one backward step of the factorisation: P_{k+1} -> P_k, K_k, G_k^-1
        Pv, P = _mat("P", nx, nx)
        Hmv, Hm_ = _mat("Hm", nz, nz)
        Av, A = _sym("A", s.A_pattern)  # its sparsity kept: the products with it skip its zeros
        Bv, B = _mat("B", nx, nu)
        Q, S, R = Hm_[:nx, :nx], Hm_[nx:, :nx], Hm_[nx:, nx:]
        PA, PB = cs.mtimes(P, A), cs.mtimes(P, B)
        G = R + cs.mtimes(B.T, PB)
        M = S + cs.mtimes(B.T, PA)
        L = cholesky(G)
        Y = forward_substitution(L, M)  # L^-1 M
        K = -back_substitution(L, Y)  # -G^-1 M
        Pk = cs.tril2symm(cs.tril(Q + cs.mtimes(A.T, PA) - cs.mtimes(Y.T, Y)))  # the lower triangle, mirrored
        self.factor_step = cs.Function("qp_factor", [Pv, Hmv, Av, Bv], [cs.vec(Pk), cs.vec(K), cs.vec(L)],
                                       ["P_next", "Hm", "A", "B"], ["P", "K", "L"], {"cse": True})
        # one backward step of the vector pass: p_{k+1} -> p_k, kff_k
        pv = cs.SX.sym("p", nx)
        gmv = cs.SX.sym("gm", nz)
        cvec = cs.SX.sym("c", nx)
        Kv, Km = _mat("K", nu, nx)
        Lv, Lm = _mat("L", nu, nu)
        q, r = gmv[:nx], gmv[nx:]
        Pcp = cs.mtimes(P, cvec) + pv
        hh = r + cs.mtimes(B.T, Pcp)
        kff = -back_substitution(Lm, forward_substitution(Lm, hh))
        pk = q + cs.mtimes(A.T, Pcp) + cs.mtimes(Km.T, hh)
        self.vector_step = cs.Function("qp_vector", [pv, Pv, gmv, Av, Bv, cvec, Kv, Lv], [pk, kff],
                                       ["p_next", "P_next", "gm", "A", "B", "c", "K", "L"], ["p", "kff"],
                                       {"cse": True})
        # one forward step of the rollout
        xv = cs.SX.sym("x", nx)
        kf = cs.SX.sym("kff", nu)
        u = cs.mtimes(Km, xv) + kf
        xn = cs.mtimes(A, xv) + cs.mtimes(B, u) + cvec
        self.forward_step = cs.Function("qp_forward", [xv, Kv, kf, Av, Bv, cvec], [xn, cs.vertcat(xv, u)],
                                        ["x", "K", "kff", "A", "B", "c"], ["x_next", "z"], {"cse": True})
        # the stage constraint values C z (for the slacks' steps)
        zv = cs.SX.sym("z", nz)
        self.cons = cs.Function("qp_cons", [cv, zv], [cs.mtimes(C, zv)], ["C", "z"], ["Cz"], {"cse": True})
        xNv = cs.SX.sym("x", nx)
        self.cons_N = cs.Function("qp_cons_N", [cNv, xNv], [cs.mtimes(CN, xNv)], ["CN", "x"], ["Cz"], {"cse": True})

    # ------------------------------------------------------------------ the solve (MX)

    def _inputs(self):
        s = self.s
        N, nx, nu, nz = s.N, s.nx, s.nu, s.nz
        return {
            "H": cs.MX.sym("H", s.H.nnz(), N), "g": cs.MX.sym("g", nz, N),
            "A": cs.MX.sym("A", s.A_pattern.nnz(), N), "B": cs.MX.sym("B", nx * nu, N), "c": cs.MX.sym("c", nx, N),
            "C": cs.MX.sym("C", s.C.nnz(), N), "lo": cs.MX.sym("lo", s.m, N), "up": cs.MX.sym("up", s.m, N),
            "HN": cs.MX.sym("HN", s.HN.nnz()), "gN": cs.MX.sym("gN", nx), "CN": cs.MX.sym("CN", s.CN.nnz()),
            "loN": cs.MX.sym("loN", s.mN), "upN": cs.MX.sym("upN", s.mN), "e0": cs.MX.sym("e0", nx),
        }

    def _reversed(self, d: dict) -> dict:
        """The dynamics' data in reversed stage order (the backward passes' order), made once per graph
        and shared by its passes (each reversal is a copy in the work array)."""
        rev = list(range(self.s.N - 1, -1, -1))
        return {k: d[k][:, rev] for k in ("A", "B", "c")}

    def _solve_eq(self, d, rd, gm, gNm, factors):
        """The equality-constrained QP with the modified Hessians (factored) and gradients: z, x_N.
        ``rd``: :meth:`_reversed` of ``d``; ``factors``: :meth:`_factor`'s."""
        s = self.s
        N = s.N
        rev = list(range(N - 1, -1, -1))
        Ks, Ks_rev, Ls_rev, Pnext_rev = factors
        p_acc = self.vector_step.mapaccum("qp_vector_pass", N)
        # mapaccum carries p: inputs reversed in stage order
        ps, kffs = p_acc(gNm, Pnext_rev, gm[:, rev], rd["A"], rd["B"], rd["c"], Ks_rev, Ls_rev)
        kff = kffs[:, rev]
        fwd = self.forward_step.mapaccum("qp_forward_pass", N)
        xs, zs = fwd(d["e0"], Ks, kff, d["A"], d["B"], d["c"])
        return zs, xs[:, N - 1]

    def _factor(self, rd, Hm, HNm):
        """The backward recursion: (K_k in stage order; K_k, chol(G_k), P_{k+1} in reversed order, as the
        vector passes take them)."""
        s = self.s
        N = s.N
        rev = list(range(N - 1, -1, -1))
        fac = self.factor_step.mapaccum("qp_factor_pass", N)
        Ps_rev, Ks_rev, Ls_rev = fac(HNm, Hm[:, rev], rd["A"], rd["B"])
        Pnext_rev = cs.horzcat(HNm, Ps_rev[:, :N - 1])  # P_{k+1}, k = N-1 .. 0
        return Ks_rev[:, rev], Ks_rev, Ls_rev, Pnext_rev

    def function(self) -> cs.Function:
        """(the QP data) -> (z (nz x N), x_N, lam (2 m x N), lamN (2 mN), mu, infeasibility)."""
        s = self.s
        N, m, mN = s.N, s.m, s.mN
        d = self._inputs()
        # one-sided rows: C z <= up and -C z <= -lo; slacks and multipliers of both, stage by stage
        it_in = [cs.MX.sym("z", s.nz, N), cs.MX.sym("xN", s.nx), cs.MX.sym("s", 2 * m, N), cs.MX.sym("lam", 2 * m, N),
                 cs.MX.sym("sN", 2 * mN), cs.MX.sym("lamN", 2 * mN)]
        z, xN, sl, lam, sN, lamN = it_in
        hess, grad = self.modify_hess.map(N), self.modify_grad.map(N)
        cons = self.cons.map(N)
        e = cs.vertcat(d["up"], -d["lo"])
        eN = cs.vertcat(d["upN"], -d["loN"])

        def split(v, k):
            return v[:k, :], v[k:, :]

        su, sl_ = split(sl, m)
        lu, ll = split(lam, m)
        suN, slN = sN[:mN], sN[mN:]
        luN, llN = lamN[:mN], lamN[mN:]
        W = lu / su + ll / sl_
        WN = luN / suN + llN / slN
        count = 2 * m * N + 2 * mN
        mu = (cs.dot(cs.vec(sl), cs.vec(lam)) + cs.dot(sN, lamN)) / count

        def gradients(rho, rhoN):
            # g + C' (W (s - e) - rho / s) on both sides: the up rows with +C, the lo rows with -C
            vu = lu / su * (su - e[:m, :]) - rho[:m, :] / su
            vl = ll / sl_ * (sl_ - e[m:, :]) - rho[m:, :] / sl_
            vuN = luN / suN * (suN - eN[:mN]) - rhoN[:mN] / suN
            vlN = llN / slN * (slN - eN[mN:]) - rhoN[mN:] / slN
            return grad(d["C"], d["g"], vu - vl), self.modify_grad_N(d["CN"], d["gN"], vuN - vlN)

        Hm = hess(d["H"], d["C"], W)
        HNm = self.modify_hess_N(d["HN"], d["CN"], WN)
        rd = self._reversed(d)
        factors = self._factor(rd, Hm, HNm)

        def direction(rho, rhoN):
            gm, gNm = gradients(rho, rhoN)
            zp, xNp = self._solve_eq(d, rd, gm, gNm, factors)
            Cz = cons(d["C"], zp)
            CzN = self.cons_N(d["CN"], xNp)
            Dz, DzN = cs.vertcat(Cz, -Cz), cs.vertcat(CzN, -CzN)
            ds = e - Dz - sl
            dsN = eN - DzN - sN
            dl = cs.vertcat(lu / su, ll / sl_) * (Dz + sl - e) - lam - rho / sl
            dlN = cs.vertcat(luN / suN, llN / slN) * (DzN + sN - eN) - lamN - rhoN / sN
            return zp, xNp, ds, dl, dsN, dlN

        def max_step(v, dv):
            """The largest step keeping v + step dv >= 0 (1e300 when dv >= 0 everywhere)."""
            return cs.mmin(cs.if_else(dv < 0, -v / dv, 1e300))

        zero, zeroN = cs.MX.zeros(2 * m, N), cs.MX.zeros(2 * mN)
        _, _, ds_a, dl_a, dsN_a, dlN_a = direction(zero, zeroN)
        # one step length for the primal and the dual iterates: a QP's dual residual H z + g + C' lam couples
        # them (separate lengths, as in linear programming, stall it)
        a = cs.fmin(1.0, cs.fmin(cs.fmin(max_step(cs.vec(sl), cs.vec(ds_a)), max_step(sN, dsN_a)),
                                 cs.fmin(max_step(cs.vec(lam), cs.vec(dl_a)), max_step(lamN, dlN_a))))
        mu_aff = (cs.dot(cs.vec(sl + a * ds_a), cs.vec(lam + a * dl_a)) + cs.dot(sN + a * dsN_a, lamN + a * dlN_a)) / count
        sigma = cs.fmin(1.0, (mu_aff / mu) ** 3)
        zp, xNp, ds, dl, dsN, dlN = direction(ds_a * dl_a - sigma * mu, dsN_a * dlN_a - sigma * mu)
        a = cs.fmin(1.0, STEP_TO_BOUNDARY * cs.fmin(cs.fmin(max_step(cs.vec(sl), cs.vec(ds)), max_step(sN, dsN)),
                                                    cs.fmin(max_step(cs.vec(lam), cs.vec(dl)), max_step(lamN, dlN))))
        out = [z + a * (zp - z), xN + a * (xNp - xN), sl + a * ds, lam + a * dl, sN + a * dsN, lamN + a * dlN]
        data = list(d.values())
        it = cs.vertcat(*[cs.vec(v) for v in it_in])
        new = cs.vertcat(*[cs.vec(v) for v in out])
        converged = self._converged_function(it_in, d)
        step = cs.Function(f"{self.name}_iteration", [it, *data], [new, converged(new, *data)])
        hold = cs.Function(f"{self.name}_hold", [it, *data], [it, 1])
        return self._solve_function(cs.Function.if_else(f"{self.name}_next", hold, step), converged, d)

    def _converged_function(self, it_in: list, d: dict) -> cs.Function:
        """(iterate, data) -> 1 when it has converged (complementarity and the slacks' residual C z + s - e
        small), else 0. A converged iterate takes no more steps (beyond it the Riccati factors of the
        huge barrier weights lose digits), so the remaining iterations are skipped."""
        s = self.s
        N, m, mN = s.N, s.m, s.mN
        z, xN, sl, lam, sN, lamN = it_in
        e = cs.vertcat(d["up"], -d["lo"])
        eN = cs.vertcat(d["upN"], -d["loN"])
        mu = (cs.dot(cs.vec(sl), cs.vec(lam)) + cs.dot(sN, lamN)) / (2 * m * N + 2 * mN)
        Cz = self.cons.map(N)(d["C"], z)
        CzN = self.cons_N(d["CN"], xN)
        residual = cs.fmax(cs.mmax(cs.fabs(cs.vertcat(Cz, -Cz) + sl - e)),
                           cs.mmax(cs.fabs(cs.vertcat(CzN, -CzN) + sN - eN)))
        it = cs.vertcat(*[cs.vec(v) for v in it_in])
        return cs.Function(f"{self.name}_converged", [it, *d.values()],
                           [cs.logic_and(mu <= MU_STOP, residual <= RESIDUAL_STOP)])

    def _solve_function(self, step: cs.Function, converged: cs.Function, d: dict) -> cs.Function:
        """Start point, at most ``iterations`` steps (``step``: (converged, iterate, data) -> (the next
        iterate, converged), the iterate kept once converged), unpacked results and the status numbers."""
        s = self.s
        N, m, mN, nz, nx = s.N, s.m, s.mN, s.nz, s.nx
        data = [cs.MX.sym(k, v.sparsity()) for k, v in d.items()]
        dd = dict(zip(d.keys(), data))
        # start: the QP without its bounds (so every iterate keeps the dynamics: a convex combination of
        # points that do), the slacks it leaves clipped away from 0, multipliers mu0 / s
        Hm0 = self.modify_hess.map(N)(dd["H"], dd["C"], cs.MX.zeros(m, N))
        HNm0 = self.modify_hess_N(dd["HN"], dd["CN"], cs.MX.zeros(mN))
        gm0, gNm0 = dd["g"], dd["gN"]
        rd = self._reversed(dd)
        z0, xN0 = self._solve_eq(dd, rd, gm0, gNm0, self._factor(rd, Hm0, HNm0))
        e = cs.vertcat(dd["up"], -dd["lo"])
        eN = cs.vertcat(dd["upN"], -dd["loN"])
        Cz0, CzN0 = self.cons.map(N)(dd["C"], z0), self.cons_N(dd["CN"], xN0)
        slack, slackN = e - cs.vertcat(Cz0, -Cz0), eN - cs.vertcat(CzN0, -CzN0)
        s0 = cs.fmax(slack, SLACK_MIN)
        sN0 = cs.fmax(slackN, SLACK_MIN)
        lam0 = MU_START / s0
        lamN0 = MU_START / sN0
        # when the unbounded solution keeps every bound, it is the QP's solution (the KKT conditions hold
        # with no multiplier): returned as it is, no iteration taken (most calls of a slew's later part)
        inside = cs.logic_and(cs.mmin(cs.vec(slack)) >= 0, cs.mmin(slackN) >= 0)
        start = cs.if_else(inside,
                           cs.vertcat(cs.vec(z0), xN0, cs.vec(slack), cs.MX.zeros(2 * m * N), slackN,
                                      cs.MX.zeros(2 * mN)),
                           cs.vertcat(cs.vec(z0), xN0, cs.vec(s0), cs.vec(lam0), sN0, lamN0))
        # the iterations as calls of one Function (its C written once): a fold would copy every input it
        # does not carry once per iteration into the work array (13.5 MB of RAM for the reference MPC)
        final, done = start, cs.logic_or(inside, converged(start, *data))
        taken = cs.MX(0)
        for _ in range(self.iterations):
            taken = taken + 1 - done
            final, done = step(done, final, *data)
        sizes = [nz * N, nx, 2 * m * N, 2 * m * N, 2 * mN, 2 * mN]
        parts, o = [], 0
        for k in sizes:
            parts.append(final[o:o + k])
            o += k
        z, xN, sl, lam, sN, lamN = parts
        # the last iterate as it is: its states keep the dynamics to rounding at every stage (a roll-out of
        # the torques through the linearised dynamics would amplify that rounding over the horizon)
        Z = cs.reshape(z, nz, N)
        Cz = self.cons.map(N)(dd["C"], Z)
        CzN = self.cons_N(dd["CN"], xN)
        viol = cs.fmax(cs.mmax(cs.vertcat(cs.vec(Cz - dd["up"]), cs.vec(dd["lo"] - Cz), CzN - dd["upN"],
                                          dd["loN"] - CzN)), 0)
        mu = (cs.dot(sl, lam) + cs.dot(sN, lamN)) / (2 * m * N + 2 * mN)
        names = list(d.keys())
        return cs.Function(self.name, data, [Z, xN, cs.reshape(lam, 2 * m, N), lamN, mu, viol, taken], names,
                           ["z", "xN", "lam", "lamN", "mu", "infeasibility", "iterations"])


SLACK_MIN = 1.0
"""Smallest starting slack: a warm start that violates a linearised bound starts just inside it."""
MU_START = 10.0
"""Starting complementarity s lambda of every row."""
RESIDUAL_STOP = 1e-9
"""Largest |C z + s - e| (the bounds' units) below which, with MU_STOP, the iterations stop moving."""
MU_STOP = 1e-8
"""Mean complementarity below which the iterations stop moving (converged)."""
