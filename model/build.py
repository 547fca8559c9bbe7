"""Build the symbolic model: CasADi Functions with named inputs and outputs.

:func:`build_model` returns a :class:`Model` whose Functions all take the state ``x`` (and the
controls ``u``) and, in the ``ParamMode.VECTOR`` build, the parameter vector ``p`` last. In the
``ParamMode.BAKED`` build the numbers of one spacecraft are constants in the expression graph.

Functions (names are also the generated C names, ``<name>_<quantity>``):

=================  =====================  ===============================================
name               inputs                 outputs
=================  =====================  ===============================================
mass_properties    x [, p]                m_sc, c_B, cPrime_B, ISCPntB_B, ISCPntBPrime_B
mass_matrix        x [, p]                M (nq x nq, symmetric positive definite)
rhs                x, u [, p]             f (nq)
accel              x, u [, p]             a = M^-1 f, by a block LDL^T (devices, then the hub)
accel_backsub      x, u [, p]             a by the seed's back-substitution (6x6 solve)
backsub_matrices   x, u [, p]             A, B, C, D, v_trans, v_rot: [A B; C D][rDDot; omegaDot]
                                          = [v_trans; v_rot] (seed eqs. 39-62)
xdot               x, u [, p]             xdot (state derivative, MRP kinematics)
energy             x [, p]                totOrbEnergy, totRotEnergy, totOrbAngMomPntN_N,
                                          totRotAngMomPntC_N
condition          x, u [, p]             u_applied (Basilisk's command conditioning)
rk4_step           x, u, dt [, p]         x_next (u conditioned once, held; MRP switch)
mrp_switch         sigma_BN [, p]         sigma_BN_shadow = -sigma_BN / |sigma_BN|^2, the other MRP
                                          set of the same attitude (rk4_step takes it when
                                          |sigma_BN| > 1 after the step; the FMU at its event)
gimbal_frame       x [, p]                gsHat_B, gtHat_B, ggHat_B (3 x N: column i is device
                                          i's axis in B), manipulability det(A A^T), A = gtHat_B
=================  =====================  ===============================================
"""

from __future__ import annotations

import enum
import functools
import hashlib
from dataclasses import dataclass, field

import casadi as cs
import numpy as np

from . import backsub, eom, per_body
from .bodies import gimbal_array
from .conditioning import condition
from .energy import ENERGY_NAMES, energy_momentum, energy_scales
from .faults import Mutate, hook
from .layout import Layout
from .linalg import mrp_shadow
from .params import ParamMode, Shape, Spacecraft, n_params, pack
from .pview import ParamView

GIMBAL_NAMES = ("gsHat_B", "gtHat_B", "ggHat_B", "manipulability")
"""The outputs of the model's ``gimbal_frame`` Function, in order."""
FUNCTION_NAMES = ("mass_properties", "mass_matrix", "rhs", "accel", "accel_backsub", "backsub_matrices", "xdot",
                  "energy", "condition", "rk4_step", "mrp_switch", "gimbal_frame")


class ModelForm(enum.Enum):
    """Which of the two forms of the same equations a build writes (both: the seed's eqs. 25-37)."""

    SEED = "seed"  # production (model/eom.py): M entry by entry, f in the seed's lumped form
    PER_BODY = "per_body"  # the per-body Newton-Euler residual (model/per_body.py), every term named


@dataclass(frozen=True)
class ModelOptions:
    """Choices that change the equations (used by verification's deliberately wrong models too)."""

    gimbal_gravity_of_wheel: bool = False
    """Whether gravity's torque on the wheel's offset mass enters the gimbal equation. The reference
    (docs/scenarios.md, [gravity]) torques the gimbal only through the gimbal's own mass (lever rGcG)."""
    form: ModelForm = ModelForm.SEED
    """Which form of the equations is built: the seed's (production) or the per-body Newton-Euler form,
    whose every term is named for ``mutate`` (verification; the same equations to round-off,
    tests/test_model_forms.py)."""
    mutate: Mutate | None = None
    """Test-only fault hook: a callable (name, expr) -> expr applied to the named terms (the names and
    where they are reached: :mod:`vscmg.model.faults`); it must return unknown names' terms unchanged.
    It only changes terms, never the form: None in every real build."""


