"""Axis labels for sweep plots: a key or a figure column as a name with its unit.

``vscmg[0].U_s`` reads "device 1 static imbalance U_s [kg m]", ``jitter.pointing_peak_rad`` "peak
pointing jitter [rad]": the internal keys stay in the results table, the plots speak to people.
"""

from __future__ import annotations

import re

from vscmg.model.layout import STATE_UNITS
from vscmg.model.params import PARAM_UNITS

# scenario and slew keys: what each is (its unit: the model's, or OTHER_UNITS)
KEYS = {
    "mHub": "hub mass", "r_BcB_B": "hub centre of mass", "IHubPntBc_B": "hub inertia",
    "r_CN_NInit": "initial position", "v_CN_NInit": "initial velocity", "sigma_BNInit": "initial attitude (MRP)",
    "omega_BN_BInit": "initial body rate", "model": "model", "rGB_B": "gimbal position", "gsHat0_B": "spin axis",
    "gtHat0_B": "transverse axis", "ggHat_B": "gimbal axis", "rGcG_G": "gimbal centre of mass offset",
    "Omega": "wheel speed", "gamma": "gimbal angle", "gammaDot": "gimbal rate", "IW1": "wheel spin inertia",
    "IW2": "wheel transverse inertia", "IW3": "wheel transverse inertia", "IG1": "gimbal inertia",
    "IG2": "gimbal inertia", "IG3": "gimbal inertia", "IG12": "gimbal product of inertia",
    "IG13": "gimbal product of inertia", "IG23": "gimbal product of inertia", "U_s": "static imbalance",
    "U_d": "dynamic imbalance", "l": "wheel offset along the spin axis", "L": "wheel offset along the gimbal axis",
    "massW": "wheel mass", "massG": "gimbal mass", "u_s": "wheel torque", "u_g": "gimbal torque",
    "u_s_max": "wheel torque limit", "u_g_max": "gimbal torque limit", "u_s_min": "wheel torque deadband",
    "u_g_min": "gimbal torque deadband", "Omega_max": "wheel speed cut-off", "u_s_f": "wheel friction",
    "u_g_f": "gimbal friction", "gammaDot_max": "gimbal rate reference",
    "wheelLinearFrictionRatio": "wheel friction band", "gimbalLinearFrictionRatio": "gimbal friction band",
    "dt": "step", "duration": "duration", "mu": "gravity parameter", "skew_deg": "pyramid skew angle",
    "sigma_BN_final": "target attitude (MRP)", "intervals": "control intervals",
    "steps_per_interval": "RK4 steps per interval", "wheel_torque_weight": "wheel torque weight",
    "Omega_min": "lowest wheel speed", "manipulability_min": "smallest manipulability",
}

# units of the keys that are neither a parameter nor a state of the model (docs/scenarios.md, docs/slew.md)
OTHER_UNITS = {
    "r_CN_NInit": "m", "v_CN_NInit": "m/s", "sigma_BNInit": "-", "omega_BN_BInit": "rad/s", "model": "",
    "u_s": "N m", "u_g": "N m", "dt": "s", "duration": "s", "skew_deg": "deg", "sigma_BN_final": "-",
    "intervals": "-", "steps_per_interval": "-", "wheel_torque_weight": "-", "Omega_min": "rad/s",
    "manipulability_min": "-",
}
UNITS = {**PARAM_UNITS, **STATE_UNITS, **OTHER_UNITS}

FIGURES = {
    "slew.objective": ("objective", "N^2 m^2 s"), "slew.iterations": ("IPOPT iterations", "-"),
    "slew.final_attitude_error": ("final attitude error", "rad"), "slew.max_violation": ("largest violation", "-"),
    "slew.manipulability_min": ("smallest manipulability det(A A^T)", "-"),
    "slew.singular_time": ("time near a singularity", "s"), "slew.rk4_error": ("RK4 check", "-"),
    "slew.solve_s": ("solve time", "s"),
    "slew.construction_s": ("construction time", "s"), "slew.compile_s": ("compile time", "s"),
    "jitter.attitude_error_peak_rad": ("peak attitude difference", "rad"),
    "jitter.rate_error_peak": ("peak body-rate difference", "rad/s"),
    "jitter.pointing_peak_rad": ("peak pointing jitter", "rad"), "jitter.pointing_rms_rad": ("RMS pointing jitter", "rad"),
    "jitter.rate_peak": ("peak body-rate jitter", "rad/s"), "jitter.rate_rms": ("RMS body-rate jitter", "rad/s"),
    "jitter.wheel_line_max": ("largest body-rate jitter at a wheel's spin frequency", "rad/s"),
    "jitter.rate_peak_hz": ("frequency of the jitter peak", "Hz"), "jitter.rate_peak_amp": ("jitter peak", "rad/s"),
}

_KEY = re.compile(r"^(hub|integrator|gravity|slew|pyramid|vscmg\[(\d+|\*)\])\.(\w+)(?:\[(\d+)\])?$")


def _with_unit(text: str, unit: str) -> str:
    return f"{text} [{unit}]" if unit else text


def label(key: str | None) -> str:
    """``key`` (a varied key or a figure column) as a name and its unit; unknown text is kept as it is."""
    if not key:
        return ""
    if key in FIGURES:
        name, unit = FIGURES[key]
        return _with_unit(name, unit)
    m = re.match(r"^jitter\.wheel_line\[(\d+)\]$", key)
    if m:
        return f"body-rate jitter at wheel {int(m.group(1)) + 1}'s spin frequency [rad/s]"
    m = re.match(r"^drift\.(\w+)$", key)
    if m:
        return f"largest change of {m.group(1)} / its scale [-]"
    m = re.match(r"^final\.(\w+)(?:\[(\d+)\])?$", key)
    if m and m.group(1) in STATE_UNITS:
        idx = f"[{m.group(2)}]" if m.group(2) else ""
        return _with_unit(f"final {m.group(1)}{idx}", STATE_UNITS[m.group(1)])
    m = _KEY.match(key)
    if not m or m.group(3) not in KEYS:
        return key
    head, dev, name, elem = m.groups()
    what, unit = KEYS[name], UNITS[name]
    where = {"slew": "slew ", "integrator": "integrator "}.get(head, "")
    if head.startswith("vscmg"):
        where = "every device's " if dev == "*" else f"device {int(dev) + 1} "
    component = f"[{elem}]" if elem is not None else ""
    named = what if name == "skew_deg" or name in what.split() else f"{what} {name}"
    return _with_unit(f"{where}{named}{component}", unit)
