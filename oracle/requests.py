"""Basilisk's command conditioning (``VSCMGStateEffector::ConfigureVSCMGRequests``) as an oracle.

:func:`applied_torques` runs Basilisk's own code: it builds a ``VSCMGStateEffector`` with the devices
of a :class:`~vscmg.model.params.Spacecraft` (every conditioning field copied), sets each device's
wheel speed ``Omega`` and gimbal rate ``gammaDot``, writes the commanded torques to a
``VSCMGArrayTorqueMsg``, and calls ``Reset``, ``ReadInputs`` and ``ConfigureVSCMGRequests`` (all exposed
through SWIG), then reads ``VSCMGData[i].u_s_current`` and ``u_g_current``. This is the same path
``UpdateState`` takes in a simulation (``ReadInputs``; ``ConfigureVSCMGRequests``; write outputs).

Conditioning rules of Basilisk 2.12.1, as observed with the numbers of :data:`CONFIGURE_REQUEST_CASES`
(device ``i``, commanded ``u_s``, ``u_g``; current ``Omega``, ``gammaDot``), applied in this order:

1. Saturation (off when ``u_s_max <= 0``; ``u_s_max == 0`` is off too)::

       if u_s_max > 0: u_s = min(max(u_s, -u_s_max), u_s_max)
       if u_g_max > 0: u_g = min(max(u_g, -u_g_max), u_g_max)

2. Deadband, on the saturated command, strict inequality (``|u| == u_min`` passes)::

       if |u_s| < u_s_min: u_s = 0          (u_s_min <= 0 never triggers)
       if |u_g| < u_g_min: u_g = 0

   So with ``u_s_max < u_s_min`` every command becomes 0.

3. Wheel-speed cut-off, inclusive, on the command only (friction still applies afterwards)::

       if Omega_max > 0 and |Omega| >= Omega_max: u_s = 0

   There is no gimbal-rate cut-off: ``gammaDot_max`` only scales the gimbal friction band.

4. Wheel friction (added to the command; it opposes the wheel *speed*, whatever the command's sign)::

       Oc = Omega_max * wheelLinearFrictionRatio   if wheelLinearFrictionRatio > 0, else 0
       if   Omega >  Oc: u_s_applied = u_s - u_s_f
       elif Omega < -Oc: u_s_applied = u_s + u_s_f
       elif wheelLinearFrictionRatio > 0: u_s_applied = u_s - u_s_f * Omega / Oc   (|Omega| <= Oc)
       else:             u_s_applied = u_s      (Omega == 0 exactly and no band: no friction)

   Bit-exact evaluation order (checked on random values): ``u_s - ((u_s_f * Omega) / Oc)`` with
   ``Oc = Omega_max * wheelLinearFrictionRatio`` (``u_s_f * (Omega / Oc)`` differs in the last bit).
   The band is continuous (at ``|Omega| == Oc`` the linear formula gives ``-/+ u_s_f``). Friction is
   applied after saturation, so ``|u_s_applied|`` can exceed ``u_s_max`` (by ``u_s_f``), and a command
   zeroed by the deadband or the speed cut-off still yields the friction torque.

5. Gimbal friction, the same with the gimbal's own ratio (2.12.1 uses ``gimbalLinearFrictionRatio``;
   older Basilisk multiplied ``gammaDot_max`` by ``wheelLinearFrictionRatio`` here)::

       Gc = gammaDot_max * gimbalLinearFrictionRatio   if gimbalLinearFrictionRatio > 0, else 0
       if   gammaDot >  Gc: u_g_applied = u_g - u_g_f
       elif gammaDot < -Gc: u_g_applied = u_g + u_g_f
       elif gimbalLinearFrictionRatio > 0: u_g_applied = u_g - u_g_f * gammaDot / Gc
       else:                u_g_applied = u_g

6. Validation, raised from ``ConfigureVSCMGRequests`` (a ``BasiliskError``; :func:`applied_torques`
   raises ``ValueError`` with Basilisk's message): ``wheelLinearFrictionRatio > 0`` needs
   ``Omega_max * wheelLinearFrictionRatio`` finite and ``> 0``; ``gimbalLinearFrictionRatio > 0`` needs
   ``gammaDot_max * gimbalLinearFrictionRatio`` finite and ``> 0``; commands must be finite. A ratio of
   exactly 0 means "no band" (plain Coulomb friction). ``u_s_f < 0`` is accepted and flips the sign.

In a simulation the conditioned torques are computed once per step, at the start of the step, from
the states at that instant (``Omega``, ``gammaDot`` of the step's initial state) and held over the whole
RK4 step (checked: a run's ``vscmgOutMsgs[i].u_s_current`` equals these formulas evaluated at the
state at the start of each step, to the last bit).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Sequence

from vscmg.model.params import Hub, Mode, Spacecraft, Vscmg

from .basilisk import MISSING, _modules, config_payload


def applied_torques(sc: Spacecraft, gammaDot: Sequence[float], Omega: Sequence[float],
                    u_s_cmd: Sequence[float], u_g_cmd: Sequence[float]) -> tuple[list[float], list[float]]:
    """The wheel and gimbal torques Basilisk applies, per device, for the given commands and rates.

    ``gammaDot``, ``Omega``, ``u_s_cmd`` and ``u_g_cmd`` have one entry per device of ``sc`` (file order);
    the devices' own ``u_s``/``u_g``, ``Omega`` and ``gammaDot`` fields are ignored. Returns
    ``(u_s_applied, u_g_applied)`` as lists. Raises ``ValueError`` when Basilisk rejects the set-up (see
    the module docstring) and ``ImportError`` when Basilisk is not installed.
    """
    n = sc.n
    for name, seq in (("gammaDot", gammaDot), ("Omega", Omega), ("u_s_cmd", u_s_cmd), ("u_g_cmd", u_g_cmd)):
        if len(seq) != n:
            raise ValueError(f"{name} needs {n} entries (one per device), got {len(seq)}")
    m = _modules()
    messaging, vse = m["messaging"], m["vscmgStateEffector"]
    eff = vse.VSCMGStateEffector()
    eff.ModelTag = "VSCMGs"
    for dev, gd, om in zip(sc.vscmgs, gammaDot, Omega):
        cfg = config_payload(dev, messaging)
        cfg.Omega = float(om)
        cfg.gammaDot = float(gd)
        eff.AddVSCMG(cfg)
    cmd = messaging.VSCMGArrayTorqueMsgPayload()
    n_max = len(cmd.wheelTorque)
    if n > n_max:
        raise ValueError(f"Basilisk supports at most {n_max} VSCMGs per effector, got {n}")
    pad = [0.0] * (n_max - n)
    cmd.wheelTorque = [float(u) for u in u_s_cmd] + pad
    cmd.gimbalTorque = [float(u) for u in u_g_cmd] + pad
    msg = messaging.VSCMGArrayTorqueMsg().write(cmd)
    eff.cmdsInMsg.subscribeTo(msg)
    try:
        eff.Reset(0)  # sizes the command buffer (ReadInputs would write past its end otherwise)
        eff.ReadInputs()
        eff.ConfigureVSCMGRequests(0.0)
    except Exception as exc:  # Basilisk's BasiliskError
        if isinstance(exc, ImportError):
            raise ImportError(MISSING) from exc
        raise ValueError(str(exc)) from exc
    data = eff.VSCMGData
    return [float(data[i].u_s_current) for i in range(n)], [float(data[i].u_g_current) for i in range(n)]


# ---------------------------------------------------------------------------------------------------
# Test cases. "device" holds the conditioning fields of one device (the others keep the "off" defaults
# of :class:`Vscmg`); "expected" is what Basilisk 2.12.1 returned (u_s_applied, u_g_applied).

def _case(name: str, device: dict[str, float], gammaDot: float, Omega: float, u_s_cmd: float,
          u_g_cmd: float, expected: tuple[float, float]) -> dict[str, Any]:
    return {"name": name, "device": device, "gammaDot": gammaDot, "Omega": Omega,
            "u_s_cmd": u_s_cmd, "u_g_cmd": u_g_cmd, "expected": expected}


_BAND = {"Omega_max": 1000.0, "wheelLinearFrictionRatio": 0.1, "u_s_f": 0.01}  # wheel band |Omega| <= 100
_GBAND = {"gammaDot_max": 1.0, "gimbalLinearFrictionRatio": 0.1, "u_g_f": 0.02}  # gimbal band |gd| <= 0.1

CONFIGURE_REQUEST_CASES: list[dict[str, Any]] = [
    # --- the cases of Basilisk's test_VSCMGStateEffector_ConfigureVSCMGRequests.py (two devices each;
    # that test also sets Omega_max = 1000 and wheelLinearFrictionRatio = 0 on every device)
    _case("bsk_saturation_0", {"u_s_max": 1.0, "u_g_max": 1.0, "Omega_max": 1000.0, "wheelLinearFrictionRatio": 0.0},
          0.0, 0.0, -1.2, -1.2, (-1.0, -1.0)),
    _case("bsk_saturation_1", {"u_s_max": 2.0, "u_g_max": 2.0, "Omega_max": 1000.0, "wheelLinearFrictionRatio": 0.0},
          0.0, 0.0, 1.5, 1.5, (1.5, 1.5)),
    _case("bsk_minimum_0", {"u_s_min": 0.1, "u_g_min": 0.1, "Omega_max": 1000.0, "wheelLinearFrictionRatio": 0.0},
          0.0, 0.0, -0.09, -0.09, (0.0, 0.0)),
    _case("bsk_minimum_1", {"u_s_min": 0.0, "u_g_min": 0.0, "Omega_max": 1000.0, "wheelLinearFrictionRatio": 0.0},
          0.0, 0.0, 0.0001, 0.0001, (0.0001, 0.0001)),
    _case("bsk_friction_0", {"u_s_f": 0.1, "u_g_f": 0.1, "Omega_max": 100.0, "gammaDot_max": 100.0,
                             "wheelLinearFrictionRatio": 0.1, "gimbalLinearFrictionRatio": 0.1},
          -20.0, -20.0, -1.0, -1.0, (-0.9, -0.9)),
    _case("bsk_friction_1", {"u_s_f": 0.0, "u_g_f": 0.0, "Omega_max": 0.0, "gammaDot_max": 0.0,
                             "wheelLinearFrictionRatio": 0.0, "gimbalLinearFrictionRatio": 0.0},
          0.0, 0.0, 0.0, 0.0, (0.0, 0.0)),
    # --- saturation
    _case("sat_wheel_pos", {"u_s_max": 0.5}, 0.0, 0.0, 1.0, 0.0, (0.5, 0.0)),
    _case("sat_wheel_neg", {"u_s_max": 0.5}, 0.0, 0.0, -1.0, 0.0, (-0.5, 0.0)),
    _case("sat_wheel_inside", {"u_s_max": 0.5}, 0.0, 0.0, 0.3, 0.0, (0.3, 0.0)),
    _case("sat_wheel_zero_is_off", {"u_s_max": 0.0}, 0.0, 0.0, 1.0, 0.0, (1.0, 0.0)),
    _case("sat_gimbal_pos", {"u_g_max": 0.5}, 0.0, 0.0, 0.0, 1.0, (0.0, 0.5)),
    _case("sat_gimbal_neg", {"u_g_max": 0.5}, 0.0, 0.0, 0.0, -1.0, (0.0, -0.5)),
    # --- deadband
    _case("dead_wheel_below", {"u_s_min": 0.2}, 0.0, 0.0, 0.1, 0.0, (0.0, 0.0)),
    _case("dead_wheel_below_neg", {"u_s_min": 0.2}, 0.0, 0.0, -0.1, 0.0, (0.0, 0.0)),
    _case("dead_wheel_equal_passes", {"u_s_min": 0.2}, 0.0, 0.0, 0.2, 0.0, (0.2, 0.0)),
    _case("dead_wheel_above", {"u_s_min": 0.2}, 0.0, 0.0, -0.3, 0.0, (-0.3, 0.0)),
    _case("dead_gimbal_below", {"u_g_min": 0.2}, 0.0, 0.0, 0.0, -0.1, (0.0, 0.0)),
    _case("dead_gimbal_equal_passes", {"u_g_min": 0.2}, 0.0, 0.0, 0.0, 0.2, (0.0, 0.2)),
    _case("dead_after_saturation", {"u_s_max": 0.1, "u_s_min": 0.2, "u_g_max": 0.1, "u_g_min": 0.2},
          0.0, 0.0, 1.0, -1.0, (0.0, 0.0)),
    # --- wheel-speed cut-off
    _case("omega_max_below", {"Omega_max": 100.0}, 0.0, 99.0, 0.1, 0.0, (0.1, 0.0)),
    _case("omega_max_at", {"Omega_max": 100.0}, 0.0, 100.0, 0.1, 0.0, (0.0, 0.0)),
    _case("omega_max_at_neg", {"Omega_max": 100.0}, 0.0, -100.0, -0.1, 0.0, (0.0, 0.0)),
    _case("omega_max_above", {"Omega_max": 100.0}, 0.0, 150.0, -0.1, 0.3, (0.0, 0.3)),
    _case("omega_max_then_friction", {"Omega_max": 100.0, "u_s_f": 0.01}, 0.0, 100.0, 0.1, 0.0, (-0.01, 0.0)),
    _case("omega_max_off", {"Omega_max": -1.0}, 0.0, 1e9, 0.1, 0.0, (0.1, 0.0)),
    _case("gammadot_max_is_no_cutoff", {"gammaDot_max": 1.0}, 2.0, 0.0, 0.0, 0.1, (0.0, 0.1)),
    # --- Coulomb friction (no band): opposes the rate, whatever the command
    _case("coulomb_wheel_pos", {"u_s_f": 0.01}, 0.0, 10.0, 0.0, 0.0, (-0.01, 0.0)),
    _case("coulomb_wheel_neg", {"u_s_f": 0.01}, 0.0, -10.0, 0.0, 0.0, (0.01, 0.0)),
    _case("coulomb_wheel_zero_speed", {"u_s_f": 0.01}, 0.0, 0.0, 0.3, 0.0, (0.3, 0.0)),
    _case("coulomb_wheel_cmd_opposing", {"u_s_f": 0.01}, 0.0, 10.0, -0.5, 0.0, (-0.51, 0.0)),
    _case("coulomb_wheel_exceeds_cmd", {"u_s_f": 0.01}, 0.0, -10.0, -0.004, 0.0, (0.006, 0.0)),
    _case("coulomb_after_saturation", {"u_s_max": 0.5, "u_s_f": 0.01}, 0.0, -10.0, -0.8, 0.0, (-0.49, 0.0)),
    _case("coulomb_beyond_saturation", {"u_s_max": 0.5, "u_s_f": 0.01}, 0.0, 10.0, -0.8, 0.0, (-0.51, 0.0)),
    _case("coulomb_after_deadband", {"u_s_min": 0.008, "u_s_f": 0.01}, 0.0, 10.0, 0.005, 0.0, (-0.01, 0.0)),
    _case("coulomb_ratio_zero_is_coulomb", {"Omega_max": 1000.0, "wheelLinearFrictionRatio": 0.0, "u_s_f": 0.01},
          0.0, 5.0, 0.0, 0.0, (-0.01, 0.0)),
    _case("coulomb_gimbal_pos", {"u_g_f": 0.02}, 0.1, 0.0, 0.0, 0.0, (0.0, -0.02)),
    _case("coulomb_gimbal_neg", {"u_g_f": 0.02}, -0.1, 0.0, 0.0, 0.3, (0.0, 0.32)),
    _case("coulomb_gimbal_zero_rate", {"u_g_f": 0.02}, 0.0, 0.0, 0.0, -0.3, (0.0, -0.3)),
    # --- linear friction band, wheel (Oc = 1000 * 0.1 = 100)
    _case("band_wheel_outside_pos", dict(_BAND), 0.0, 200.0, 0.0, 0.0, (-0.01, 0.0)),
    _case("band_wheel_edge_pos", dict(_BAND), 0.0, 100.0, 0.0, 0.0, (-0.01, 0.0)),
    _case("band_wheel_inside_pos", dict(_BAND), 0.0, 50.0, 0.0, 0.0, (-0.005, 0.0)),
    _case("band_wheel_inside_small", dict(_BAND), 0.0, 10.0, 0.0, 0.0, (-0.001, 0.0)),
    _case("band_wheel_zero", dict(_BAND), 0.0, 0.0, 0.0, 0.0, (0.0, 0.0)),
    _case("band_wheel_inside_neg", dict(_BAND), 0.0, -50.0, 0.0, 0.0, (0.005, 0.0)),
    _case("band_wheel_edge_neg", dict(_BAND), 0.0, -100.0, 0.0, 0.0, (0.01, 0.0)),
    _case("band_wheel_outside_neg", dict(_BAND), 0.0, -200.0, 0.0, 0.0, (0.01, 0.0)),
    _case("band_wheel_with_cmd", dict(_BAND), 0.0, 50.0, 0.3, 0.0, (0.295, 0.0)),
    _case("band_wheel_at_omega_max", dict(_BAND), 0.0, 1000.0, 0.3, 0.0, (-0.01, 0.0)),
    _case("band_wheel_gimbal_unaffected", {**_BAND, "gammaDot_max": 1.0, "u_g_f": 0.02},
          0.05, 50.0, 0.0, 0.0, (-0.005, -0.02)),
    # --- linear friction band, gimbal (Gc = 1 * 0.1 = 0.1)
    _case("band_gimbal_outside_pos", dict(_GBAND), 2.0, 0.0, 0.0, 0.0, (0.0, -0.02)),
    _case("band_gimbal_edge_pos", dict(_GBAND), 0.1, 0.0, 0.0, 0.0, (0.0, -0.02)),
    _case("band_gimbal_inside_pos", dict(_GBAND), 0.05, 0.0, 0.0, 0.0, (0.0, -0.01)),
    _case("band_gimbal_zero", dict(_GBAND), 0.0, 0.0, 0.0, 0.0, (0.0, 0.0)),
    _case("band_gimbal_inside_neg", dict(_GBAND), -0.05, 0.0, 0.0, 0.0, (0.0, 0.01)),
    _case("band_gimbal_outside_neg", dict(_GBAND), -0.3, 0.0, 0.0, 0.0, (0.0, 0.02)),
    _case("band_gimbal_with_cmd", dict(_GBAND), 0.05, 0.0, 0.0, -0.3, (0.0, -0.31)),
    # the gimbal band uses gimbalLinearFrictionRatio, not wheelLinearFrictionRatio (0.5 would put 0.3 inside)
    _case("band_gimbal_own_ratio", {**_GBAND, "Omega_max": 1000.0, "wheelLinearFrictionRatio": 0.5},
          0.3, 0.0, 0.0, 0.0, (0.0, -0.02)),
    _case("band_gimbal_ratio_zero_is_coulomb", {"gammaDot_max": 1.0, "gimbalLinearFrictionRatio": 0.0, "u_g_f": 0.02},
          0.05, 0.0, 0.0, 0.0, (0.0, -0.02)),
    # --- everything at once
    _case("combined_pos", {"u_s_max": 0.5, "u_g_max": 0.4, "u_s_min": 0.05, "u_g_min": 0.05, **_BAND, **_GBAND},
          0.05, 30.0, 0.8, -0.6, (0.497, -0.41000000000000003)),
    _case("combined_neg", {"u_s_max": 0.5, "u_g_max": 0.4, "u_s_min": 0.05, "u_g_min": 0.05, **_BAND, **_GBAND},
          -0.2, -300.0, 0.03, 0.04, (0.01, 0.02)),
]

#: Set-ups Basilisk rejects (``applied_torques`` raises ``ValueError`` containing ``"match"``).
CONFIGURE_REQUEST_ERRORS: list[dict[str, Any]] = [
    {"name": "wheel_band_needs_omega_max", "device": {"wheelLinearFrictionRatio": 0.1, "Omega_max": -1.0, "u_s_f": 0.01},
     "gammaDot": 0.0, "Omega": 5.0, "u_s_cmd": 0.0, "u_g_cmd": 0.0,
     "match": "Omega_max * wheelLinearFrictionRatio must be finite and positive"},
    {"name": "gimbal_band_needs_gammadot_max", "device": {"gimbalLinearFrictionRatio": 0.1, "gammaDot_max": -1.0, "u_g_f": 0.02},
     "gammaDot": 0.05, "Omega": 0.0, "u_s_cmd": 0.0, "u_g_cmd": 0.0,
     "match": "gammaDot_max * gimbalLinearFrictionRatio must be finite and positive"},
    {"name": "command_not_finite", "device": {}, "gammaDot": 0.0, "Omega": 0.0,
     "u_s_cmd": math.nan, "u_g_cmd": 0.0, "match": "u_s_cmd and u_g_cmd must be finite"},
]


def base_device() -> Vscmg:
    """The device the cases are applied to: the seed's VSCMG 1 (balanced), conditioning off."""
    return Vscmg(
        mode=Mode.BALANCED, rGB_B=(0.1, 0.002, -0.02), gsHat0_B=(1.0, 0.0, 0.0), gtHat0_B=(0.0, 1.0, 0.0),
        ggHat_B=(0.0, 0.0, 1.0), Omega=0.0, gamma=0.0, gammaDot=0.0,
        IW1=100.0 / 628.3185307179587, IW2=50.0 / 628.3185307179587, IW3=50.0 / 628.3185307179587,
        IG1=0.1, IG2=0.2, IG3=0.3, U_s=0.048, U_d=0.0154, l=0.01, L=0.1, massW=6.0, massG=6.0,
        rGcG_G=(0.0001, -0.02, 0.1),
    )


