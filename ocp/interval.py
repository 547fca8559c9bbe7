"""The interval map of the multiple-shooting transcription and its exact first and second derivatives.

One control interval of length h is ``m`` classical RK4 steps of the model's ``xdot`` with the torques
held (the model's own RK4 without command conditioning, which slews do not use, and without the MRP
switch, which the transcription's choice of MRP set makes unnecessary):

    F(x, u, h) = x_m,   x_{j+1} = x_j + dt/6 (k1 + 2 k2 + 2 k3 + k4),  dt = h / m.

Differentiating F symbolically as one expression is hopeless (2 RK4 steps of the 4-device pyramid:
23 k instructions for F, 0.73 M for its Jacobian, 2.2 M for the Hessian). The only nonlinear
operations of F are the 4 m calls of xdot, so its derivatives are assembled from three small SX
Functions of one call (CasADi AD, sparsity-exploiting):

* ``ode(x, u)``           xdot
* ``ode_jac(x, u)``       xdot and its Jacobian J = d xdot / d(x, u)
* ``ode_hess(x, u, mu)``  the Hessian of mu' xdot in (x, u)

Forward sensitivities through the stages give dF/d(x, u). For the Hessian of lam' F: a reverse sweep
gives each stage's output adjoint kbar_i (the total derivative of lam' F with respect to that stage's
xdot value), and, the stage inputs being affine in earlier stage outputs,

    d^2 (lam' F) / d z^2 = sum over stages i of W_i' ode_hess(a_i, u, kbar_i) W_i,

where z = (x, u) and W_i = d(a_i, u)/dz is the stage input's sensitivity. This is the exact Hessian
(tests compare it with CasADi's on the whole expression). The glue is MX, and code generation emits it
together with the three SX Functions it calls, so one small C file holds everything IPOPT needs.

On the parameter-vector model (``ParamMode.VECTOR``) every one of these Functions takes the parameter
vector ``p`` as its last input (the derivatives stay in (x, u)), so one build serves every spacecraft
of the model's shape; on the baked model the numbers are constants.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as cs

from vscmg.model.build import Model, rk4_sum
from vscmg.model.layout import Layout
from vscmg.model.params import ParamMode


@dataclass(frozen=True)
class IntervalFunctions:
    """The interval map and its derivatives (symbolic, or compiled with the same names and IO)."""

    F: cs.Function  # (x, u, h [, p]) -> x_next
    JF: cs.Function  # (x, u, h [, p]) -> x_next, jac (nx x (nx + nu)), y_sub, jac_sub, slopes, jac_slopes
    HF: cs.Function  # (x, u, h, lam, lam_sub, lam_slope [, p]) -> hess (upper triangle, (nx + nu)^2) of
    #                  lam' x_next + sum_j lam_sub_j' y_j + sum_j lam_slope_j' f_j
    ode: cs.Function | None  # (x, u [, p]) -> xdot, the SX Function the others call (None when loaded compiled)
    shared: bool = False  # True: every Function takes the parameter vector p last (ParamMode.VECTOR)
    external: tuple = ()  # jac_F, adj1_F, jac_adj1_F: F's derivatives under casadi.external's names
    SF: cs.Function | None = None  # (x, u, h [, p]) -> y_sub (nx x (m - 1)): the states after each of the m
    #                                RK4 steps inside the interval, slopes (nx x (m + 1)): xdot at every step end

    def all(self) -> list[cs.Function]:
        return [self.F, self.JF, self.HF, *self.external, *([self.SF] if self.SF is not None else [])]

    @property
    def substeps(self) -> int:
        """The RK4 step ends strictly inside the interval (steps per interval - 1): where path bounds are
        held too."""
        return 0 if self.SF is None else int(self.SF.size2_out(0))


def is_shared(model: Model) -> bool:
    """Whether ``model`` is the parameter-vector build (its Functions take ``p`` last)."""
    return model.param_mode is ParamMode.VECTOR


TRANSLATION = tuple(range(Layout.HUB_STATES)[Layout.translation])
"""Indices in x of r_BN_N and v_BN_N (``Layout.translation``): the translation, which a slew carries only
when the other states' xdot depends on it (:func:`carried_states`)."""


