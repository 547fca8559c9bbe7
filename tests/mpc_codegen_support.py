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