@dataclass
class Model:
    """The symbolic model of one spacecraft shape."""

    shape: Shape
    param_mode: ParamMode
    functions: dict[str, cs.Function]
    p: np.ndarray  # the spacecraft's parameter vector (also kept for the baked build)
    options: ModelOptions = field(default_factory=ModelOptions)
    library: str | None = None
    """The shared library the Functions run from (``vscmg.codegen.load_library``); None: symbolic."""
    runner: str | None = None
    """The C symbol of the library's generated loop of RK4 steps (``<name>_rk4_run``, named by codegen;
    called through :class:`vscmg.codegen.runner.Runner`); None: symbolic."""

    @property
    def layout(self) -> Layout:
        return Layout(self.shape)

    def __getitem__(self, name: str) -> cs.Function:
        return self.functions[name]

    def extra_args(self) -> list:
        """Trailing arguments for calling a Function numerically (the parameter vector, if any)."""
        return [self.p] if self.param_mode is ParamMode.VECTOR else []

    def call(self, name: str, *args):
        """Evaluate Function ``name`` numerically on (x [, u] [, dt]), supplying ``p`` if needed."""
        out = self.functions[name](*args, *self.extra_args())
        return out

    @functools.cached_property
    def hash(self) -> str:
        """Digest of the model: its shape, build mode, numbers (baked) and every Function's text.
        Serialising every Function takes ~80 ms on the fully coupled gravity model, so it is computed
        once per Model (``dataclasses.replace`` makes a new Model, which digests its own Functions)."""
        h = hashlib.sha256()
        h.update(self.shape.key.encode())
        h.update(self.param_mode.value.encode())
        if self.param_mode is ParamMode.BAKED:
            h.update(np.asarray(self.p, dtype=float).tobytes())
        for name in sorted(self.functions):
            h.update(name.encode())
            h.update(self.functions[name].serialize().encode())
        return h.hexdigest()[:16]


def symbolic_expressions(shape: Shape, x: cs.SX, u: cs.SX, p: cs.SX,
                         options: ModelOptions = ModelOptions()) -> dict[str, cs.SX]:
    """Every quantity of the model as SX expressions of (x, u, p)."""
    lay = Layout(shape)
    pv = ParamView(shape, p)
    s = eom.unpack(lay, x)
    bl = eom.bodies(pv, shape, s)
    mp = eom.mass_properties(bl)
    if options.form is ModelForm.SEED:
        M, f = eom.mass_matrix_and_rhs(pv, shape, s, u, options.gimbal_gravity_of_wheel)
    else:
        M, f = per_body.mass_matrix_and_rhs(pv, shape, s, u, options.gimbal_gravity_of_wheel, options.mutate)
    M, f = hook(options.mutate, "M", M), hook(options.mutate, "f", f)
    a = eom.solve_accelerations(M, f, lay)
    a_bs, bs = backsub.back_substitution_system(M, f, lay, options.mutate)

    def xdot_of(acc):
        return eom.kinematics(lay, s, **eom.accelerations(lay, acc))

    em = energy_momentum(bl, s.r_BN_N, s.v_BN_N, s.sigma_BN, s.omega_BN_B, mp, pv.mu)
    return {"mp": mp, "M": M, "f": f, "a": a, "a_bs": a_bs, "backsub": bs, "xdot": xdot_of(a), "em": em,
            "u_applied": condition(pv, shape, s, u), "gimbal": gimbal_array(pv, shape, x[lay.gamma])}


def rk4_sum(xdot: cs.Function, x, u_applied, dt, pin: list):
    """dt/6 (k1 + 2 k2 + 2 k3 + k4) of the classical RK4 step, commands held (SX or MX arguments)."""
    k1 = xdot(x, u_applied, *pin)
    k2 = xdot(x + dt / 2 * k1, u_applied, *pin)
    k3 = xdot(x + dt / 2 * k2, u_applied, *pin)
    k4 = xdot(x + dt * k3, u_applied, *pin)
    return dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def rk4_increment(xdot: cs.Function, condition: cs.Function, lay: Layout, x, u, dt, pin: list):
    """x_next - x of ``rk4_step`` without cancellation (SX or MX arguments; Functions called, not
    rebuilt): the RK4 sum itself, and for sigma_BN, when the step ends on the shadow set,
    -sigma/|sigma|^2 - x (the same numbers as rk4_step's, x_next = x + dx to within an ulp)."""
    d = rk4_sum(xdot, x, condition(x, u, *pin), dt, pin)
    sig = lay.sigma_BN
    s2, shadow = mrp_shadow(x[sig] + d[sig])
    return cs.vertcat(d[:sig.start], cs.if_else(s2 > 1, shadow - x[sig], d[sig]), d[sig.stop:])