def interval_names(name: str, external: bool = False) -> list[str]:
    """The names of :func:`interval_functions`' Functions (F, JF, HF, then F's external derivatives,
    then SF), known before any is built."""
    F = f"{name}_F"
    return [F, f"{name}_JF", f"{name}_HF"] + ([f"jac_{F}", f"adj1_{F}", f"jac_adj1_{F}"] if external else []) + [
        f"{name}_SF"]


def carried_states(model: Model, node_exprs: tuple = (), x: cs.SX | None = None) -> tuple[int, ...]:
    """The model states the NLP carries at every node: all of them, or all but the translation.

    Without gravity the translation (r_BN_N, v_BN_N) is a cyclic coordinate of a slew: the xdot of
    sigma_BN, omega_BN_B, gamma, gammaDot, Omega (and theta) does not depend on it, no bound, end
    condition or cost term names it, so the NLP need not carry it (r and v are recovered after the
    solve by flying the full model's RK4 from the nodes, :func:`recovery_function`). This is decided
    structurally on the model's own ``xdot`` Function (``casadi.depends_on``), and on the node
    constraints' expressions ``node_exprs`` of the SX state ``x``: if any of them depends on the
    translation (gravity, a constraint on r or v), every state is carried.
    """
    lay = model.layout
    everything = tuple(range(lay.nx))
    rest = tuple(i for i in everything if i not in TRANSLATION)
    xs = cs.SX.sym("x", lay.nx)
    u = cs.SX.sym("u", lay.nu)
    pin = [cs.SX.sym("p", model["xdot"].size1_in(2))] if is_shared(model) else []
    e = model["xdot"](xs, u, *pin)
    trans = cs.vertcat(*[xs[i] for i in TRANSLATION])
    if cs.depends_on(e[list(rest)], trans):
        return everything
    if node_exprs:
        xt = cs.vertcat(*[x[i] for i in TRANSLATION])
        if any(cs.depends_on(c, xt) for c in node_exprs):
            return everything
    return rest


def embed(xr, states: tuple[int, ...], nx: int):
    """The model's full state with the carried ``states`` taken from ``xr`` and the others 0 (they do
    not enter what is computed from it, :func:`carried_states`)."""
    if len(states) == nx:
        return xr
    pos = {i: j for j, i in enumerate(states)}
    return cs.vertcat(*[xr[pos[i]] if i in pos else 0 for i in range(nx)])


def _xdot(model: Model, free_time: bool, states: tuple[int, ...] | None):
    """(xa, u, pin, pname, e): the SX ODE of the carried states (and the duration when free)."""
    lay = model.layout
    states = tuple(range(lay.nx)) if states is None else tuple(states)
    nk = len(states)
    xa = cs.SX.sym("x", nk + int(free_time))
    u = cs.SX.sym("u", lay.nu)
    if is_shared(model):
        p = cs.SX.sym("p", model["xdot"].size1_in(2))
        pin, pname = [p], ["p"]
    else:
        pin, pname = [], []
    e = model["xdot"](embed(xa[:nk], states, lay.nx), u, *pin)
    if nk < lay.nx:  # only the carried states' rates: CasADi keeps only the operations they need
        e = e[list(states)]
    if free_time:
        e = cs.vertcat(xa[nk] * e, 0)
    return xa, u, pin, pname, e


def ode_functions(model: Model, name: str, free_time: bool = False,
                  states: tuple[int, ...] | None = None) -> tuple[cs.Function, cs.Function, cs.Function]:
    """xdot, its Jacobian and the Hessian of mu' xdot as SX Functions of (x, u [, mu] [, p]).

    On the parameter-vector model (``ParamMode.VECTOR``) each takes ``p`` last, symbolic; the
    derivatives are in (x, u) only. On the baked model the numbers are constants.

    ``free_time``: the state is augmented with the duration T (constant, d T / d tau = 0) and time is
    normalised, tau = t / T: the ODE is d(x, T)/d tau = (T xdot(x, u), 0), so an interval of length
    h = 1 / N in tau is one of T / N seconds, and T is a state the NLP chooses.

    ``states``: the model states x holds (:func:`carried_states`; None: all of them); xdot is then the
    model's xdot restricted to those rates, the others' states set to 0.
    """
    x, u, pin, pname, e = _xdot(model, free_time, states)
    mu = cs.SX.sym("mu", x.numel())
    z = cs.vertcat(x, u)
    opts = {"cse": True}
    ode = cs.Function(f"{name}_ode", [x, u, *pin], [e], ["x", "u", *pname], ["xdot"], opts)
    jac = cs.Function(f"{name}_ode_jac", [x, u, *pin], [e, cs.jacobian(e, z)], ["x", "u", *pname],
                      ["xdot", "jac"], opts)
    hess = cs.Function(f"{name}_ode_hess", [x, u, mu, *pin], [cs.hessian(cs.dot(mu, e), z)[0]],
                       ["x", "u", "mu", *pname], ["hess"], opts)
    return ode, jac, hess


