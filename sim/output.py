"""Writing trajectories: CSV and NPZ, written to a temporary file and moved into place (never half-written)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from vscmg.model.scenario import InputError

from .simulator import SimResult

FORMATS = (".csv", ".npz")


def check_output_path(path: str, key: str = "--out", formats: tuple[str, ...] = FORMATS) -> Path:
    """Refuse an output path before any work is done: unknown suffix or missing folder."""
    p = Path(path)
    if p.suffix.lower() not in formats:
        raise InputError(path, key, f"unknown format {p.suffix or '(none)'!r} (expected {', '.join(formats)})")
    if not p.parent.exists() if str(p.parent) else False:
        raise InputError(path, key, f"folder {str(p.parent)!r} does not exist")
    return p


def atomic_write(path: Path, write) -> None:
    """Call ``write(tmp_path)`` then rename onto ``path``."""
    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", suffix=path.suffix + ".part")
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600: give the file the mode open() would
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_trajectory(res: SimResult, path: str) -> None:
    """Write a simulation result's samples to ``path`` (.csv or .npz), as the streamed file of a run."""
    from .simulator import ENERGY_COLUMNS, N_FIGURES, Block
    from .stream import TrajectoryFile

    p = check_output_path(path)
    E = np.empty((len(res.t), N_FIGURES))
    for k, c in ENERGY_COLUMNS.items():
        E[:, c] = np.asarray(res.energy[k]).reshape(len(res.t), -1)
    with TrajectoryFile(p, res.layout, len(res.t)) as out:
        out.write(Block(res.t, res.x, E))
        out.commit()
