"""Which Functions go into the generated C, under which names, and what each argument means.

Pure functions of a :class:`~vscmg.model.build.Model`: nothing here writes files or compiles.

Every Function of the model is generated (``<name>_<quantity>``, e.g. ``vscmg_rk4_step``), plus

* ``<name>_rk4_increment``: (x, u, dt [, p]) -> dx = x_next - x of the model's ``rk4_step``, formed
  as the RK4 increment itself (``vscmg.model.build.rk4_increment``: no cancellation against x), so
  that the C API can add it to the state with compensated summation: a float build then keeps a
  7e6 m position to its last bit instead of losing up to half a float spacing (0.25 m) per step.
  Inline up to :data:`INLINE_STEP_MAX` SX instructions, above that calling ``<name>_xdot`` four times;
* the Jacobians of the state derivative, ``<name>_xdot_jac``: (x, u [, p]) -> (dxdot_dx, dxdot_du),
  built from the model's own ``xdot`` Function. For the C user every output is dense and column-major
(CasADi's symbolic ``M`` is sparse; the generated code writes all nq x nq entries, zeros included).
The generated code performs the symbolic Function's operations, so compiled results equal it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import casadi as cs

from vscmg.model.build import Model, rk4_increment
from vscmg.model.layout import STATE_GROUPS, Layout
from vscmg.model.params import PARAM_UNITS, ParamMode, param_names

JACOBIAN = "xdot_jac"
"""Quantity name of the generated Jacobians of xdot (outputs ``dxdot_dx``, ``dxdot_du``)."""
INCREMENT = "rk4_increment"
"""Quantity name of the generated RK4 increment dx = x_next - x (what the C API integrates)."""

C_DIR = Path(__file__).resolve().parent / "c"
"""The hand-written C beside the generated: the API (``vscmg_api*.[ch]``), the example (``example/``),
the measuring harness."""

C_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,39}\Z")


@dataclass(frozen=True)
class Argument:
    """One input or output of a generated function, as documented in the header and manifest."""

    name: str
    rows: int
    cols: int
    units: str
    meaning: str

    @property
    def size(self) -> int:
        return self.rows * self.cols

    def shape_text(self) -> str:
        return f"[{self.rows}]" if self.cols == 1 else f"[{self.rows}x{self.cols}]"


@dataclass(frozen=True)
class Generated:
    """One function of the generated code."""

    quantity: str  # the model's name, e.g. "rk4_step" (the key in Model.functions)
    function: cs.Function  # named <name>_<quantity>, dense outputs: what is generated
    reference: cs.Function  # the symbolic Function it must equal (the model's, or the Jacobian's)
    inputs: tuple[Argument, ...]
    outputs: tuple[Argument, ...]
    summary: str
    instructions: int  # scalar operations of one call (SX instructions)
    calls: tuple[str, ...] = ()  # the generated functions it calls (the rest of its code is inline)

    @property
    def c_name(self) -> str:
        return self.function.name()


# What each named argument is: (units, meaning). Matrices of mixed units say so.
ARGUMENT_DOCS = {
    "x": ("", "state (layout: STATE)"),
    "u": ("N m", "commanded torques [u_g (gimbal, per device), u_s (wheel, per device)]"),
    "dt": ("s", "step size"),
    "p": ("", "parameter vector (layout: PARAMETERS)"),
    "m_sc": ("kg", "total mass of the spacecraft"),
    "c_B": ("m", "centre of mass C relative to B, in B"),
    "cPrime_B": ("m/s", "body-frame derivative of c_B"),
    "ISCPntB_B": ("kg m^2", "inertia of the spacecraft about B, in B"),
    "ISCPntBPrime_B": ("kg m^2/s", "body-frame derivative of ISCPntB_B"),
    "M": ("kg | kg m | kg m^2 (by block)", "mass matrix, symmetric positive definite, rows and columns "
          "in the order of the accelerations a"),
    "f": ("N | N m", "generalised forces: M a = f, rows in the order of a"),
    "a": ("m/s^2 | rad/s^2", "generalised accelerations [rDDot_BN_B (in B), omegaDot_BN_B, "
          "gammaDDot (per device), OmegaDot (per device)]"),
    "A": ("kg", "back-substitution system [A B; C D][rDDot_BN_B; omegaDot_BN_B] = [v_trans; v_rot]"),
    "B": ("kg m", "back-substitution system, block B"),
    "C": ("kg m", "back-substitution system, block C"),
    "D": ("kg m^2", "back-substitution system, block D"),
    "v_trans": ("N", "back-substitution system, translational right-hand side"),
    "v_rot": ("N m", "back-substitution system, rotational right-hand side"),
    "xdot": ("units of x per s", "time derivative of the state (layout: STATE)"),
    "totOrbEnergy": ("J", "orbital energy 1/2 m |v_CN|^2 - mu m / |r_CN|"),
    "totRotEnergy": ("J", "rotational energy of hub, gimbals and wheels about C"),
    "totOrbAngMomPntN_N": ("kg m^2/s", "orbital angular momentum about N, in N"),
    "totRotAngMomPntC_N": ("kg m^2/s", "rotational angular momentum about C, in N"),
    "u_applied": ("N m", "torques after Basilisk's command conditioning (saturation, deadband, "
                  "speed cut-off, friction), same order as u"),
    "x_next": ("", "state after one RK4 step (layout: STATE; commands conditioned once at the start "
               "and held; MRP switched to its shadow set when |sigma| > 1 after the step)"),
    "dx": ("", "x_next - x of rk4_step (layout: STATE)"),
    "sigma_BN": ("-", "MRP attitude of B relative to N"),
    "sigma_BN_shadow": ("-", "the shadow set -sigma_BN / |sigma_BN|^2: the same attitude, the other MRP set"),
    "gsHat_B": ("-", "spin axes of the devices at the state's gimbal angles, in B (column i: device i)"),
    "gtHat_B": ("-", "transverse axes (the directions of the gimbal-rate torques), in B (column i: device i)"),
    "ggHat_B": ("-", "gimbal axes, in B (column i: device i)"),
    "manipulability": ("-", "gimbal-array manipulability det(A A^T), A = gtHat_B (0 at a singular array)"),
    "dxdot_dx": ("", "d xdot[i] / d x[j] at index i + nx*j"),
    "dxdot_du": ("", "d xdot[i] / d u[j] at index i + nx*j"),
}

SUMMARIES = {
    "mass_properties": "mass, centre of mass and inertia of the whole spacecraft and their rates",
    "mass_matrix": "the mass matrix M of the equations of motion M a = f",
    "rhs": "the right-hand side f of M a = f",
    "accel": "generalised accelerations a = M^-1 f by a block LDL^T (devices first: no fill; one reciprocal per pivot)",
    "accel_backsub": "generalised accelerations by the seed's back-substitution (a 6x6 hub solve)",
    "backsub_matrices": "the seed's back-substitution system for the hub accelerations",
    "xdot": "state derivative",
    "energy": "energy and angular momentum figures (Basilisk's names)",
    "condition": "Basilisk's actuator command conditioning",
    "rk4_step": "one classical RK4 step of dt seconds, commands held",
    "mrp_switch": "the MRP switch: sigma_BN's shadow set (what rk4_step takes when |sigma_BN| > 1 after the step)",
    "gimbal_frame": "the gimbal frames of the devices and the array's manipulability",
    INCREMENT: "rk4_step(x, u, dt) - x, computed without cancellation (what vscmg_api_step adds to x)",
    JACOBIAN: "Jacobians of the state derivative with respect to state and controls",
}

STATE_MEANING = {
    "r_BN_N": "position of the hub point B relative to N, in N",
    "v_BN_N": "inertial velocity of B, in N",
    "sigma_BN": "MRP attitude of B relative to N",
    "omega_BN_B": "body rate of B relative to N, in B",
    "gamma": "gimbal angle, per device",
    "gammaDot": "gimbal rate, per device",
    "Omega": "wheel speed relative to the gimbal, per device",
    "theta": "wheel angle, per jitter-mode device (file order)",
}


C_KEYWORDS = frozenset((
    "auto break case char const continue default do double else enum extern float for goto if inline int long "
    "register restrict return short signed sizeof static struct switch typedef union unsigned void volatile "
    "while _Bool _Complex _Imaginary").split())
"""C99's keywords: a name is also a macro value and a file stem of the example's build."""
RESERVED_NAMES = {"main": "the example program's own file (main.c, main.o)",
                  "example": "the example program's own file",
                  "control_main": "the closed-loop example's own file (control_main.c, control_main.o)",
                  "control_example": "the closed-loop example's own file",
                  "mpc_main": "the MPC example's own file (mpc_main.c, mpc_main.o)",
                  "mpc_example": "the MPC example's own file",
                  "vscmg_example_util": "the examples' shared header (vscmg_example_util.h)"}
"""Names that collide with the example build's files."""
STANDARD_HEADERS = frozenset((
    "assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal stdalign stdarg "
    "stdatomic stdbool stddef stdint stdio stdlib stdnoreturn string tgmath threads time uchar wchar wctype "
    "stdbit stdckdint").split())