def _rk4(ode, X, U, h, steps_per_interval: int, pin: list = ()):
    """``steps_per_interval`` classical RK4 steps of ``ode(x, u [, p])`` over h with u held: the model's
    RK4 sum (:func:`vscmg.model.build.rk4_sum`) added that many times."""
    dt = h / steps_per_interval
    y = X
    for _ in range(steps_per_interval):
        y = y + rk4_sum(ode, y, U, dt, list(pin))
    return y


def recovery_function(model: Model, steps_per_interval: int, states: tuple[int, ...], intervals: int) -> cs.Function:
    """(x_0 of the states not carried, X (carried, nk x N), U (nu x N), h [s] [, p]) -> the states not
    carried at nodes 1..N: the full model's interval map (the same ``steps_per_interval`` RK4 steps)
    flown from each node, its carried states taken from the NLP's node, the others from the previous
    interval's end.

    So the full trajectory's shooting gaps are the NLP's on the carried states and 0 (to rounding) on
    the others: the same discretisation, not an interpolation."""
    lay = model.layout
    drop = [i for i in range(lay.nx) if i not in states]
    xd = cs.MX.sym("xd", len(drop))
    xr = cs.MX.sym("xr", len(states))
    U = cs.MX.sym("u", lay.nu)
    h = cs.MX.sym("h")
    P = [cs.MX.sym("p", model["xdot"].size1_in(2))] if is_shared(model) else []
    pos_d, pos_r = {i: j for j, i in enumerate(drop)}, {i: j for j, i in enumerate(states)}
    X = cs.vertcat(*[xd[pos_d[i]] if i in pos_d else xr[pos_r[i]] for i in range(lay.nx)])
    y = _rk4(model["xdot"], X, U, h, steps_per_interval, P)
    one = cs.Function("recover_interval", [xd, xr, U, h, *P], [y[drop]])
    return one.mapaccum("recover", intervals)


@dataclass(frozen=True)
class _Interval:
    """The symbols of one interval and the three SX Functions its glue calls (the parameter vector, on
    the shared model, passed on)."""

    name: str
    steps_per_interval: int  # m
    nx: int
    nu: int
    X: cs.MX
    U: cs.MX
    h: cs.MX
    lam: cs.MX
    pin: list  # [p] on the shared model, else []
    pname: list
    ode0: cs.Function
    ode_jac0: cs.Function
    ode_hess0: cs.Function
    dt: cs.MX = field(init=False)  # h / m, one expression every sweep uses
    coef: tuple = field(init=False)  # stage input a_i = y + coef_i k_{i-1}
    weights: tuple = field(init=False)

    def __post_init__(self):
        dt = self.h / self.steps_per_interval
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "coef", (0, dt / 2, dt / 2, dt))
        object.__setattr__(self, "weights", (dt / 6, dt / 3, dt / 3, dt / 6))

    def ode(self, a, v):
        return self.ode0(a, v, *self.pin)

    def ode_jac(self, a, v):
        return self.ode_jac0(a, v, *self.pin)

    def ode_hess(self, a, v, m):
        return self.ode_hess0(a, v, m, *self.pin)

    def inputs(self, *more) -> tuple[list, list]:
        """(symbols, names) of a Function of (x, u, h, more... [, p])."""
        return ([self.X, self.U, self.h, *[m for m, _ in more], *self.pin],
                ["x", "u", "h", *[n for _, n in more], *self.pname])


