"""Scenario files (TOML, Basilisk key names): load and validate into immutable parameters.

Every problem is reported as a :class:`InputError` naming the file, the key and what is wrong, so that
the command line can print one line and exit with status 2.
"""

from __future__ import annotations

import math
import os
import stat
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from . import validate
from .params import Hub, Integrator, Mode, Scenario, Spacecraft, Vscmg
from .validate import MAX_STEPS, InputError, Reader

ORTHONORMAL_TOL = 1e-6  # gimbal frames are given to ~1e-16; 1e-6 catches real mistakes only


HUB_KEYS = {
    "mHub": "scalar", "r_BcB_B": "vec3", "IHubPntBc_B": "mat3", "r_CN_NInit": "vec3",
    "v_CN_NInit": "vec3", "sigma_BNInit": "vec3", "omega_BN_BInit": "vec3",
}
VSCMG_REQUIRED = {
    "model": "str", "rGB_B": "vec3", "gsHat0_B": "vec3", "gtHat0_B": "vec3", "ggHat_B": "vec3",
    "rGcG_G": "vec3", "Omega": "scalar", "gamma": "scalar", "gammaDot": "scalar",
    "IW1": "scalar", "IW2": "scalar", "IW3": "scalar", "IG1": "scalar", "IG2": "scalar",
    "IG3": "scalar", "U_s": "scalar", "U_d": "scalar", "l": "scalar", "L": "scalar",
    "massW": "scalar", "massG": "scalar",
}
VSCMG_OPTIONAL = {
    "u_s": "scalar", "u_g": "scalar", "IG12": "scalar", "IG13": "scalar", "IG23": "scalar",
    "u_s_max": "scalar", "u_g_max": "scalar", "u_s_min": "scalar", "u_g_min": "scalar",
    "Omega_max": "scalar", "u_s_f": "scalar", "u_g_f": "scalar",
    "wheelLinearFrictionRatio": "scalar", "gimbalLinearFrictionRatio": "scalar",
    "gammaDot_max": "scalar",
}
INTEGRATOR_KEYS = {"method": "str", "dt": "scalar", "duration": "scalar"}
POSITIVE = ("massW", "massG", "IW1", "IW2", "IW3", "IG1", "IG2", "IG3")  # [[vscmg]] keys that must be > 0
NONNEGATIVE = ("l", "L", "U_s", "U_d")  # [[vscmg]] keys that must be >= 0


def _check_spd(r: Reader, key: str, m: np.ndarray) -> None:
    if not np.allclose(m, m.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(m).max())):
        raise r.err(key, "inertia must be symmetric")
    ev = np.linalg.eigvalsh(m)
    if ev.min() <= 0.0:
        raise r.err(key, "inertia must be positive definite")
    if ev[2] > ev[0] + ev[1] + 1e-9 * ev[2]:
        raise r.err(key, f"principal moments {ev.round(9).tolist()} break the triangle inequality (no rigid body has them)")


def parse_hub(source: str, table: Any) -> Hub:
    r = Reader(source, "hub", table)
    r.check_keys(HUB_KEYS, {})
    vals = {k: r.get(k, kind, positive=k == "mHub") for k, kind in HUB_KEYS.items()}
    _check_spd(r, "IHubPntBc_B", np.array(vals["IHubPntBc_B"]))
    return Hub(**vals)


def parse_vscmg(source: str, index: int, table: Any) -> Vscmg:
    r = Reader(source, f"vscmg[{index}]", table)
    r.check_keys(VSCMG_REQUIRED, VSCMG_OPTIONAL)
    vals = {k: r.get(k, kind, positive=k in POSITIVE, nonnegative=k in NONNEGATIVE)
            for k, kind in {**VSCMG_REQUIRED, **VSCMG_OPTIONAL}.items() if k in table}
    name = vals.pop("model")
    mode = validate.member(source, r.full_key("model"), Mode, name)
    _check_frame(r, vals)
    _check_device_inertias(r, mode, vals)
    for ratio, rate_max in (("wheelLinearFrictionRatio", "Omega_max"), ("gimbalLinearFrictionRatio", "gammaDot_max")):
        if vals.get(ratio, -1.0) > 0 and not vals.get(rate_max, -1.0) * vals[ratio] > 0:
            raise r.err(ratio, f"a linear friction band needs {rate_max} > 0")
    return Vscmg(mode=mode, **vals)