def case_spacecraft(cases: Sequence[dict[str, Any]], base: Vscmg | None = None) -> Spacecraft:
    """A spacecraft with one device per case: ``base`` (default :func:`base_device`) with the case's fields."""
    base = base_device() if base is None else base
    hub = Hub(mHub=750.0, r_BcB_B=(0.0, 0.0, 0.0), IHubPntBc_B=((900.0, 0.0, 0.0), (0.0, 800.0, 0.0), (0.0, 0.0, 600.0)),
              r_CN_NInit=(0.0, 0.0, 0.0), v_CN_NInit=(0.0, 0.0, 0.0), sigma_BNInit=(0.0, 0.0, 0.0),
              omega_BN_BInit=(0.0, 0.0, 0.0))
    return Spacecraft(hub=hub, vscmgs=tuple(replace(base, **c["device"]) for c in cases))


def run_cases(cases: Sequence[dict[str, Any]] = CONFIGURE_REQUEST_CASES) -> list[tuple[float, float]]:
    """Basilisk's ``(u_s_applied, u_g_applied)`` for each case (one single-device effector per case)."""
    out = []
    for c in cases:
        us, ug = applied_torques(case_spacecraft([c]), [c["gammaDot"]], [c["Omega"]], [c["u_s_cmd"]],
                                 [c["u_g_cmd"]])
        out.append((us[0], ug[0]))
    return out