@dataclass
class _Forward:
    """The forward sweep through the stages: the interval's end, its sensitivities, and what the
    reverse sweep and the path bounds read."""

    y: cs.MX  # the state at the interval's end
    Y: cs.MX  # d y / d(x, u)
    yh: cs.MX  # d y / d h
    stages: list  # per step, per stage: (input a, its sensitivity W = d(a, u)/dz, the stage Jacobian J)
    sub: list  # the states after each step inside the interval, and their sensitivities
    sub_jac: list
    slope: list  # xdot at every step end (k1 of each step, then one more at the end), and theirs
    slope_jac: list
    J_end: cs.MX = None
    W_end: cs.MX = None


def interval_functions(model: Model, steps_per_interval: int, name: str = "slew", free_time: bool = False,
                       external: bool = False, states: tuple[int, ...] | None = None) -> IntervalFunctions:
    """F, JF and HF of one interval of ``steps_per_interval`` RK4 steps of ``model``'s xdot.

    On the parameter-vector model every Function takes ``p`` last (one build per shape).
    ``free_time``: of the time-normalised ODE with the duration as a last state (:func:`ode_functions`).

    ``states``: of the carried model states only (:func:`carried_states`; None: all of them).

    ``external``: also F's derivatives as the Functions ``casadi.external`` looks up when a solver
    differentiates the compiled F itself (fatrop builds its own derivatives from the NLP's expression):
    ``jac_<F>`` (the Jacobian, from the forward sweep), ``adj1_<F>`` (the adjoint) and
    ``jac_adj1_<F>`` (its Jacobian: the Hessian of lam' F from the reverse sweep, and the Jacobian's
    transpose), with CasADi's own names and inputs. The interval length h is an NLP parameter, never a
    decision variable: its first derivatives are given (dF/dh from the forward sweep), its second
    derivatives are not (structural zeros in ``jac_adj1_<F>``'s h blocks and in d adj_h / d(x, u)).
    """
    lay = model.layout
    nx, nu = (lay.nx if states is None else len(states)) + int(free_time), lay.nu
    shared = is_shared(model)
    ode0, ode_jac0, ode_hess0 = ode_functions(model, name, free_time, states)
    pin, pname = ([cs.MX.sym("p", ode0.size1_in(2))], ["p"]) if shared else ([], [])
    iv = _Interval(name, steps_per_interval, nx, nu, cs.MX.sym("x", nx), cs.MX.sym("u", nu), cs.MX.sym("h"),
                   cs.MX.sym("lam", nx), pin, pname, ode0, ode_jac0, ode_hess0)
    F, SF = _plain_steps(iv)
    fw = _forward_sweep(iv)
    JF = cs.Function(f"{name}_JF", *_named(iv.inputs(),
                                           [fw.y, fw.Y, cs.horzcat(cs.MX(nx, 0), *fw.sub),
                                            cs.horzcat(cs.MX(nx, 0), *fw.sub_jac), cs.horzcat(*fw.slope),
                                            cs.horzcat(*fw.slope_jac)],
                                           ["x_next", "jac", "y_sub", "jac_sub", "slopes", "jac_slopes"]))
    # the Hessian of lam' F + sum_j lam_sub_j' y_j + sum_j lam_slope_j' f_j
    lam_sub = cs.MX.sym("lam_sub", nx, steps_per_interval - 1)
    lam_slope = cs.MX.sym("lam_slope", nx, steps_per_interval + 1)
    H = _reverse_sweep(iv, fw, None, None)  # what F's external derivatives use: lam' x_next alone
    HF = cs.Function(f"{name}_HF", *_named(iv.inputs((iv.lam, "lam"), (lam_sub, "lam_sub"), (lam_slope, "lam_slope")),
                                           [cs.triu(_reverse_sweep(iv, fw, lam_sub, lam_slope))], ["hess"]))
    ext = ()
    if external:
        if shared:
            raise ValueError("F's external derivatives are built for the baked model only")
        ext = _external_derivatives(iv, F.name(), fw, H)
    return IntervalFunctions(F, JF, HF, ode0, shared, ext, SF)


