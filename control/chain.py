"""The whole FSW chain of one period, and one closed-loop FSW period on the model (docs/control.md).

:func:`fsw_chain` composes the four laws of :mod:`vscmg.control.laws` with the gains of a
:class:`~vscmg.model.control_table.ControlConfig` baked in: from the navigation sample (sigma_BN,
omega_BN_B), the device sample (gamma, gammaDot, Omega), the integral state z and mrpFeedback's dt it
gives the commanded torques u = [u_g (N), u_s (N)] (the model's control layout) and what the FSW
computed on the way.

:func:`period_function` is one FSW period flown on the model: sample, laws, then ``hold_steps`` RK4
steps of the model's ``rk4_step`` (which conditions the held command once per step: saturation,
deadband, speed cut-off and friction act after the servo, as in Basilisk's effector). Its carried
state is (x, the device sample the next period will see, z), so periods chain with ``mapaccum``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs
import numpy as np

from vscmg.model.build import Model
from vscmg.model.control_table import ControlConfig, Sampling, nominal_momentum
from vscmg.model.params import Spacecraft

from .laws import baked_view, gimbal_rate_servo, guidance, mrp_feedback, velocity_steering

LOG_NAMES = ("sigma_BR", "torqueRequestBody", "u", "gimbalRates", "wheelAccels", "delta", "W_s",
             "sampled_gamma", "sampled_gammaDot", "sampled_Omega")
"""What each FSW period reports, in this order (the period Function's outputs after the carried state)."""


def log_sizes(n: int) -> dict[str, int]:
    return {"sigma_BR": 3, "torqueRequestBody": 3, "u": 2 * n, "gimbalRates": n, "wheelAccels": n, "delta": 1,
            "W_s": n, "sampled_gamma": n, "sampled_gammaDot": n, "sampled_Omega": n}


@dataclass(frozen=True)
class ChainNumbers:
    """The numbers the chain needs besides its gains: the whole spacecraft's inertia about B at t = 0
    (mrpFeedback's vehicle configuration, read once at Reset) and the steering's h_bar^2."""

    ISCPntB_B: np.ndarray
    h_bar2: float


def chain_numbers(model: Model, sc: Spacecraft, ctrl: ControlConfig, x0: np.ndarray) -> ChainNumbers:
    I = np.array(model.call("mass_properties", x0)[3], dtype=float)
    return ChainNumbers(I, nominal_momentum(sc, ctrl) ** 2)


def fsw_chain(sc: Spacecraft, ctrl: ControlConfig, numbers: ChainNumbers, target_input: bool = False) -> cs.Function:
    """The FSW chain with ``ctrl``'s gains: nav and device samples, z, dt -> z_next and the log
    (:data:`LOG_NAMES`, the commanded torques ``u`` among them). ``target_input``: the target attitude
    sigma_RN is the chain's last input (the FMU's), instead of ``ctrl.sigma_RN`` baked in."""
    n = sc.n
    pv = baked_view(sc)
    sigma_BN, omega_BN_B = cs.SX.sym("sigma_BN", 3), cs.SX.sym("omega_BN_B", 3)
    gamma, gammaDot, Omega = cs.SX.sym("gamma", n), cs.SX.sym("gammaDot", n), cs.SX.sym("Omega", n)
    z, dt = cs.SX.sym("z", 3), cs.SX.sym("dt")
    target = cs.SX.sym("sigma_RN", 3) if target_input else cs.DM(ctrl.sigma_RN)
    zero3 = cs.SX.zeros(3)
    sigma_BR, omega_BR_B, omega_RN_B, domega_RN_B = guidance()(sigma_BN, omega_BN_B, target, zero3, zero3)
    # (no reaction wheels: mrpFeedback's wheel momentum is zero; it has no VSCMG input)
    L, z_next, _ = mrp_feedback()(sigma_BR, omega_BR_B, omega_RN_B, domega_RN_B, cs.DM(numbers.ISCPntB_B), z, dt,
                                  ctrl.K, ctrl.P, ctrl.Ki, ctrl.integralLimit, ctrl.controlLawType,
                                  cs.DM(ctrl.knownTorquePntB_B), zero3)
    Od, gd, delta, W_s = velocity_steering(sc, pv)(omega_BN_B, omega_RN_B, L, gamma, Omega, numbers.h_bar2, ctrl.mu,
                                                   cs.DM(ctrl.W0_s), cs.DM(ctrl.W_g))
    u_g, u_s = gimbal_rate_servo(sc, pv)(gd, Od, omega_BN_B, gamma, gammaDot, Omega, ctrl.K_gammaDot)
    u = cs.vertcat(u_g, u_s)
    log = [sigma_BR, L, u, gd, Od, delta, W_s, gamma, gammaDot, Omega]
    ins, names = [sigma_BN, omega_BN_B, gamma, gammaDot, Omega, z, dt], ["sigma_BN", "omega_BN_B", "gamma", "gammaDot",
                                                                          "Omega", "z", "dt"]
    if target_input:
        ins, names = ins + [target], names + ["sigma_RN"]
    return cs.Function("fsw_chain", ins, [z_next, *log], names, ["z_next", *LOG_NAMES], {"cse": True})


def period_function(model: Model, chain: cs.Function, ctrl: ControlConfig, dt: float, hold_steps: int,
                    name: str = "control_period", with_energy: bool = False) -> cs.Function:
    """One FSW period: (x, x_dev, z, dt_fb) -> (x_next, x_dev_next, z_next, log...).

    x is the state at the period's start (the navigation sample); x_dev = [gamma, gammaDot, Omega] is
    the device sample the FSW sees now (Basilisk: one dynamics step stale; ``sampling =
    "synchronous"``: ignored, the devices of x are used); dt_fb is mrpFeedback's dt. The command is
    held over ``hold_steps`` RK4 steps (0 gives the FSW's output alone). x_dev_next is the device part of
    the state one step before the period's end (of x when hold_steps is 0: Basilisk's first sample).
    ``with_energy``: one more output, ``E_next``, the model's energy figures at x_next (8 numbers:
    totOrbEnergy, totRotEnergy, totOrbAngMomPntN_N, totRotAngMomPntC_N).
    """
    lay = model.layout
    n = lay.n
    dsl = lay.devices
    x = cs.MX.sym("x", lay.nx)
    x_dev = cs.MX.sym("x_dev", 3 * n)
    z = cs.MX.sym("z", 3)
    dt_fb = cs.MX.sym("dt_fb")
    dev = x[dsl] if ctrl.sampling is Sampling.SYNCHRONOUS else x_dev
    out = chain(x[lay.sigma_BN], x[lay.omega_BN_B], dev[0:n], dev[n:2 * n], dev[2 * n:3 * n], z, dt_fb)
    z_next, log = out[0], out[1:]
    u = log[LOG_NAMES.index("u")]
    extra = model.extra_args()
    step = model["rk4_step"]
    xa = x
    if hold_steps >= 2:
        xa = step.fold(hold_steps - 1)(x, u, dt, *extra)
    x_next = step(xa, u, dt, *extra) if hold_steps >= 1 else x
    outs, names = [x_next, xa[dsl], z_next, *log], ["x_next", "x_dev_next", "z_next", *LOG_NAMES]
    if with_energy:
        outs.append(cs.vertcat(*model["energy"](x_next, *extra)))
        names.append("E_next")
    return cs.Function(name, [x, x_dev, z, dt_fb], outs, ["x", "x_dev", "z", "dt_fb"], names)