"""The standard headers of C99, C11 and C23 (without .h): the example builds put the output folder on
the include path (-I), so a generated NAME.h of one of these names would replace the system's
(``#include <math.h>`` would find the model's header). Compared without case (case-insensitive file
systems)."""


def check_name(name: str) -> None:
    """A generated name must be a C identifier (it prefixes every symbol and file) that CasADi takes as
    the prefix of its Functions' names (a letter first, no double underscore, no trailing underscore,
    not one of its reserved words such as ``jac``), not a C keyword, not in the API's own namespace
    (``vscmg_api*``: its files and symbols), not a file of the example build (``main``) and not a C
    standard header's name (``math``: its NAME.h would shadow <math.h>)."""
    if not C_NAME.match(name):
        raise ValueError(f"name {name!r} is not a C identifier of at most 40 characters")
    if name.lower().startswith("vscmg_api") or name.lower().startswith("vscmg_harness"):
        raise ValueError(f"name {name!r} is reserved for the C API (vscmg_api.[ch], vscmg_harness.c)")
    if name.lower() in STANDARD_HEADERS:
        raise ValueError(f"name {name!r} would write {name}.h, which shadows the C standard header "
                         f"<{name.lower()}.h> on the example's include path")
    if name in C_KEYWORDS:
        raise ValueError(f"name {name!r} is a C keyword")
    reserved = next((k for k in RESERVED_NAMES if k == name.lower()), None)
    if reserved is not None:
        raise ValueError(f"name {name!r} collides with {RESERVED_NAMES[reserved]}")
    for candidate in (name, f"{name}_{INCREMENT}"):
        if not cs.Function.check_name(candidate):
            raise ValueError(f"name {name!r} is not a valid CasADi Function name prefix ({candidate!r}: a letter "
                             "first, then letters, digits and single underscores, not ending in one, not a "
                             "reserved word)")


