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
    """Refuse an output path before any work is done: unknown suffix, or a place that cannot be written."""
    p = Path(path)
    if p.suffix.lower() not in formats:
        raise InputError(path, key, f"unknown format {p.suffix or '(none)'!r} (expected {', '.join(formats)})")
    check_writable(p, key)
    return p


def check_writable(p: Path, key: str) -> None:
    """Refuse an output file that cannot be written: a folder, a path through a file, a missing or
    read-only folder. The folder is probed by creating (and removing) a temporary file in it, which is
    what writing the output will do."""
    path = str(p)
    if p.is_dir():
        raise InputError(path, key, "is a folder: give a file name")
    parent = p.parent if str(p.parent) else Path(".")
    for up in (parent, *parent.parents):
        if up.exists():
            if not up.is_dir():
                raise InputError(path, key, f"{str(up)!r} is a file, not a folder")
            break
    if not parent.exists():
        raise InputError(path, key, f"folder {str(parent)!r} does not exist")
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=".vscmg-probe-")
    except OSError as exc:
        raise InputError(path, key, f"cannot write in folder {str(parent)!r} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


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
