"""Output files: checked before any work, written to a temporary file and renamed into place.

Every command that writes (trajectories, slews, sweep results, plots) refuses an output location that
cannot be written before it starts (:func:`check_output_path`, :func:`check_writable`: one
:class:`~vscmg.model.validate.InputError` naming the path and the option), and never leaves a
half-written file (:func:`atomic_write`). JSON is strict: :func:`finite` turns NaN and infinities into null.
"""

from __future__ import annotations

import errno
import math
import numbers
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable

import numpy as np

from .validate import InputError

CSV_FORMAT = "%.17g"
"""Every number written to a CSV file: 17 significant digits (a double reads back bit for bit)."""

FORMATS = (".csv", ".npz")
"""The trajectory formats (``--out``)."""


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
    check_name_length(p, key)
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


def new_file_mode() -> int:
    """The mode ``open()`` gives a new file under the process's umask (``mkstemp`` makes 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


NAME_MAX = 255
"""[bytes] the longest file name of the common file systems (ext4, XFS, Btrfs, tmpfs, APFS, NTFS), used
when the file system cannot be asked (``pathconf``)."""


def name_max(folder: Path) -> int:
    """The longest file name (in bytes) the file system of ``folder`` (or its nearest existing parent) takes."""
    for up in (folder, *folder.parents):
        if up.is_dir():
            try:
                return int(os.pathconf(up, "PC_NAME_MAX"))
            except (OSError, ValueError):
                break
    return NAME_MAX


def check_name_length(p: Path, key: str, extra: str = "") -> None:
    """Refuse a file name longer than its file system takes (``extra``: a suffix of a companion file made
    beside it, e.g. a sweep's journal, that must fit too)."""
    size, limit = len(os.fsencode(p.name + extra)), name_max(p.parent if str(p.parent) else Path("."))
    if size > limit:
        what = f"with {extra!r} added (a file written beside it) it is" if extra else "it is"
        raise InputError(str(p), key, f"file name too long: {what} {size} bytes, the file system takes at most {limit}")


DISK_FULL = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})
"""What a write that does not fit raises (no space left, the quota exceeded, a file too large)."""


class WriteFailed(Exception):
    """An output could not be written whole (the disk is full): a machine fault, not bad input (the
    command line prints it in one line and exits with status 1). Nothing of it is left: the file it was
    to replace is as it was."""

    def __init__(self, path, reason: str):
        super().__init__(f"{path}: {reason}; nothing written")
        self.path = str(path)


@contextmanager
def disk_errors(path):
    """Turn a write that does not fit (:data:`DISK_FULL`) inside the block into :class:`WriteFailed`
    naming ``path`` (the output, not the temporary file the error names)."""
    try:
        yield
    except OSError as exc:
        if exc.errno not in DISK_FULL:
            raise
        raise WriteFailed(path, exc.strerror or str(exc)) from None


def free_disk(path) -> int | None:
    """Bytes free on the file system an output ``path`` goes to (None when it cannot be asked)."""
    p = Path(path)
    for up in (p.parent if str(p.parent) else Path("."), *p.parent.parents):
        if up.is_dir():
            try:
                return shutil.disk_usage(up).free
            except OSError:
                return None
    return None


def human_bytes(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"


def check_free_space(path, need: float, source: str, key: str, what: str, hint: str = "") -> None:
    """Refuse, before any work, an output of about ``need`` bytes that the disk it goes to cannot take."""
    free = free_disk(path)
    if free is not None and need > free:
        raise InputError(source, key, f"{what} is about {human_bytes(need)}, more than the {human_bytes(free)} "
                                      f"free there{hint}")


PNG_BYTES_PER_PIXEL = 0.25
"""A plot's PNG, compressed: at most 0.19 bytes a pixel measured (225 KB for a run's 1210 x 990 pixels of
20000 samples), taken as 0.25."""
VECTOR_BYTES_PER_POINT = 8.0
"""A plot's SVG or PDF: about 4 bytes per plotted point measured (1.5 MB of SVG for 380000), taken as 8."""
VECTOR_BASE_BYTES = 100e3  # axes, labels, fonts


def figure_bytes(path, figsize: tuple[float, float], dpi: float, points: float) -> float:
    """The size of a plot of ``points`` plotted points, ``figsize`` inches at ``dpi``, in ``path``'s format."""
    if Path(path).suffix.lower() == ".png":
        return PNG_BYTES_PER_PIXEL * figsize[0] * figsize[1] * dpi * dpi
    return VECTOR_BASE_BYTES + VECTOR_BYTES_PER_POINT * points


PLOT_FORMATS = (".png", ".pdf", ".svg")
PLOT_FIGSIZE = (15.0, 14.0)
"""[in] the largest of the plots' figures (a slew's is 15 wide, a closed loop's 14 high), at :data:`PLOT_DPI`."""
PLOT_DPI = 110
PLOT_POINTS = 20000 * 20
"""Plotted points when a command cannot tell: 20000 samples (the most a run's plot keeps) of 20 curves."""


def check_plot(path: str, points: float = PLOT_POINTS, key: str = "--plot") -> Path:
    """Refuse a plot before any work: an unknown format, a place that cannot be written
    (:func:`check_output_path`), or a disk without room for about :func:`figure_bytes` of it."""
    p = check_output_path(path, key, PLOT_FORMATS)
    check_free_space(p, figure_bytes(p, PLOT_FIGSIZE, PLOT_DPI, points), path, key, "the plot",
                     ": plot elsewhere, or free some space")
    return p


def atomic_write(path: Path, write) -> None:
    """Call ``write(tmp_path)`` then rename onto ``path``; a write that does not fit is
    :class:`WriteFailed` (the temporary file removed, ``path`` untouched)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", suffix=path.suffix + ".part")
    os.close(fd)
    try:
        with disk_errors(path):
            write(tmp)
        os.chmod(tmp, new_file_mode())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def save_figure(fig, path, **savefig) -> None:
    """``fig.savefig`` to ``path`` atomically (:func:`atomic_write`: whole or not at all), in the format
    its suffix names; ``fig`` is closed after, saved or not (every plot of ours is made to be saved once)."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, format=path.suffix[1:].lower(), **savefig))
    finally:
        plt.close(fig)


def write_results(path: Path, table: Callable[[], tuple[list[str], np.ndarray]],
                  arrays: Callable[[], dict[str, np.ndarray]]) -> None:
    """Results held in memory, written whole or not at all (:func:`atomic_write`): ``.csv`` is the
    header and rows ``table()`` returns; ``.npz`` holds ``arrays()`` (``np.savez``); only the one the
    suffix asks for is computed. (A run's trajectory, too long to hold, is streamed instead:
    :class:`vscmg.sim.stream.TrajectoryFile`.)"""
    if path.suffix.lower() == ".csv":
        names, rows = table()
        atomic_write(path, lambda tmp: np.savetxt(tmp, rows, delimiter=",", header=",".join(names), comments="",
                                                  fmt=CSV_FORMAT))
        return
    data = arrays()

    def w(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, **data)

    atomic_write(path, w)


def finite(obj):
    """``obj`` with every NaN or infinity replaced by None (JSON null): JSON has no NaN. numpy scalars
    become plain numbers, tuples lists."""
    if isinstance(obj, numbers.Integral) and not isinstance(obj, bool):
        return int(obj)
    if isinstance(obj, numbers.Real) and not isinstance(obj, bool):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    return obj
