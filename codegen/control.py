"""The closed-loop part of the generated C: a scenario's FSW chain and one FSW period, in the same unit.

For a scenario with a ``[control]`` table, ``vscmg codegen`` adds to the model's functions

* ``<name>_fsw_chain``: (sigma_BN, omega_BN_B, gamma, gammaDot, Omega, z, dt) -> z_next, sigma_BR,
  torqueRequestBody, u, gimbalRates, wheelAccels, delta, W_s: guidance, mrpFeedback,
  vscmgVelocitySteering and vscmgGimbalRateServo with the scenario's gains and mrpFeedback's known
  torque ``knownTorquePntB_B`` baked in (:func:`vscmg.control.fsw_chain`);
* ``<name>_control_period``: (x, x_dev, z, dt_fb) -> x_next, x_dev_next, z_next, sigma_BR,
  torqueRequestBody, u, gimbalRates, wheelAccels, delta, W_s: one FSW period of fsw_dt / dt RK4 steps
  (:func:`vscmg.control.period_function`), calling the generated ``<name>_rk4_step``;

the header gets ``<NAME>_CONTROL`` (the binding of the C API's ``vscmg_api_control``, see
``c/vscmg_api_control.h``) and the control's work sizes, and the folder the hand-written
``vscmg_api_control.[ch]`` (``vscmg_api_control_step``: sample, laws, hold, RK4 steps).
Closed-loop code is generated for baked builds only (the laws' frames and gains are constants).
"""

from __future__ import annotations

import dataclasses

import casadi as cs

from vscmg.control import LOG_NAMES, chain_numbers, fsw_chain, period_function
from vscmg.model.build import Model, model_initial_state
from vscmg.model.params import ParamMode, Scenario

from .functions import C_DIR, Argument, Generated

CONTROL_API_FILES = ("vscmg_api_control.h", "vscmg_api_control.c")
CHAIN_OUTPUTS = ("z_next", "sigma_BR", "torqueRequestBody", "u", "gimbalRates", "wheelAccels", "delta", "W_s")
"""The outputs of ``<name>_fsw_chain``, in order (the C API's res[] layout)."""

DOCS = {
    "sigma_BN": ("-", "navigation sample: MRP attitude of B relative to N"),
    "omega_BN_B": ("rad/s", "navigation sample: body rate, in B"),
    "gamma": ("rad", "device sample: gimbal angles"),
    "gammaDot": ("rad/s", "device sample: gimbal rates"),
    "Omega": ("rad/s", "device sample: wheel speeds"),
    "z": ("N m s", "mrpFeedback's integral before the call"),
    "dt": ("s", "mrpFeedback's time since its previous call (0 on the first two calls)"),
    "dt_fb": ("s", "mrpFeedback's time since its previous call (0 on the first two calls)"),
    "x": ("", "state at the period's start (the navigation sample; layout: STATE)"),
    "x_dev": ("", "device sample [gamma, gammaDot, Omega] the FSW sees now"),
    "x_next": ("", "state at the period's end"),
    "x_dev_next": ("", "device sample the next period sees (the state one step before the end)"),
    "z_next": ("N m s", "mrpFeedback's integral after the call"),
    "sigma_RN": ("-", "target attitude: MRP of R relative to N (a fixed inertial target)"),
    "sigma_BR": ("-", "attitude error, MRP of B relative to R (|sigma_BR| <= 1)"),
    "torqueRequestBody": ("N m", "torque mrpFeedback asks for, on the body, in B"),
    "u": ("N m", "commanded torques [u_g, u_s] (the servo's; conditioned by the effector per step)"),
    "gimbalRates": ("rad/s", "steering: desired gimbal rates"),
    "wheelAccels": ("rad/s^2", "steering: desired wheel accelerations"),
    "delta": ("-", "steering: singularity measure det(D1 D1^T / h_bar^2)"),
    "W_s": ("-", "steering: wheel-mode weights W0_s exp(-mu delta)"),
}


def _arguments(fn: cs.Function, outputs: bool) -> tuple[Argument, ...]:
    n = fn.n_out() if outputs else fn.n_in()
    out = []
    for i in range(n):
        name = fn.name_out(i) if outputs else fn.name_in(i)
        sp = fn.sparsity_out(i) if outputs else fn.sparsity_in(i)
        units, meaning = DOCS.get(name, ("", name))
        out.append(Argument(name, sp.size1(), sp.size2(), units, meaning))
    return tuple(out)