def _check_frame(r: Reader, vals: dict) -> None:
    gs, gt, gg = (np.array(vals[k]) for k in ("gsHat0_B", "gtHat0_B", "ggHat_B"))
    for key, v in (("gsHat0_B", gs), ("gtHat0_B", gt), ("ggHat_B", gg)):
        if abs(np.linalg.norm(v) - 1.0) > ORTHONORMAL_TOL:
            raise r.err(key, f"must be a unit vector (norm {np.linalg.norm(v):.9g})")
    pairs = (("gsHat0_B", "gtHat0_B", gs, gt), ("gsHat0_B", "ggHat_B", gs, gg),
             ("gtHat0_B", "ggHat_B", gt, gg))
    for ka, kb, a, b in pairs:
        if abs(float(a @ b)) > ORTHONORMAL_TOL:
            raise r.err(kb, f"gimbal frame is not orthonormal: {ka} . {kb} = {float(a @ b):.6g}")
    if float(np.cross(gs, gt) @ gg) < 0.0:
        raise r.err("ggHat_B", "gimbal frame is left-handed: gsHat0 x gtHat0 must equal ggHat")


def _check_device_inertias(r: Reader, mode: Mode, vals: dict) -> None:
    ig = np.array([[vals["IG1"], vals.get("IG12", 0.0), vals.get("IG13", 0.0)],
                   [vals.get("IG12", 0.0), vals["IG2"], vals.get("IG23", 0.0)],
                   [vals.get("IG13", 0.0), vals.get("IG23", 0.0), vals["IG3"]]])
    if np.linalg.eigvalsh(ig).min() <= 0:
        raise r.err("IG12", "gimbal inertia with its products of inertia is not positive definite")
    if mode is Mode.JITTER_FULLY_COUPLED:
        iw = np.diag([vals["IW1"], vals["IW2"], vals["IW3"]])
        iw[0, 2] = iw[2, 0] = vals["U_d"]
        if np.linalg.eigvalsh(iw).min() <= 0:
            raise r.err("U_d", "wheel inertia with J13 = U_d is not positive definite")


def parse_integrator(source: str, table: Any) -> Integrator:
    r = Reader(source, "integrator", table)
    r.check_keys(INTEGRATOR_KEYS, {})
    method = r.get("method", "str")
    if method != "rk4":
        raise r.err("method", f"unknown method {method!r} (expected 'rk4')")
    dt, duration = r.get("dt", "scalar", positive=True), r.get("duration", "scalar", nonnegative=True)
    steps = duration / dt
    if steps > MAX_STEPS:
        raise r.err("dt", f"{duration:g} s in steps of {dt:g} s is {steps:.3g} RK4 steps, more than the "
                          f"{MAX_STEPS:.0e} one run takes (hours of computing at a few microseconds a step)")
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise r.err("duration", f"must be a whole number of steps of dt = {dt} (got {steps:.6g})")
    return Integrator(method=method, dt=dt, duration=duration)


def parse_gravity(source: str, table: Any) -> float:
    r = Reader(source, "gravity", table)
    r.check_keys({"mu": "scalar"}, {})
    return r.get("mu", "scalar", positive=True)


MAX_FILE_BYTES = 16 * 2**20
"""The largest input file read (16 MB; a scenario is a few kB, a sweep's lists of values a few hundred):
the size is checked before reading, and no more than this is read whatever the file claims."""
MAX_DEVICES = 64
"""The most [[vscmg]] tables a spacecraft may have (a real one has 4 to 8): the model's size grows with the
square of the count (measured on the CasADi VM: 7 s to build and run 100 devices, 2 s for 30; compiled
C 19 s for 30), so that a spacecraft of 1000 would build for hours without a word."""
MAX_DEPTH = 32
"""The deepest nesting of arrays and tables in an input file (a matrix is 2 deep)."""


def check_path(path, what: str = "path") -> str:
    """``path`` as text: a str or os.PathLike naming a file (not a file descriptor, whose reading would
    take over the caller's stdin or stdout). A TypeError names the argument otherwise."""
    if isinstance(path, (str, os.PathLike)):
        text = os.fspath(path)
        if isinstance(text, str):
            return text
    raise TypeError(f"{what} must be a file name (str or os.PathLike), got {type(path).__name__} {path!r:.60}")


