"""Shared by the MPC's codegen tests: a small MPC scenario (the reference pyramid slew of
examples/mpc/pyramid_slew60_receding.toml with a short horizon, one RK4 step per interval and a few QP
iterations, so that its C compiles in seconds) written to a temporary folder."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECEDING = ROOT / "examples" / "mpc" / "pyramid_slew60_receding.toml"
SHRINKING = ROOT / "examples" / "mpc" / "pyramid_slew60_shrinking.toml"

SMALL = {"intervals": "5", "steps_per_interval": "1", "hold_intervals": "2"}
EXTRA = "qp_iterations = 4\nwarmup_iterations = 3\n"


def small_scenario(folder: Path, source: Path = RECEDING, duration: float = 1.0, name: str = "small.toml") -> Path:
    """``source`` with a 5-interval horizon (a shrinking one held 2 intervals ahead at its end), 1 RK4
    step per interval, 4 QP iterations, 3 warm-up iterations and ``duration`` seconds, written to
    ``folder/name``."""
    lines = []
    for line in source.read_text().splitlines():
        key = line.split("=")[0].strip()
        if key in SMALL:
            line = f"{key} = {SMALL[key]}"
        elif key == "duration":
            line = f"duration = {duration}"
        elif key in ("qp_iterations", "warmup_iterations"):
            continue
        lines.append(line)
        if line.strip() == "[mpc]":
            lines.append(EXTRA.rstrip("\n"))
    path = Path(folder) / name
    path.write_text("\n".join(lines) + "\n")
    return path


PLAN_SLEW_DEG = 2.0


def plan_scenario_text(folder: Path, hessian: str, warm_start: str) -> str:
    """The MPC scenario of the ground plan's tests (tests/test_mpc_codegen_plan.py): the small shrinking
    MPC of :func:`small_scenario` on a 2 deg slew about b1 in 5 periods of 0.4 s, sampled synchronously,
    flown 2 s, with this Hessian and ``warm_start`` (TOML text: '"slew"', '"plan.npz"', '"warm-up"')."""
    import math

    from toml_edit import edit

    text = small_scenario(folder, SHRINKING, duration=2.0, name="probe.toml").read_text()
    text = edit(text, "mpc", "sigma_RN", f"[{math.tan(math.radians(PLAN_SLEW_DEG) / 4)!r}, 0.0, 0.0]")
    text = edit(edit(text, "mpc", "period", "0.4"), "mpc", "sampling", '"synchronous"')
    return edit(edit(text, "mpc", "hessian", f'"{hessian}"'), "mpc", "warm_start", warm_start)


def build_mpc_c(scn: Path, base: Path, calls: int, opt: str = "-O1") -> tuple[Path, str]:
    """``vscmg codegen`` of the MPC scenario ``scn`` into ``base/gen``, the example's ``make mpc`` at ``opt``
    (its objects in ``gen/build``) and the harness tests/c/mpc_harness.c linked to them
    (``base/mpc_harness``, ``calls`` calls), run: (the generated folder, the harness's output)."""
    import subprocess

    from vscmg.cli.main import main
    from vscmg.codegen.build import find_compiler

    from codegen_support import EXAMPLE_DIR, STRICT, run_checked

    gen = base / "gen"
    assert main(["codegen", str(scn), "-o", str(gen), "--no-jacobians"]) == 0
    build = gen / "build"
    run_checked(["make", "-s", "-j2", "-C", str(EXAMPLE_DIR), "mpc", f"GEN={gen}", f"BUILD={build}", f"OPT={opt}",
                 f"CC={find_compiler()}"])
    harness = base / "mpc_harness"
    run_checked([find_compiler(), *STRICT, opt, f"-I{gen}", f"-DCALLS={calls}", str(ROOT / "tests" / "c" / "mpc_harness.c"),
                 *(str(build / f"{o}.o") for o in ("vscmg", "vscmg_api", "vscmg_mpc", "vscmg_api_mpc")), "-o",
                 str(harness), "-lm"])
    res = subprocess.run([str(harness)], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    return gen, res.stdout


def parse_harness(text: str) -> dict:
    """The harness's "name = numbers" lines as numpy arrays."""
    import numpy as np

    out = {}
    for line in text.splitlines():
        key, sep, vals = line.partition(" = ")
        if sep:
            out[key] = np.array([float(v) for v in vals.split()])
    return out


def assert_close(got, want, what: str, tol: float) -> None:
    """|got - want| <= tol times want's largest entry (want column-major, as CasADi gives matrices)."""
    import numpy as np

    want = np.asarray(want, dtype=float).ravel(order="F")
    got = np.asarray(got, dtype=float).ravel()
    assert got.size == want.size, f"{what}: {got.size} numbers, expected {want.size}"
    scale = max(float(np.abs(want).max()), 1e-300)
    err = float(np.abs(got - want).max())
    assert err <= tol * scale, f"{what}: {err:.3e} of {scale:.3e}"


def assert_clean_object(path: Path) -> None:
    """The checks of the model's objects (tests/test_codegen_generate.py) on an MPC object: no allocation
    or I/O function referred to, no writable symbol, .data and .bss empty."""
    import subprocess

    from test_codegen_generate import ALLOCATION, _symbols

    syms = _symbols(path)
    assert not {n for n, k in syms if k == "U"} & (ALLOCATION | {"printf", "fprintf", "puts", "fopen", "fwrite"})
    assert [(n, k) for n, k in syms if k in "DdBbCGgSsVv"] == []
    sections = subprocess.run(["size", "-A", str(path)], capture_output=True, text=True, check=True).stdout
    sizes = {p[0]: int(p[1]) for p in (ln.split() for ln in sections.splitlines()) if len(p) >= 2 and p[1].isdigit()}
    assert sizes.get(".data", 0) == 0 and sizes.get(".bss", 0) == 0