def _named(inputs: tuple[list, list], outs: list, out_names: list) -> tuple:
    """cs.Function's arguments after its name: inputs, outputs, their names."""
    return inputs[0], outs, inputs[1], out_names


def _plain_steps(iv: _Interval) -> tuple[cs.Function, cs.Function]:
    """F alone: the plain RK4 steps; and SF: the states after each step inside the interval, and xdot at
    every step end (the slopes of the path's Hermite interpolant, vscmg.ocp.path)."""
    y = iv.X
    y_sub, slopes = [], []
    for j in range(iv.steps_per_interval):
        slopes.append(iv.ode(y, iv.U))
        y = y + rk4_sum(iv.ode, y, iv.U, iv.dt, [])
        if j < iv.steps_per_interval - 1:
            y_sub.append(y)
    slopes.append(iv.ode(y, iv.U))
    F = cs.Function(f"{iv.name}_F", *_named(iv.inputs(), [y], ["x_next"]))
    SF = cs.Function(f"{iv.name}_SF", *_named(iv.inputs(), [cs.horzcat(cs.MX(iv.nx, 0), *y_sub), cs.horzcat(*slopes)],
                                             ["y_sub", "slopes"]))
    return F, SF


def _forward_sweep(iv: _Interval) -> _Forward:
    """Forward sensitivities, keeping every stage's input, its sensitivity and the stage Jacobian."""
    nx, nu, coef, weights, h, U = iv.nx, iv.nu, iv.coef, iv.weights, iv.h, iv.U
    Eu = cs.horzcat(cs.MX(nu, nx), cs.MX.eye(nu))  # d u / d z
    y = iv.X
    Y = cs.horzcat(cs.MX.eye(nx), cs.MX(nx, nu))  # d y / d z
    yh = cs.MX(nx, 1)  # d y / d h
    fw = _Forward(y, Y, yh, [], [], [], [], [])
    for j in range(iv.steps_per_interval):
        ks, Ks, khs, step = [], [], [], []
        for i in range(4):
            if i == 0:
                a, A, ah = y, Y, yh
            else:
                a, A = y + coef[i] * ks[-1], Y + coef[i] * Ks[-1]
                ah = yh + (coef[i] / h) * ks[-1] + coef[i] * khs[-1]
            k, J = iv.ode_jac(a, U)
            W = cs.vertcat(A, Eu)
            ks.append(k)
            Ks.append(cs.mtimes(J, W))
            khs.append(cs.mtimes(J[:, :nx], ah))
            step.append((a, W, J))
        yh = yh + sum((w / h) * k + w * kh for w, k, kh in zip(weights, ks, khs))
        y = y + sum(w * k for w, k in zip(weights, ks))
        Y = Y + sum(w * K for w, K in zip(weights, Ks))
        fw.stages.append(step)
        fw.slope.append(ks[0])
        fw.slope_jac.append(Ks[0])
        if j < iv.steps_per_interval - 1:
            fw.sub.append(y)
            fw.sub_jac.append(Y)
    k_end, fw.J_end = iv.ode_jac(y, U)
    fw.W_end = cs.vertcat(Y, Eu)
    fw.slope.append(k_end)
    fw.slope_jac.append(cs.mtimes(fw.J_end, fw.W_end))
    fw.y, fw.Y, fw.yh = y, Y, yh
    return fw


def _reverse_sweep(iv: _Interval, fw: _Forward, seeds_sub, seeds_slope) -> cs.MX:
    """The reverse sweep: the adjoint of each stage's output, and the Hessian of lam' F (+ sum_j
    lam_sub_j' y_j + sum_j lam_slope_j' f_j: a seed on the state after step j joins the adjoint there,
    a seed on the slope at step j's start joins its first stage's, the one at the end is one more
    stage)."""
    nx, nu, coef, weights, U, m = iv.nx, iv.nu, iv.coef, iv.weights, iv.U, iv.steps_per_interval
    ybar = iv.lam
    H = cs.MX(nx + nu, nx + nu)
    if seeds_slope is not None:
        ybar = ybar + cs.mtimes(fw.J_end[:, :nx].T, seeds_slope[:, m])
        H = H + cs.mtimes([fw.W_end.T, iv.ode_hess(fw.y, U, seeds_slope[:, m]), fw.W_end])
    for s in range(m - 1, -1, -1):
        step = fw.stages[s]
        kbar = [w * ybar for w in weights]
        if seeds_slope is not None:
            kbar[0] = kbar[0] + seeds_slope[:, s]
        y_adj = ybar
        for i in (3, 2, 1, 0):
            a, W, J = step[i]
            abar = cs.mtimes(J[:, :nx].T, kbar[i])
            y_adj = y_adj + abar
            if i > 0:
                kbar[i - 1] = kbar[i - 1] + coef[i] * abar
            H = H + cs.mtimes([W.T, iv.ode_hess(a, U, kbar[i]), W])
        if seeds_sub is not None and s > 0:
            y_adj = y_adj + seeds_sub[:, s - 1]
        ybar = y_adj
    return H