def check_controllable(model: Model) -> None:
    if model.param_mode is not ParamMode.BAKED:
        raise ValueError("closed-loop code (a [control] table) is generated for baked builds only")


def chain_for_c(model: Model, scenario: Scenario, name: str, target_input: bool = False,
                suffix: str = "fsw_chain") -> tuple[cs.Function, cs.Function]:
    """(<name>_<suffix>, the symbolic chain it must equal); ``target_input``: sigma_RN is its last input
    (:func:`vscmg.control.fsw_chain`)."""
    sc, ctrl = scenario.spacecraft, scenario.control
    numbers = chain_numbers(model, sc, ctrl, model_initial_state(model, sc))
    chain = fsw_chain(sc, ctrl, numbers, target_input)
    ins = chain.sx_in()
    outs = dict(zip(chain.name_out(), chain.call(ins)))
    c = cs.Function(f"{name}_{suffix}", ins, [cs.densify(outs[k]) for k in CHAIN_OUTPUTS], chain.name_in(),
                    list(CHAIN_OUTPUTS))
    return c, chain


TARGET_CHAIN = "fsw_chain_target"
"""Quantity of the chain with the target attitude as an input (generated for the FMU only)."""


def target_chain_generated(model: Model, scenario: Scenario, name: str) -> Generated:
    """``<name>_fsw_chain_target``: the chain of :func:`chain_for_c` with sigma_RN its last input."""
    check_controllable(model)
    c, chain = chain_for_c(model, scenario, name, True, TARGET_CHAIN)
    return Generated(TARGET_CHAIN, c, chain, _arguments(c, False), _arguments(c, True),
                     "the FSW chain with the scenario's gains and the target attitude sigma_RN as an input",
                     int(c.n_instructions()))


