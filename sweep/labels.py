"""Axis labels for sweep plots: a key or a figure column as a name with its unit.

``vscmg[0].U_s`` reads "device 1 static imbalance U_s [kg m]", ``jitter.pointing_peak_rad`` "peak
pointing jitter [rad]": the internal keys stay in the results table, the plots speak to people.
"""

from __future__ import annotations

import re

# scenario and slew keys: (what it is, unit); units as docs/scenarios.md and docs/slew.md give them
KEYS = {
    "mHub": ("hub mass", "kg"), "r_BcB_B": ("hub centre of mass", "m"), "IHubPntBc_B": ("hub inertia", "kg m^2"),
    "r_CN_NInit": ("initial position", "m"), "v_CN_NInit": ("initial velocity", "m/s"),
    "sigma_BNInit": ("initial attitude (MRP)", "-"), "omega_BN_BInit": ("initial body rate", "rad/s"),
    "model": ("model", ""), "rGB_B": ("gimbal position", "m"), "gsHat0_B": ("spin axis", "-"),
    "gtHat0_B": ("transverse axis", "-"), "ggHat_B": ("gimbal axis", "-"),
    "rGcG_G": ("gimbal centre of mass offset", "m"), "Omega": ("wheel speed", "rad/s"),
    "gamma": ("gimbal angle", "rad"), "gammaDot": ("gimbal rate", "rad/s"),
    "IW1": ("wheel spin inertia", "kg m^2"), "IW2": ("wheel transverse inertia", "kg m^2"),
    "IW3": ("wheel transverse inertia", "kg m^2"), "IG1": ("gimbal inertia", "kg m^2"),
    "IG2": ("gimbal inertia", "kg m^2"), "IG3": ("gimbal inertia", "kg m^2"),
    "IG12": ("gimbal product of inertia", "kg m^2"), "IG13": ("gimbal product of inertia", "kg m^2"),
    "IG23": ("gimbal product of inertia", "kg m^2"), "U_s": ("static imbalance", "kg m"),
    "U_d": ("dynamic imbalance", "kg m^2"), "l": ("wheel offset along the spin axis", "m"),
    "L": ("wheel offset along the gimbal axis", "m"), "massW": ("wheel mass", "kg"), "massG": ("gimbal mass", "kg"),
    "u_s": ("wheel torque", "N m"), "u_g": ("gimbal torque", "N m"),
    "u_s_max": ("wheel torque limit", "N m"), "u_g_max": ("gimbal torque limit", "N m"),
    "u_s_min": ("wheel torque deadband", "N m"), "u_g_min": ("gimbal torque deadband", "N m"),
    "Omega_max": ("wheel speed cut-off", "rad/s"), "u_s_f": ("wheel friction", "N m"),
    "u_g_f": ("gimbal friction", "N m"), "gammaDot_max": ("gimbal rate reference", "rad/s"),
    "wheelLinearFrictionRatio": ("wheel friction band", "-"), "gimbalLinearFrictionRatio": ("gimbal friction band", "-"),
    "dt": ("step", "s"), "duration": ("duration", "s"), "mu": ("gravity parameter", "m^3/s^2"),
    "skew_deg": ("pyramid skew angle", "deg"), "sigma_BN_final": ("target attitude (MRP)", "-"),
    "intervals": ("control intervals", "-"), "steps_per_interval": ("RK4 steps per interval", "-"),
    "wheel_torque_weight": ("wheel torque weight", "-"), "Omega_min": ("lowest wheel speed", "rad/s"),
    "manipulability_min": ("smallest manipulability", "-"),
}

FIGURES = {
    "slew.objective": ("objective", "N^2 m^2 s"), "slew.iterations": ("IPOPT iterations", "-"),
    "slew.final_attitude_error": ("final attitude error", "rad"), "slew.max_violation": ("largest violation", "-"),
    "slew.manipulability_min": ("smallest manipulability det(A A^T)", "-"),
    "slew.singular_time": ("time near a singularity", "s"), "slew.solve_s": ("solve time", "s"),
    "slew.construction_s": ("construction time", "s"), "slew.compile_s": ("compile time", "s"),
    "jitter.attitude_error_peak_rad": ("peak attitude difference", "rad"),
    "jitter.rate_error_peak": ("peak body-rate difference", "rad/s"),
    "jitter.pointing_peak_rad": ("peak pointing jitter", "rad"), "jitter.pointing_rms_rad": ("RMS pointing jitter", "rad"),
    "jitter.rate_peak": ("peak body-rate jitter", "rad/s"), "jitter.rate_rms": ("RMS body-rate jitter", "rad/s"),
    "jitter.wheel_line_max": ("largest body-rate jitter at a wheel's spin frequency", "rad/s"),
    "jitter.rate_peak_hz": ("frequency of the jitter peak", "Hz"), "jitter.rate_peak_amp": ("jitter peak", "rad/s"),
}

STATE_UNITS = {"r_BN_N": "m", "v_BN_N": "m/s", "sigma_BN": "-", "omega_BN_B": "rad/s", "gamma": "rad",
               "gammaDot": "rad/s", "Omega": "rad/s", "theta": "rad"}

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
        return f"largest relative change of {m.group(1)} [-]"
    m = re.match(r"^final\.(\w+)(?:\[(\d+)\])?$", key)
    if m and m.group(1) in STATE_UNITS:
        idx = f"[{m.group(2)}]" if m.group(2) else ""
        return _with_unit(f"final {m.group(1)}{idx}", STATE_UNITS[m.group(1)])
    m = _KEY.match(key)
    if not m or m.group(3) not in KEYS:
        return key
    head, dev, name, elem = m.groups()
    what, unit = KEYS[name]
    where = {"slew": "slew ", "integrator": "integrator "}.get(head, "")
    if head.startswith("vscmg"):
        where = "every device's " if dev == "*" else f"device {int(dev) + 1} "
    component = f"[{elem}]" if elem is not None else ""
    named = what if name == "skew_deg" or name in what.split() else f"{what} {name}"
    return _with_unit(f"{where}{named}{component}", unit)