def build_model(sc: Spacecraft, param_mode: ParamMode = ParamMode.BAKED,
                options: ModelOptions = ModelOptions()) -> Model:
    """The symbolic model of ``sc`` (numbers baked in, or a parameter vector for its shape)."""
    sc, param_mode = _check_build_args(sc, param_mode, options)
    shape = sc.shape
    lay = Layout(shape)
    x = cs.SX.sym("x", lay.nx)
    u = cs.SX.sym("u", lay.nu)
    dt = cs.SX.sym("dt")
    pval = pack(sc)
    if param_mode is ParamMode.BAKED:
        # the numbers enter as constants from the start: SX folds them as the graph is built, and the
        # model can use what it then knows (a zero product of inertia, an axisymmetric rotor)
        p = cs.SX(cs.DM(pval))
    else:
        p = cs.SX.sym("p", n_params(shape))
    ex = symbolic_expressions(shape, x, u, p, options)

    pin = [] if param_mode is ParamMode.BAKED else [p]
    xdot_fun = cs.Function("xdot_x", [x, u, *pin], [ex["xdot"]])
    xn = x + rk4_sum(xdot_fun, x, ex["u_applied"], dt, pin)
    s2, shadow = mrp_shadow(xn[lay.sigma_BN])
    xn[lay.sigma_BN] = cs.if_else(s2 > 1, shadow, xn[lay.sigma_BN])  # MRP shadow set after the step
    sigma = cs.SX.sym("sigma_BN", 3)

    mp, em = ex["mp"], ex["em"]
    specs = {
        "mass_properties": ([("x", x)], [(k, mp[k]) for k in ("m_sc", "c_B", "cPrime_B", "ISCPntB_B",
                                                             "ISCPntBPrime_B")]),
        "mass_matrix": ([("x", x)], [("M", ex["M"])]),
        "rhs": ([("x", x), ("u", u)], [("f", ex["f"])]),
        "accel": ([("x", x), ("u", u)], [("a", ex["a"])]),
        "accel_backsub": ([("x", x), ("u", u)], [("a", ex["a_bs"])]),
        "backsub_matrices": ([("x", x), ("u", u)], [(k, ex["backsub"][k]) for k in ("A", "B", "C", "D", "v_trans",
                                                                                   "v_rot")]),
        "xdot": ([("x", x), ("u", u)], [("xdot", ex["xdot"])]),
        "energy": ([("x", x)], [(k, em[k]) for k in ENERGY_NAMES]),
        "condition": ([("x", x), ("u", u)], [("u_applied", ex["u_applied"])]),
        "rk4_step": ([("x", x), ("u", u), ("dt", dt)], [("x_next", xn)]),
        "mrp_switch": ([("sigma_BN", sigma)], [("sigma_BN_shadow", mrp_shadow(sigma)[1])]),
        "gimbal_frame": ([("x", x)], list(zip(GIMBAL_NAMES, ex["gimbal"]))),
    }
    functions = {}
    for name, (ins, outs) in specs.items():
        in_syms = [s for _, s in ins]
        out_exprs = [e for _, e in outs]
        # common-subexpression elimination: the baked graph repeats constant-folded products, and both
        # builds repeat what several terms rebuild from the same state (a device's frame: its sines and
        # cosines)
        if param_mode is ParamMode.BAKED:
            fn = cs.Function(name, in_syms, out_exprs, [k for k, _ in ins], [k for k, _ in outs], {"cse": True})
        else:
            fn = cs.Function(name, in_syms + [p], out_exprs, [k for k, _ in ins] + ["p"],
                             [k for k, _ in outs], {"cse": True})
        functions[name] = fn
    return Model(shape, param_mode, functions, pval, options)


def _check_build_args(sc, param_mode, options) -> tuple[Spacecraft, ParamMode]:
    from .params import Scenario
    from .validate import member, wrong_type

    if not isinstance(sc, Spacecraft):
        hint = "give its spacecraft: build_model(scenario.spacecraft)" if isinstance(sc, Scenario) else None
        raise wrong_type("build_model", "sc", "a Spacecraft", sc, loader="load_scenario(path).spacecraft", hint=hint)
    mode = member("build_model", "param_mode", ParamMode, param_mode, "param_mode")
    if not isinstance(options, ModelOptions):
        raise wrong_type("build_model", "options", "a ModelOptions", options)
    return sc, mode


def model_initial_state(model: Model, sc: Spacecraft) -> np.ndarray:
    """x0 of ``sc`` (docs/scenarios.md, [hub]), using the model's own mass properties."""
    from .initial import initial_state

    return initial_state(sc, lambda x: model.call("mass_properties", x))


def energy_scale_function(shape: Shape) -> cs.Function:
    """(x, p) -> the four figures' drift scales (:func:`vscmg.model.energy.energy_scales`) for any
    spacecraft of ``shape`` (p: its parameter vector, :func:`vscmg.model.params.pack`). Not part of a
    Model's Functions (it is read twice per run, never generated as C)."""
    lay = Layout(shape)
    x, p = cs.SX.sym("x", lay.nx), cs.SX.sym("p", n_params(shape))
    pv = ParamView(shape, p)
    s = eom.unpack(lay, x)
    bl = eom.bodies(pv, shape, s)
    sc = energy_scales(bl, s.r_BN_N, s.v_BN_N, s.sigma_BN, s.omega_BN_B, eom.mass_properties(bl), pv.mu)
    return cs.Function("energy_scale", [x, p], [sc[k] for k in ENERGY_NAMES], ["x", "p"], list(ENERGY_NAMES))


def energy_scales_of(sc: Spacecraft, states, function: cs.Function | None = None) -> dict[str, float]:
    """Each figure's drift scale for ``sc``: the largest over ``states`` (rows of x; the simulator gives a
    run's first and last) of :func:`vscmg.model.energy.energy_scales`. ``function``: the shape's
    :func:`energy_scale_function`, when the caller keeps one (a sweep, one per shape)."""
    f = function if function is not None else energy_scale_function(sc.shape)
    p = pack(sc)
    out = dict.fromkeys(ENERGY_NAMES, 0.0)
    for x in states:
        for k, v in zip(ENERGY_NAMES, f(np.asarray(x, dtype=float), p)):
            out[k] = max(out[k], float(v))
    return out