def control_generated(model: Model, scenario: Scenario, name: str, gen: list[Generated]) -> list[Generated]:
    """The closed-loop functions to add to ``gen`` (the model's generated functions)."""
    check_controllable(model)
    ctrl, dt = scenario.control, scenario.integrator.dt
    chain_c, chain = chain_for_c(model, scenario, name)
    step_functions = [g.function for g in gen if g.quantity == "rk4_step"]
    if not step_functions:
        raise ValueError("the closed loop ([control]) needs rk4_step among the generated functions")
    step_c = step_functions[0]
    keep = [LOG_NAMES.index(k) for k in CHAIN_OUTPUTS[1:]]

    def period_of(step: cs.Function, chain_fn: cs.Function, fname: str) -> cs.Function:
        m = dataclasses.replace(model, functions={**model.functions, "rk4_step": step})
        f = period_function(m, _log_chain(chain_fn), ctrl, dt, ctrl.steps_per_fsw, fname)
        ins = [cs.MX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
        outs = f(*ins)
        sel = list(outs[:3]) + [outs[3 + j] for j in keep]
        return cs.Function(fname, ins, sel, f.name_in(), ["x_next", "x_dev_next", *CHAIN_OUTPUTS])

    period_c = period_of(step_c, chain_c, f"{name}_control_period")
    period_ref = period_of(model["rk4_step"], chain, "control_period")
    n_chain = chain_c.n_instructions()
    return [
        Generated("fsw_chain", chain_c, chain, _arguments(chain_c, False), _arguments(chain_c, True),
                  "the FSW chain with the scenario's gains: guidance, mrpFeedback, vscmgVelocitySteering, "
                  "vscmgGimbalRateServo (docs/control.md)", int(n_chain)),
        Generated("control_period", period_c, period_ref, _arguments(period_c, False), _arguments(period_c, True),
                  f"one FSW period: the chain, then its command held over {ctrl.steps_per_fsw} RK4 steps of "
                  f"{dt:g} s", int(n_chain + ctrl.steps_per_fsw * next(
                      g.instructions for g in gen if g.quantity == "rk4_step")), (chain_c.name(), step_c.name())),
    ]


def _log_chain(chain_fn: cs.Function) -> cs.Function:
    """``chain_fn`` with the outputs period_function expects (z_next then LOG_NAMES): the C chain has
    CHAIN_OUTPUTS; the samples it does not output are its inputs."""
    if list(chain_fn.name_out()) == ["z_next", *LOG_NAMES]:
        return chain_fn
    ins = [cs.MX.sym(chain_fn.name_in(i), chain_fn.sparsity_in(i)) for i in range(chain_fn.n_in())]
    got = dict(zip(chain_fn.name_out(), chain_fn(*ins)))
    got.update({"sampled_gamma": ins[2], "sampled_gammaDot": ins[3], "sampled_Omega": ins[4]})
    return cs.Function(chain_fn.name() + "_log", ins, [got["z_next"], *[got[k] for k in LOG_NAMES]],
                       chain_fn.name_in(), ["z_next", *LOG_NAMES])


def control_constants(model: Model, scenario: Scenario, name: str, work: dict, c_number) -> str:
    """The header's control section: sizes, the binding of the C API, the control's work sizes."""
    ctrl = scenario.control
    NAME = name.upper()
    n = model.layout.n
    w = work[f"{name}_fsw_chain"]
    from vscmg.model.control_table import Sampling, Schedule

    clock = ctrl.fsw_period
    mem = 3 * n + 3 + 3 + 3 + 3 + 2 * n + n + n + 1 + n
    L = ["", f"/* ---- {name}: the closed loop of {scenario.source} (vscmg_api_control.h) ---- */",
         f"#define {NAME}_CONTROL_STEPS_PER_FSW {ctrl.steps_per_fsw}",
         f"#define {NAME}_CONTROL_FSW_DT {c_number(ctrl.fsw_dt)}",
         f"#define {NAME}_CONTROL_FSW_FIRST {1 if ctrl.schedule is Schedule.FSW_FIRST else 0}"
         "  /* 1: schedule fsw_first */",
         f"#define {NAME}_CONTROL_SYNCHRONOUS {1 if ctrl.sampling is Sampling.SYNCHRONOUS else 0}"
         "  /* 1: sampling synchronous */",
         f"#define {NAME}_CONTROL_MEM {mem}  /* reals of a vscmg_api_controller's memory */",
         "/* work arrays of vscmg_api_control_step's call of the chain, at least 1 */"]
    L += [f"#define {NAME}_CONTROL_WORK_{k[3:].upper()} {max(1, v)}" for k, v in w.items()]
    L += [f"#define {NAME}_CONTROL {{ \\",
          f"    .name = \"{name}\", .fsw_chain = {name}_fsw_chain, .n_devices = {n}, \\",
          f"    .steps_per_fsw = {NAME}_CONTROL_STEPS_PER_FSW, .fsw_first = {NAME}_CONTROL_FSW_FIRST, \\",
          f"    .synchronous = {NAME}_CONTROL_SYNCHRONOUS, .dt = {c_number(scenario.integrator.dt)}, \\",
          f"    .fsw_dt_clock = {c_number(clock)}, .mem = {NAME}_CONTROL_MEM, \\",
          f"    .sz_arg = {NAME}_CONTROL_WORK_ARG, .sz_res = {NAME}_CONTROL_WORK_RES, "
          f".sz_iw = {NAME}_CONTROL_WORK_IW, .sz_w = {NAME}_CONTROL_WORK_W }}"]
    return "\n".join(L) + "\n"


def add_control_files(files: dict, model: Model, scenario: Scenario, opts, work: dict, manifest: dict,
                      c_number) -> None:
    """The control's header section (before the header's closing #endif), the hand-written
    vscmg_api_control.[ch] and the manifest's ``control`` entry, added to ``files`` and ``manifest``."""
    h = files[f"{opts.name}.h"]
    end = h.rstrip().rfind("\n#endif")
    files[f"{opts.name}.h"] = h[:end] + "\n" + control_constants(model, scenario, opts.name, work, c_number) + h[end:]
    for f in CONTROL_API_FILES:
        files[f] = (C_DIR / f).read_text()
    ctrl = scenario.control
    manifest["control"] = {"steps_per_fsw": ctrl.steps_per_fsw, "fsw_dt": ctrl.fsw_dt,
                           "schedule": ctrl.schedule.value, "sampling": ctrl.sampling.value,
                           "h_bar": ctrl.h_bar.value, "knownTorquePntB_B": list(ctrl.knownTorquePntB_B),
                           "work": work[f"{opts.name}_fsw_chain"]}