def read_toml(path: str | Path) -> tuple[str, dict]:
    """The tables of the TOML file ``path``, read within the limits (a regular file of at most
    :data:`MAX_FILE_BYTES`, nested at most :data:`MAX_DEPTH` deep): every problem an InputError."""
    source = check_path(path)
    if not source.strip():
        raise InputError("''", "-", "no file name given")
    try:
        fd = os.open(source, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise InputError(source, "-", "file not found") from None
    except IsADirectoryError:
        raise InputError(source, "-", "is a directory, not a file") from None
    except PermissionError:
        raise InputError(source, "-", "cannot be read (permission denied)") from None
    except OSError as exc:
        raise InputError(source, "-", f"cannot be read ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise InputError(source, "-", "is a directory, not a file")
        if not stat.S_ISREG(st.st_mode):
            raise InputError(source, "-", f"is not a regular file ({_file_type(st.st_mode)}): give a TOML file")
        if st.st_size > MAX_FILE_BYTES:
            raise InputError(source, "-", f"is larger than {MAX_FILE_BYTES // 2**20} MB ({st.st_size / 2**20:.1f} MB):"
                                          " not an input file")
        with os.fdopen(fd, "rb", closefd=True) as fh:
            fd = -1
            # the size it has (a buffer of the limit would be 16 MB for every small file), then the
            # rest up to the limit if it grew meanwhile
            raw = fh.read(st.st_size + 1)
            if len(raw) > st.st_size:
                raw += fh.read(MAX_FILE_BYTES + 1 - len(raw))
    except OSError as exc:
        raise InputError(source, "-", f"cannot be read ({exc.strerror or exc})") from None
    finally:
        if fd >= 0:
            os.close(fd)
    if len(raw) > MAX_FILE_BYTES:  # it grew while being read
        raise InputError(source, "-", f"is larger than {MAX_FILE_BYTES // 2**20} MB: not an input file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(source, "-", f"not a text file in UTF-8 (byte {exc.object[exc.start:exc.start + 1]!r} "
                                      f"at offset {exc.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, "-", f"not valid TOML ({exc})") from None
    except RecursionError:
        raise InputError(source, "-", f"arrays or tables nested too deeply (at most {MAX_DEPTH} levels)") from None
    except ValueError as exc:  # an integer of more digits than Python converts (4300)
        if "digits" in str(exc):
            raise InputError(source, "-", f"holds an integer with too many digits to read ({exc})") from None
        raise InputError(source, "-", f"not valid TOML ({exc})") from None
    check_depth(source, data)
    return source, data


def _file_type(mode: int) -> str:
    for test, what in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return "not a plain file"


def check_depth(source: str, data: dict) -> None:
    """Refuse arrays and tables nested more than :data:`MAX_DEPTH` deep (the document's own table not
    counted), naming the key: walked without recursion, so that nothing later recurses that deep."""
    todo: list[tuple[object, str, int]] = [(v, str(k), 1) for k, v in data.items()]
    while todo:
        value, key, depth = todo.pop()
        if not isinstance(value, (dict, list)):
            continue
        if depth > MAX_DEPTH:
            raise InputError(source, key, f"arrays or tables nested too deeply (at most {MAX_DEPTH} levels)")
        if isinstance(value, dict):
            todo.extend((v, f"{key}.{k}", depth + 1) for k, v in value.items())
        else:
            todo.extend((v, key, depth + 1) for v in value)


FILE_KINDS = {
    # what a file holds: (its mark, what it is, the command that reads it)
    "sweep": ("a sweep file", "vscmg sweep"),
    "slew": ("a slew problem file", "vscmg slew"),
    "scenario": ("a scenario file", "vscmg simulate"),
}


def file_kind(data: dict) -> str | None:
    """What kind of vscmg file ``data`` looks like: "sweep", "slew", "scenario" or None."""
    if "sweep" in data or isinstance(data.get("scenario"), str) or isinstance(data.get("problem"), str):
        return "sweep"
    if "slew" in data and "hub" in data:
        return "slew"
    if "integrator" in data and "hub" in data:
        return "scenario"
    return None


def wrong_kind(source: str, data: dict, expected: str) -> InputError | None:
    """An error saying what ``data`` looks like when it is not an ``expected`` file, else None."""
    kind = file_kind(data)
    if kind is None or kind == expected:
        return None
    what, command = FILE_KINDS[kind]
    want = FILE_KINDS[expected][0]
    return InputError(source, "-", f"this is {what}, not {want}: use {command}")


def parse_spacecraft(source: str, data: dict, allowed_tables: set[str], kind: str = "scenario") -> Spacecraft:
    for k in data:
        if k not in allowed_tables and (err := wrong_kind(source, data, kind)) is not None:
            raise err
        if k not in allowed_tables:
            raise InputError(source, k, "unknown table")
    if "hub" not in data:
        raise InputError(source, "hub", "missing")
    if "vscmg" not in data:
        raise InputError(source, "vscmg", "missing: at least one [[vscmg]] table is needed")
    devs = data["vscmg"]
    if not isinstance(devs, list) or not devs:
        raise InputError(source, "vscmg", "must be one or more [[vscmg]] tables")
    if len(devs) > MAX_DEVICES:
        raise InputError(source, "vscmg", f"{len(devs)} [[vscmg]] tables, more than the {MAX_DEVICES} a model takes "
                                          "(its equations grow with the square of the count: building and "
                                          "compiling 1000 would take hours)")
    hub = parse_hub(source, data["hub"])
    vscmgs = tuple(parse_vscmg(source, i, t) for i, t in enumerate(devs))
    mu = parse_gravity(source, data["gravity"]) if "gravity" in data else None
    sc = Spacecraft(hub=hub, vscmgs=vscmgs, mu=mu)
    _check_magnitudes(source, sc)
    return sc


def _check_magnitudes(source: str, sc: Spacecraft) -> None:
    """Refuse a start state whose energy or momentum overflows a double (a hub of 1e300 kg, a body rate of
    1e160 rad/s): every figure the run reports would be inf or NaN. The key named is the factor that
    makes the figure overflow: of the product's factors (a mass, an inertia, a rate, a velocity, a
    distance), the one with the largest share of its magnitude (log |factor| times its power). (A
    device's state that overflows, such as Omega = 1e300, stops the run at its first step instead: exit
    status 1.)"""
    h = sc.hub

    def norm(v) -> float:
        return math.hypot(*v)

    masses = [("hub.mHub", h.mHub)] + [(f"vscmg[{i}].{k}", getattr(v, k)) for i, v in enumerate(sc.vscmgs)
                                        for k in ("massW", "massG")]
    mass = math.fsum(m for _, m in masses)
    mass_key = max(masses, key=lambda km: km[1])[0]
    r, v, w = norm(h.r_CN_NInit), norm(h.v_CN_NInit), norm(h.omega_BN_BInit)
    inertia = max(abs(c) for row in h.IHubPntBc_B for c in row)
    figures = [  # (what, its value, its factors: (key, |factor|, power))
        ("orbital energy", mass * v * v, [(mass_key, mass, 1), ("hub.v_CN_NInit", v, 2)]),
        ("orbital angular momentum", mass * r * v,
         [(mass_key, mass, 1), ("hub.r_CN_NInit", r, 1), ("hub.v_CN_NInit", v, 1)]),
        ("rotational energy", inertia * w * w, [("hub.IHubPntBc_B", inertia, 1), ("hub.omega_BN_BInit", w, 2)]),
    ]
    if sc.mu is not None and r == 0:
        raise InputError(source, "hub.r_CN_NInit", "is zero with [gravity]: the spacecraft would start at the "
                                                   "attracting centre, where gravity is infinite")
    if sc.mu is not None:
        figures.append(("gravitational potential energy", sc.mu * mass / r, [("gravity.mu", sc.mu, 1),
                                                                            (mass_key, mass, 1),
                                                                            ("hub.r_CN_NInit", r, -1)]))
    for what, value, factors in figures:
        if not math.isfinite(value):
            key, _, power = max(factors, key=lambda f: f[2] * math.log10(f[1]) if f[1] > 0 else -math.inf)
            size = "too large" if power > 0 else "too small"  # (a distance divides: too near the centre)
            raise InputError(source, key, f"{size}: the {what} of the start state overflows a double")


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file (schema: docs/scenarios.md)."""
    check_path(path, "load_scenario: path")
    source, data = read_toml(path)
    return scenario_from_dict(data, source)


def scenario_from_dict(data: dict, source: str = "<dict>") -> Scenario:
    """Validate the tables of a scenario (``data``: what ``tomllib`` reads from a scenario file), named
    ``source`` in messages."""
    if not isinstance(data, dict):
        raise validate.wrong_type("scenario_from_dict", "data", "a dict of the scenario's tables", data,
                                  hint="a file is read with load_scenario(path)" if isinstance(data, str) else None)
    if not isinstance(source, str):
        raise validate.wrong_type("scenario_from_dict", "source", "a str (the name used in messages)", source)
    sc = parse_spacecraft(source, data, {"hub", "vscmg", "gravity", "integrator", "control", "mpc"})
    if "integrator" not in data:
        raise InputError(source, "integrator", "missing")
    integ = parse_integrator(source, data["integrator"])
    control = None
    if "control" in data:  # closed loop (docs/control.md)
        from .control_table import parse_control, check_nominal_momentum

        control = parse_control(source, data["control"], sc.n, integ.dt)
        check_nominal_momentum(source, sc, control)
    mpc = None
    if "mpc" in data:  # closed loop through the onboard MPC (docs/mpc.md)
        from .mpc_table import parse_mpc

        if control is not None:
            raise InputError(source, "mpc", "a scenario is flown by [control] (Basilisk's FSW chain) or by [mpc], "
                                            "not both")
        mpc = parse_mpc(source, data["mpc"], sc, integ.dt)
    return Scenario(spacecraft=sc, integrator=integ, source=source, name=Path(source).stem, control=control,
                    mpc=mpc)