def _external_derivatives(iv: _Interval, Fn: str, fw: _Forward, H: cs.MX) -> tuple:
    """jac_<F>, adj1_<F>, jac_adj1_<F>: F's derivatives under casadi.external's names (baked model)."""
    nx, nu, X, U, h, lam, Y, yh = iv.nx, iv.nu, iv.X, iv.U, iv.h, iv.lam, fw.Y, fw.yh
    out = cs.MX.sym("out_x_next", nx)
    oa, ou, oh = cs.MX.sym("out_adj_x", nx), cs.MX.sym("out_adj_u", nu), cs.MX.sym("out_adj_h")
    Yx, Yu = Y[:, :nx], Y[:, nx:]
    jac = cs.Function(f"jac_{Fn}", [X, U, h, out], [Yx, Yu, yh], ["x", "u", "h", "out_x_next"],
                      ["jac_x_next_x", "jac_x_next_u", "jac_x_next_h"])
    adj = cs.Function(f"adj1_{Fn}", [X, U, h, out, lam], [Yx.T @ lam, Yu.T @ lam, yh.T @ lam],
                      ["x", "u", "h", "out_x_next", "adj_x_next"], ["adj_x", "adj_u", "adj_h"])
    Hs = 0.5 * (H + H.T)  # H is symmetric; this keeps its full pattern
    blocks = {"adj_x": [Hs[:nx, :nx], Hs[:nx, nx:], cs.MX(nx, 1), cs.MX(nx, nx), Yx.T],
              "adj_u": [Hs[nx:, :nx], Hs[nx:, nx:], cs.MX(nu, 1), cs.MX(nu, nx), Yu.T],
              "adj_h": [cs.MX(1, nx), cs.MX(1, nu), cs.MX(1, 1), cs.MX(1, nx), yh.T]}
    wrt = ["x", "u", "h", "out_x_next", "adj_x_next"]
    jadj = cs.Function(f"jac_adj1_{Fn}", [X, U, h, out, lam, oa, ou, oh],
                       [b for o in blocks for b in blocks[o]],
                       ["x", "u", "h", "out_x_next", "adj_x_next", "out_adj_x", "out_adj_u", "out_adj_h"],
                       [f"jac_{o}_{i}" for o in blocks for i in wrt])
    return jac, adj, jadj


@dataclass(frozen=True)
class NodeFunctions:
    """Constraints at a node, c(x), with their Jacobian and the Hessian of mu' c."""

    C: cs.Function  # (x) -> c
    JC: cs.Function  # (x) -> c, jac
    HC: cs.Function  # (x, mu) -> hess (upper triangle)
    size: int

    def all(self) -> list[cs.Function]:
        return [self.C, self.JC, self.HC]


def node_functions(exprs: list[cs.SX], x: cs.SX, name: str) -> NodeFunctions:
    c = cs.vertcat(*exprs)
    mu = cs.SX.sym("mu", c.numel())
    C = cs.Function(f"{name}_C", [x], [c], ["x"], ["c"])
    JC = cs.Function(f"{name}_JC", [x], [c, cs.jacobian(c, x)], ["x"], ["c", "jac"])
    HC = cs.Function(f"{name}_HC", [x, mu], [cs.triu(cs.hessian(cs.dot(mu, c), x)[0])], ["x", "mu"], ["hess"])
    return NodeFunctions(C, JC, HC, c.numel())
