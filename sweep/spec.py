"""Sweep files: a base scenario or slew problem, the keys to vary, the figures to collect.

A sweep file is TOML (schema: docs/sweeps.md)::

    scenario = "base.toml"          # or: problem = "slew.toml" (paths relative to the sweep file)

    [sweep]
    seed = 1                        # random draws: numpy PCG64 seed
    N = 500                         # number of random draws
    log_every = 2                   # simulator logging (the figures are computed on the logged samples)

    [sweep.grid]                    # every combination of these lists ...
    "vscmg[*].model" = ["jitter_simple", "jitter_fully_coupled"]

    [sweep.random]                  # ... crossed with N random draws (the same draws at every grid point)
    "vscmg[0].Omega" = { uniform = [105.0, 420.0] }
    "vscmg[0].U_d" = { normal = [0.0154, 0.003] }

    [collect]
    figures = ["final_state", "drift", "jitter"]
    reference = { "vscmg[*].U_s" = 0.0, "vscmg[*].U_d" = 0.0 }

    [summary]
    compare = "vscmg[*].model"

A key names one entry of the base file: ``hub.mHub``, ``hub.omega_BN_BInit[0]``, ``vscmg[2].U_s`` (device
by index, file order), ``vscmg[*].Omega`` (every device, one value), ``integrator.duration``,
``gravity.mu``, ``slew.duration``, and the derived key ``pyramid.skew_deg`` (re-aims every device's
gimbal frame onto a pyramid of that skew angle, as :func:`vscmg.model.library.pyramid` does).

Every case is the base file's tables with the case's values written in, validated exactly as a file
would be (a bad value fails that case only, with the scenario loader's message). Each case is named by a
hash of what it computes (its resolved tables, its reference and the figures asked for), which is what a
resumed sweep matches on.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vscmg.model import validate
from vscmg.model.library import pyramid_geometry
from vscmg.model.params import Mode, Shape
from vscmg.model.scenario import (HUB_KEYS, INTEGRATOR_KEYS, VSCMG_OPTIONAL, VSCMG_REQUIRED, read_toml,
                                  scenario_from_dict, wrong_kind)
from vscmg.model.validate import InputError

SCENARIO_FIGURES = ("final_state", "drift", "jitter")
SLEW_FIGURES = ("slew",)
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "loguniform": ("low", "high")}
TOP_KEYS = {"scenario", "problem", "name", "sweep", "collect", "summary"}
SWEEP_KEYS = {"seed", "N", "log_every", "grid", "random"}
COLLECT_KEYS = {"figures", "reference", "spectrum_bins", "spectrum_max_hz"}
SUMMARY_KEYS = {"compare", "x", "color", "y", "plot", "table"}
PLOT_KINDS = ("auto", "jitter", "trade", "scatter")
MAX_CASES = 10**6  # every case (its values, hash and result row) is held in this process
MAX_SPECTRUM_BINS = 10**6

_KEY_RE = re.compile(r"^(hub|integrator|gravity|slew|pyramid|vscmg\[(\d+|\*)\])\.([A-Za-z_][A-Za-z0-9_]*)"
                     r"(?:\[(\d+)\])?$")
_KINDS = {**HUB_KEYS, **VSCMG_REQUIRED, **VSCMG_OPTIONAL, **INTEGRATOR_KEYS, "mu": "scalar"}


# ---------------------------------------------------------------------------------------------------
# Keys


@dataclass(frozen=True)
class Key:
    """One variable entry of the base file, parsed from its text (``vscmg[0].rGB_B[2]``)."""

    text: str
    table: str  # hub, integrator, gravity, slew, pyramid, vscmg
    device: int | None  # vscmg index; None for every device ("*") or a table that is not vscmg
    name: str
    element: int | None  # index into a vector entry

    @property
    def all_devices(self) -> bool:
        return self.table == "vscmg" and self.device is None


def parse_key(source: str, where: str, text: str, base: dict, kind: str) -> Key:
    """Parse and check ``text`` against the base file; errors name the sweep file and ``where``."""
    m = _KEY_RE.match(text)
    if not m:
        raise InputError(source, where, "not a key (expected e.g. hub.mHub, vscmg[0].U_s, vscmg[*].Omega, "
                                        "integrator.duration, slew.duration, pyramid.skew_deg)")
    head, dev, name, elem = m.group(1), m.group(2), m.group(3), m.group(4)
    table = "vscmg" if head.startswith("vscmg") else head
    device = None if dev in (None, "*") else int(dev)
    element = None if elem is None else int(elem)
    key = Key(text, table, device, name, element)
    if table == "slew":
        if kind != "slew":
            raise InputError(source, where, "slew keys need a slew problem (problem = ...), not a scenario")
        from vscmg.ocp.problem import SLEW_OPTIONAL

        slew = base.get("slew", {})
        if name not in slew and name not in SLEW_OPTIONAL:  # an optional key (slew.starts) may be added
            raise InputError(source, where, f"the base problem's [slew] table has no key {name!r}")
        if element is not None and not (name in slew and isinstance(slew[name], list) and element < len(slew[name])):
            raise InputError(source, where, f"slew.{name} has no element {element}")
        return key
    if table == "pyramid":
        if name != "skew_deg" or element is not None:
            raise InputError(source, where, "the only pyramid key is pyramid.skew_deg")
        return key
    allowed = {"hub": HUB_KEYS, "integrator": INTEGRATOR_KEYS, "gravity": {"mu": "scalar"},
               "vscmg": {**VSCMG_REQUIRED, **VSCMG_OPTIONAL}}[table]
    if name not in allowed:
        raise InputError(source, where, f"unknown key {name!r} in [{table}]")
    kind_of = allowed[name]
    if element is not None:
        size = {"vec3": 3, "mat3": 9}.get(kind_of, 0)
        if element >= size:
            raise InputError(source, where, f"{table}.{name} is a {kind_of}: it has no element {element}")
    if table == "vscmg":
        n = len(base.get("vscmg", []))
        if device is not None and device >= n:
            raise InputError(source, where, f"the base file has {n} [[vscmg]] tables: no device {device}")
    return key


def _set(table: dict, key: Key, value) -> None:
    if key.element is None:
        table[key.name] = value
        return
    cur = table.get(key.name)
    if cur is None:
        cur = [0.0] * 3
    arr = copy.deepcopy(cur)
    if isinstance(arr, list) and arr and isinstance(arr[0], list):  # mat3, flat row-major index
        r, c = divmod(key.element, len(arr[0]))
        arr[r][c] = value
    else:
        arr[key.element] = value
    table[key.name] = arr


def apply(data: dict, key: Key, value) -> None:
    """Write ``value`` at ``key`` into the (copied) tables ``data``."""
    if key.table == "pyramid":
        set_pyramid_skew(data, float(value))
    elif key.table == "vscmg":
        devs = data["vscmg"]
        for i in (range(len(devs)) if key.device is None else (key.device,)):
            _set(devs[i], key, value)
    else:
        _set(data.setdefault(key.table, {}), key, value)


def set_pyramid_skew(data: dict, skew_deg: float) -> None:
    """Re-aim every device onto a pyramid of skew angle ``skew_deg`` (library.pyramid's geometry).

    Device i sits at azimuth 2 pi i / N; its gimbal axis is tilted by the skew angle from b3 towards its
    radial direction, its spin axis at gamma = 0 is the azimuthal direction. The radius and height of
    the devices are kept from the base file (device 0's position).
    """
    devs = data["vscmg"]
    r0 = np.asarray(devs[0]["rGB_B"], dtype=float)
    radius, height = float(math.hypot(r0[0], r0[1])), float(r0[2])
    for d, (r, gs, gt, gg) in zip(devs, pyramid_geometry(len(devs), skew_deg, radius, height)):
        d["rGB_B"] = list(r)
        d["gsHat0_B"], d["gtHat0_B"], d["ggHat_B"] = list(gs), list(gt), list(gg)


# ---------------------------------------------------------------------------------------------------
# Values: grid lists and random distributions


def _value(source: str, where: str, key: Key, v):
    """A grid or reference value: a number, or a string for string keys (``model``)."""
    if key.table == "vscmg" and key.name == "model":
        if not isinstance(v, str):
            raise InputError(source, where, f"expected a model name, got {v!r}")
        return v
    if key.element is None and _KINDS.get(key.name) in ("vec3", "mat3") and key.table != "slew":
        arr = np.asarray(v, dtype=object)
        want = (3,) if _KINDS[key.name] == "vec3" else (3, 3)
        if arr.shape != want:
            raise InputError(source, where, f"expected a {_KINDS[key.name]} value, got {v!r}")
        return json.loads(json.dumps(v))
    if isinstance(v, list):  # a vector slew key (e.g. slew.sigma_BN_final)
        return [validate.number(source, where, x) for x in v]
    x = validate.number(source, where, v)
    return v if isinstance(v, int) else x  # whole numbers stay whole (slew.intervals)


def grid_values(source: str, where: str, key: Key, spec) -> list:
    if isinstance(spec, dict):
        if set(spec) != {"linspace"}:
            raise InputError(source, where, "a grid is a list of values or { linspace = [start, stop, num] }")
        ls = spec["linspace"]
        if not (isinstance(ls, list) and len(ls) == 3):
            raise InputError(source, where, "linspace = [start, stop, num]")
        start, stop = validate.number(source, where, ls[0]), validate.number(source, where, ls[1])
        num = validate.integer(source, f"{where}.linspace[2]", ls[2], 1)
        if num > MAX_CASES:
            raise InputError(source, where, f"linspace num = {num} gives {num:.3g} cases, more than the "
                                            f"{MAX_CASES:.0e} a sweep runs")
        return [float(x) for x in np.linspace(start, stop, num)]
    if not isinstance(spec, list) or not spec:
        raise InputError(source, where, "a grid is a non-empty list of values or { linspace = [...] }")
    return [_value(source, f"{where}[{j}]", key, v) for j, v in enumerate(spec)]


@dataclass(frozen=True)
class Distribution:
    kind: str  # uniform | normal | loguniform
    a: float  # low | mean | low
    b: float  # high | std | high

    def draw(self, rng: np.random.Generator) -> float:
        if self.kind == "uniform":
            return float(rng.uniform(self.a, self.b))
        if self.kind == "normal":
            return float(rng.normal(self.a, self.b))
        return float(math.exp(rng.uniform(math.log(self.a), math.log(self.b))))


def distribution(source: str, where: str, key: Key, spec) -> Distribution:
    if key.table == "vscmg" and key.name == "model":
        raise InputError(source, where, "a model name cannot be drawn at random (put it in [sweep.grid])")
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
        raise InputError(source, where, "expected { uniform = [low, high] }, { normal = [mean, std] } or "
                                        "{ loguniform = [low, high] }")
    kind, args = next(iter(spec.items()))
    names = DISTRIBUTIONS[kind]
    if not (isinstance(args, list) and len(args) == 2):
        raise InputError(source, where, f"{kind} = [{', '.join(names)}]")
    a, b = (validate.number(source, where, x) for x in args)
    if kind in ("uniform", "loguniform") and not b >= a:
        raise InputError(source, where, f"{kind} needs low <= high, got [{a}, {b}]")
    if kind == "loguniform" and not a > 0:
        raise InputError(source, where, f"loguniform needs 0 < low, got {a}")
    if kind == "normal" and b < 0:
        raise InputError(source, where, f"normal needs std >= 0, got {b}")
    return Distribution(kind, a, b)


# ---------------------------------------------------------------------------------------------------
# The sweep


def canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


@dataclass(frozen=True)
class Case:
    """One case of a sweep: its position, the values of the varied keys, and its hash."""

    index: int
    draw: int | None  # random draw number (None in a grid-only sweep)
    values: dict  # key text -> value, in the order of the sweep file (grid keys first)
    hash: str


@dataclass
class Sweep:
    source: str
    name: str
    kind: str  # "scenario" or "slew"
    base_path: Path
    base: dict  # the base file's tables
    grid: dict[Key, list]
    random: dict[Key, Distribution]
    seed: int
    N: int | None
    log_every: int
    figures: tuple[str, ...]
    reference: dict[Key, Any]
    spectrum_bins: int
    spectrum_max_hz: float | None
    summary: dict = field(default_factory=dict)

    @property
    def keys(self) -> list[Key]:
        return list(self.grid) + list(self.random)

    @property
    def n_cases(self) -> int:
        n = math.prod(len(v) for v in self.grid.values()) if self.grid else 1
        return n * (self.N if self.random else 1)

    def collect_spec(self) -> dict:
        """What a case computes besides its tables (part of the case hash)."""
        return {"kind": self.kind, "figures": list(self.figures), "log_every": self.log_every,
                "spectrum_bins": self.spectrum_bins, "spectrum_max_hz": self.spectrum_max_hz}

    def draws(self) -> list[dict]:
        """The random draws, row by row: draw i does not depend on N (a larger N extends the sweep)."""
        if not self.random:
            return [{}]
        rng = np.random.Generator(np.random.PCG64(self.seed))
        return [{k.text: d.draw(rng) for k, d in self.random.items()} for _ in range(self.N)]

    def cases(self) -> list[Case]:
        grid_keys = list(self.grid)
        combos = list(itertools.product(*(self.grid[k] for k in grid_keys))) if grid_keys else [()]
        draws = self.draws()
        out: list[Case] = []
        for combo in combos:
            for j, draw in enumerate(draws):
                values = {k.text: v for k, v in zip(grid_keys, combo)}
                values.update(draw)
                idx = len(out)
                data, ref = self.case_tables(values)
                out.append(Case(idx, j if self.random else None, values, case_hash(data, ref, self.collect_spec())))
        return out

    def case_tables(self, values: dict) -> tuple[dict, dict | None]:
        """The case's resolved tables and its reference case's (None without a reference)."""
        by_text = {k.text: k for k in self.keys}
        data = copy.deepcopy(self.base)
        # the pyramid's geometry first, so that explicit per-device keys can still override it
        order = sorted(values, key=lambda t: by_text[t].table != "pyramid")
        for t in order:
            apply(data, by_text[t], values[t])
        ref = None
        if self.reference:
            ref = copy.deepcopy(data)
            for k, v in self.reference.items():
                apply(ref, k, v)
        return data, ref


def case_hash(data: dict, ref: dict | None, collect: dict) -> str:
    h = hashlib.sha256(canonical({"data": data, "reference": ref, "collect": collect}).encode())
    return h.hexdigest()[:20]


def shape_of(data: dict) -> Shape | None:
    """The model shape that a case's tables ask for, or None if they do not say (validation will)."""
    try:
        modes = tuple(Mode(d["model"]) for d in data["vscmg"])
    except (KeyError, TypeError, ValueError):
        return None
    if not modes:
        return None
    return Shape(modes, "gravity" in data)


def check_base(source: str, base_source: str, base: dict, kind: str) -> None:
    """Validate the base file as a file of its own (a bad base would fail every case)."""
    try:
        if kind == "scenario":
            if scenario_from_dict(base, base_source).mpc is not None:
                raise InputError(base_source, "mpc", "a sweep flies scenarios open loop or through [control]; "
                                                      "an [mpc] scenario is flown by vscmg simulate (docs/mpc.md)")
        else:
            from vscmg.ocp.problem import problem_from_dict

            problem_from_dict(base, base_source)
    except InputError as exc:
        raise InputError(exc.source, exc.key, f"{exc.problem} (the base {kind} of {source})") from None


def _table(source: str, data: dict, name: str, allowed: set) -> dict:
    t = data.get(name, {})
    if not isinstance(t, dict):
        raise InputError(source, name, "must be a table")
    for k in t:
        if k not in allowed:
            raise InputError(source, f"{name}.{k}", "unknown key")
    return t


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file and its base file (every problem is an :class:`InputError`)."""
    source, data = read_toml(path)
    for k in data:
        if k not in TOP_KEYS:
            raise wrong_kind(source, data, "sweep") or InputError(source, k, "unknown key")
    kind, base_path, base = _base(source, data)
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise InputError(source, "name", "expected a string")
    grid, random, seed, N, log_every = _varied(source, _table(source, data, "sweep", SWEEP_KEYS), base, kind)
    if kind == "scenario":
        _check_base_memory(source, scenario_from_dict(base, str(base_path)), log_every, data)
    figures, reference, bins, fmax = _collect(source, _table(source, data, "collect", COLLECT_KEYS), base, kind)
    summ = _summary(source, _table(source, data, "summary", SUMMARY_KEYS), grid, random)
    return Sweep(source=source, name=name, kind=kind, base_path=base_path, base=base, grid=grid, random=random,
                 seed=seed, N=N, log_every=log_every, figures=figures, reference=reference, spectrum_bins=bins,
                 spectrum_max_hz=fmax, summary=summ)


def _base(source: str, data: dict) -> tuple[str, Path, dict]:
    """(kind: "scenario" or "slew", the base file's path, its tables), the base checked as a file."""
    if ("scenario" in data) == ("problem" in data):
        raise InputError(source, "scenario", "give exactly one of scenario = PATH or problem = PATH")
    kind = "scenario" if "scenario" in data else "slew"
    rel = data["scenario" if kind == "scenario" else "problem"]
    if not isinstance(rel, str):
        raise InputError(source, kind if kind == "scenario" else "problem", "expected a path")
    base_path = (Path(source).parent / rel)
    base_source, base = read_toml(base_path)
    if kind == "slew" and "slew" not in base:
        raise InputError(source, "problem", f"{base_source} has no [slew] table")
    if kind == "scenario" and "slew" in base:
        raise InputError(source, "scenario", f"{base_source} is a slew problem: use problem = ...")
    check_base(source, base_source, base, kind)
    return kind, base_path, base


def _check_base_memory(source: str, base, log_every: int, data: dict) -> None:
    """Every case keeps its logged run (and its reference's) in memory for its figures: the base's must fit."""
    from vscmg.sim.budget import check_logged

    collect = data.get("collect")
    reference = isinstance(collect, dict) and bool(collect.get("reference"))
    try:
        check_logged(base, log_every, copies=2 if reference else 1)
    except InputError as exc:
        raise InputError(source, "sweep.log_every", f"the base scenario: {exc.problem}") from None


def _varied(source: str, sw: dict, base: dict, kind: str):
    """The [sweep] table: (grid, random, seed, N or None, log_every)."""
    grid_t = sw.get("grid", {})
    rand_t = sw.get("random", {})
    if not isinstance(grid_t, dict) or not isinstance(rand_t, dict):
        raise InputError(source, "sweep", "grid and random must be tables")
    if not grid_t and not rand_t:
        raise InputError(source, "sweep", "nothing to vary: add [sweep.grid] or [sweep.random]")
    grid: dict[Key, list] = {}
    for t, spec in grid_t.items():
        where = f"sweep.grid.{t}"
        k = parse_key(source, where, t, base, kind)
        grid[k] = grid_values(source, where, k, spec)
    random: dict[Key, Distribution] = {}
    for t, spec in rand_t.items():
        where = f"sweep.random.{t}"
        if t in grid_t:
            raise InputError(source, where, "is also in [sweep.grid]")
        k = parse_key(source, where, t, base, kind)
        random[k] = distribution(source, where, k, spec)
    seed = validate.integer(source, "sweep.seed", sw.get("seed", 0), 0)
    N = sw.get("N")
    if random:
        if N is None:
            raise InputError(source, "sweep.N", "random draws need N, a positive integer")
        N = validate.integer(source, "sweep.N", N, 1)
    elif N is not None:
        raise InputError(source, "sweep.N", "N counts random draws, but [sweep.random] is empty")
    n_cases = math.prod(len(v) for v in grid.values()) * (N if random else 1)
    if n_cases > MAX_CASES:
        sizes = " x ".join([str(len(v)) for v in grid.values()] + ([f"N = {N}"] if random else []))
        raise InputError(source, "sweep.N" if random else "sweep.grid",
                         f"{sizes} is {n_cases:.3g} cases, more than the {MAX_CASES:.0e} a sweep runs "
                         "(each case is held in memory)")
    log_every = validate.integer(source, "sweep.log_every", sw.get("log_every", 1), 1)
    return grid, random, seed, N, log_every


def _collect(source: str, col: dict, base: dict, kind: str):
    """The [collect] table: (figures, reference case's values, spectrum bins, spectrum top or None)."""
    allowed_fig = SCENARIO_FIGURES if kind == "scenario" else SLEW_FIGURES
    figures = col.get("figures", list(("final_state", "drift") if kind == "scenario" else SLEW_FIGURES))
    if not isinstance(figures, list) or not figures:
        raise InputError(source, "collect.figures", "expected a non-empty list")
    for f in figures:
        if f not in allowed_fig:
            raise InputError(source, "collect.figures",
                             f"unknown figure {f!r} for a {kind} sweep (expected some of {', '.join(allowed_fig)})")
    ref_t = col.get("reference", {})
    if not isinstance(ref_t, dict):
        raise InputError(source, "collect.reference", "must be a table of key = value")
    if "jitter" in figures and not ref_t:
        raise InputError(source, "collect.reference", "the jitter figure needs a reference case "
                                                      "(e.g. { \"vscmg[*].U_s\" = 0.0, \"vscmg[*].U_d\" = 0.0 })")
    if ref_t and kind != "scenario":
        raise InputError(source, "collect.reference", "a reference case is for scenario sweeps")
    reference: dict[Key, Any] = {}
    for t, v in ref_t.items():
        where = f"collect.reference.{t}"
        k = parse_key(source, where, t, base, kind)
        if k.table in ("integrator", "pyramid"):
            raise InputError(source, where, "the reference case must keep the case's time grid and geometry")
        reference[k] = _value(source, where, k, v)
    bins = validate.integer(source, "collect.spectrum_bins", col.get("spectrum_bins", 128), 1, MAX_SPECTRUM_BINS)
    fmax = col.get("spectrum_max_hz")
    if fmax is not None:
        fmax = validate.number(source, "collect.spectrum_max_hz", fmax, positive=True)
    return tuple(figures), reference, bins, fmax


def _summary(source: str, summ: dict, grid: dict, random: dict) -> dict:
    """The [summary] table, checked against the varied keys."""
    all_keys = {k.text for k in list(grid) + list(random)}
    if "compare" in summ:
        if summ["compare"] not in {k.text for k in grid}:
            raise InputError(source, "summary.compare", "must name a [sweep.grid] key")
        if not random:
            raise InputError(source, "summary.compare", "pairs cases by random draw: needs [sweep.random]")
    for k in ("x", "color"):
        if k in summ and summ[k] not in all_keys:
            raise InputError(source, f"summary.{k}", f"must name a varied key, got {summ[k]!r}")
    if summ.get("plot", "auto") not in PLOT_KINDS:
        raise InputError(source, "summary.plot", f"expected one of {', '.join(PLOT_KINDS)}")
    for k in ("y",):
        if k in summ and not isinstance(summ[k], str):
            raise InputError(source, f"summary.{k}", "expected a figure (column) name")
    if "table" in summ and not (isinstance(summ["table"], list) and all(isinstance(s, str) for s in summ["table"])):
        raise InputError(source, "summary.table", "expected a list of column names")
    return summ