def param_unit(entry: str) -> str:
    """Units of one parameter-vector entry named as in ``param_names`` (e.g. ``vscmg[0].rGB_B[1]``)."""
    field = entry.split(".")[-1].split("[")[0]
    unit = PARAM_UNITS.get(field, "")
    return f"{unit} (row-major)" if field == "IHubPntBc_B" else unit  # the one matrix: 9 entries


def state_groups(lay: Layout) -> list[tuple[str, slice]]:
    """(name, slice of x) for each named group of the state, in order; empty groups left out."""
    groups = [(k, getattr(lay, k)) for k in STATE_GROUPS]
    return [(k, s) for k, s in groups if s.stop > s.start]


def xdot_jacobian(model: Model) -> cs.Function:
    """(x, u [, p]) -> (dxdot_dx, dxdot_du) of the model's ``xdot`` (symbolic, sparse outputs)."""
    return _derived(model)[JACOBIAN].function(JACOBIAN)


@dataclass(frozen=True)
class _Expressions:
    ins: list
    outs: list
    in_names: list
    out_names: list

    def function(self, name: str, dense: bool = False) -> cs.Function:
        outs = [cs.densify(o) for o in self.outs] if dense else self.outs
        return cs.Function(name, self.ins, outs, self.in_names, self.out_names)


def _derived(model: Model) -> dict[str, _Expressions]:
    """The functions built here from the model's ones, as SX expressions: the increment
    (:func:`vscmg.model.build.rk4_increment`, the reference of the generated one) and the Jacobians of
    xdot."""
    xd = model["xdot"]
    ins = xd.sx_in()
    xdot = xd.call(ins)[0]
    step = model["rk4_step"]
    sins = step.sx_in()
    dx = rk4_increment(xd, model["condition"], model.layout, sins[0], sins[1], sins[2], sins[3:])
    return {
        INCREMENT: _Expressions(sins, [dx], step.name_in(), ["dx"]),
        JACOBIAN: _Expressions(ins, [cs.jacobian(xdot, ins[0]), cs.jacobian(xdot, ins[1])], xd.name_in(),
                               ["dxdot_dx", "dxdot_du"]),
    }


INLINE_STEP_MAX = 8000
"""Largest RK4 increment (SX instructions) generated inline; a larger one calls ``xdot``."""


def _increment_calling(model: Model, c_name: str, xdot: cs.Function, condition: cs.Function) -> cs.Function:
    """The RK4 increment as an MX Function that calls the generated ``xdot`` (and ``condition``) C
    functions: the C holds the state derivative's code once and runs it four times, with the same
    operations in the same order as inline. Inline, the four evaluations are four copies of it: for a
    4-device fully coupled step 135 KB of machine code, more than the instruction caches hold, against
    one 36 KB copy that stays hot: called, the step takes 2.2 us instead of 3.1 (gcc 12 -O2
    -march=native, here). For small models the copies fit and inline is about 10% faster (0.74 against
    0.81 us for jitter_simple, whose increment is 3295 SX instructions); the crossover lies between the
    2-device fully coupled scenario (7078 instructions, inline faster) and the 3-device fully coupled
    gravity scenario (10506, calling faster by a third): :data:`INLINE_STEP_MAX`. (Instruction counts
    are ``n_instructions()`` of the increment with CasADi 3.8; the times were measured once, here.)"""
    step = model["rk4_step"]
    ins = [cs.MX.sym(step.name_in(i), step.sparsity_in(i)) for i in range(step.n_in())]
    dx = rk4_increment(xdot, condition, model.layout, ins[0], ins[1], ins[2], ins[3:])
    return cs.Function(c_name, ins, [dx], step.name_in(), ["dx"])


