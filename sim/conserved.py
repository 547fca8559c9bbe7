"""Which energy and momentum figures a scenario conserves, and why not when it does not.

Only a conserved quantity has a "drift" (integration error). The others change because something does
work or applies an external load, and their change is physics, not error:

* simple jitter (``jitter_simple``): the imbalance is an external force and torque on the body, so none
  of the four figures is conserved;
* commanded torques (``u_s``, ``u_g``, or a closed loop's) and actuator friction (``u_s_f``, ``u_g_f``) are internal: they
  keep both angular momenta and the orbital figures but do work on the rotational energy;
* with gravity, fully coupled devices feel it through each gimbal's and wheel's own mass (lever
  ``rGcG``, ``d w2Hat``): again internal, again changing the rotational energy.

A figure's drift (or change) is |q(t) - q(0)| divided by its scale (:func:`drift_scales`): the sum of
the magnitudes of the bodies' terms it is made of (:data:`vscmg.model.energy.SCALE_MEANING`), not
|q(0)|, which vanishes when the bodies' terms cancel (the pyramid's four wheel momenta).
"""

from __future__ import annotations

import numpy as np

from vscmg.model.energy import ENERGY_NAMES as FIGURES
from vscmg.model.params import Mode, Spacecraft


def not_conserved(sc: Spacecraft, controlled: bool = False) -> dict[str, str | None]:
    """For each figure, None when ``sc`` conserves it, else the reason it changes. ``controlled``: the
    devices are driven by a closed loop (a ``[control]`` table), whose torques do work."""
    devices = sc.vscmgs
    simple = [i for i, v in enumerate(devices) if v.mode is Mode.JITTER_SIMPLE]
    if simple:
        why = "simple jitter is an external force and torque"
        return {k: why for k in FIGURES}
    reasons = []
    if controlled:
        reasons.append("the closed loop's torques do work")
    elif any(v.u_s != 0 or v.u_g != 0 for v in devices):
        reasons.append("commanded torques do work")
    if any(v.u_s_f > 0 or v.u_g_f > 0 for v in devices):
        reasons.append("friction does work")
    if sc.mu is not None and any(v.mode is Mode.JITTER_FULLY_COUPLED for v in devices):
        reasons.append("gravity torques the gimbals and wheels")
    out: dict[str, str | None] = {k: None for k in FIGURES}
    if reasons:
        out["totRotEnergy"] = "; ".join(reasons)
    return out


def change(e) -> np.ndarray:
    """|q(t) - q(0)| of a logged figure, a scalar or 3-vector series (norms for vectors)."""
    e = np.asarray(e, dtype=float)
    with np.errstate(invalid="ignore", over="ignore"):  # a non-finite figure gives NaN, without warnings
        d = e - e[0]
        return np.abs(d) if e.ndim == 1 else np.linalg.norm(d, axis=1)


def drift(e, scale: float) -> np.ndarray:
    """|q(t) - q(0)| / scale (:func:`drift_scales`); the change itself when the scale is 0 (nothing moves)."""
    return change(e) / (scale if scale > 0 else 1.0)


def drift_scales(sc: Spacecraft, res, function=None) -> dict[str, float]:
    """Each figure's scale (:data:`vscmg.model.energy.SCALE_MEANING`) over the run ``res`` (a SimResult):
    the larger of its values at the first and the last logged state, which every cadence logs.
    ``function``: the shape's :func:`vscmg.model.build.energy_scale_function`, if the caller keeps one."""
    from vscmg.model.build import energy_scales_of

    return energy_scales_of(sc, (res.x[0], res.x[-1]), function)