def _argument(name: str, sp: cs.Sparsity) -> Argument:
    units, meaning = ARGUMENT_DOCS.get(name, ("", "see the model's documentation (vscmg.model.build)"))
    return Argument(name, sp.size1(), sp.size2(), units, meaning)


def _for_c(fn: cs.Function, c_name: str) -> cs.Function:
    """A model Function named ``c_name``, its outputs dense. (Calling an SX Function on its own inputs
    rebuilds the same operations. CasADi's ``cse`` option is not used: it changes some results in the
    last bits, and GCC merges common subexpressions anyway.)"""
    ins = fn.sx_in()
    return _Expressions(ins, fn.call(ins), fn.name_in(), fn.name_out()).function(c_name, dense=True)


API_NEEDS = (INCREMENT, "energy")
"""What the C API calls: always generated."""


def generated_functions(model: Model, name: str, jacobians: bool = True,
                        only: tuple[str, ...] | None = None) -> list[Generated]:
    """The functions of the generated code: the model's, in its order, then the increment and the Jacobians.

    ``only``: generate just these quantities (and what the C API needs, :data:`API_NEEDS`): smaller
    code for an embedded target.

    ``rk4_step`` is generated as x + ``rk4_increment`` (one call of the increment's code, which the
    C holds once): the same operations outside sigma_BN, and sigma_BN = x + (sigma_next - x), within
    an ulp of the symbolic step's. This halves the RK4 code and its compile time.
    """
    check_name(name)
    derived = _derived(model)
    for_c = {q: _for_c(ref, f"{name}_{q}") for q, ref in model.functions.items() if q != "rk4_step"}
    increment_ref = derived[INCREMENT].function(INCREMENT)
    n_increment = increment_ref.n_instructions()  # scalar operations (an MX Function counts its calls)
    if n_increment <= INLINE_STEP_MAX:
        increment, calls = derived[INCREMENT].function(f"{name}_{INCREMENT}", dense=True), ()
    else:
        increment = _increment_calling(model, f"{name}_{INCREMENT}", for_c["xdot"], for_c["condition"])
        calls = (for_c["condition"].name(), for_c["xdot"].name())
    built = []
    for q, ref in model.functions.items():
        if q == "rk4_step":
            built.append((q, ref, _sum_with_state(increment, f"{name}_{q}", ref), n_increment + model.layout.nx))
        else:
            built.append((q, ref, for_c[q], for_c[q].n_instructions()))
    built.append((INCREMENT, increment_ref, increment, n_increment))
    if jacobians:
        jac = derived[JACOBIAN].function(f"{name}_{JACOBIAN}", dense=True)
        built.append((JACOBIAN, derived[JACOBIAN].function(JACOBIAN), jac, jac.n_instructions()))
    calls_of = {INCREMENT: calls, "rk4_step": (increment.name(),)}
    if only is not None:
        unknown = set(only) - {q for q, *_ in built}
        if unknown:
            raise ValueError(f"no function {', '.join(sorted(unknown))} (there are: "
                             f"{', '.join(q for q, *_ in built)})")
        built = [b for b in built if b[0] in set(only) | set(API_NEEDS)]
    out = []
    for quantity, ref, fn, n_instr in built:
        ins = tuple(_argument(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in()))
        outs = tuple(_argument(fn.name_out(i), fn.sparsity_out(i)) for i in range(fn.n_out()))
        out.append(Generated(quantity, fn, ref, ins, outs, SUMMARIES.get(quantity, quantity), int(n_instr),
                             calls_of.get(quantity, ())))
    return out


def _sum_with_state(increment: cs.Function, c_name: str, ref: cs.Function) -> cs.Function:
    """(x, ...) -> x + increment(x, ...), with ``ref``'s input and output names (an MX Function)."""
    ins = [cs.MX.sym(increment.name_in(i), increment.sparsity_in(i)) for i in range(increment.n_in())]
    return cs.Function(c_name, ins, [ins[0] + increment(*ins)], ref.name_in(), ref.name_out())


def param_table(model: Model) -> list[tuple[str, str]]:
    """(entry name, units) of the parameter vector of a VECTOR build; empty for a baked build."""
    if model.param_mode is not ParamMode.VECTOR:
        return []
    return [(n, param_unit(n)) for n in param_names(model.shape)]
