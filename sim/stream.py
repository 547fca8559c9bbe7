"""A trajectory streamed to a file block by block: memory bounded by one block, whatever the duration.

:class:`TrajectoryFile` takes the simulator's blocks (:meth:`vscmg.sim.simulator.Simulator.blocks`) and
appends them to a temporary file beside the target, moved into place by :meth:`TrajectoryFile.commit`;
anything that leaves the ``with`` block without a commit (an error, a non-finite state, SIGINT)
removes the temporary file, so the target is either the whole trajectory or untouched.

* ``.csv``: a header line, then one line per sample (``t``, every state entry, every energy
  component, 17 significant digits), appended block by block.
* ``.npz``: numpy's zip of ``t``, ``x``, ``state_names`` and the four energy figures (stored, not
  compressed, as ``np.savez`` writes it). The number of samples is known before the run, so each
  member is a ``.npy`` file whose header is written first and whose rows are appended block by block
  (one temporary file per member, zipped into the target at the end with a bounded copy).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from vscmg.model.energy import ENERGY_COLUMNS, ENERGY_NAMES
from vscmg.model.files import CSV_FORMAT, disk_errors, new_file_mode
from vscmg.model.layout import Layout

from .simulator import Block, column_names, table


class TrajectoryFile:
    """Write ``n_samples`` logged samples of a ``layout`` state to ``path`` (.csv or .npz), streamed."""

    def __init__(self, path: str | os.PathLike, layout: Layout, n_samples: int):
        self.path = Path(path)
        self.layout, self.n_samples = layout, n_samples
        self.kind = self.path.suffix.lower()
        if self.kind not in (".csv", ".npz"):
            raise ValueError(f"{path}: unknown trajectory format {self.kind!r}")
        self.written = 0
        self._tmp_dir: Path | None = None
        self._files: dict[str, object] = {}

    # -- context --------------------------------------------------------------------------------
    def __enter__(self) -> "TrajectoryFile":
        try:
            with disk_errors(self.path):
                return self._enter()
        except BaseException:
            self.__exit__(None, None, None)
            raise

    def _enter(self) -> "TrajectoryFile":
        parent = self.path.parent if str(self.path.parent) else Path(".")
        self._tmp_dir = Path(tempfile.mkdtemp(prefix=".vscmg-out-", suffix=".part", dir=parent))
        if self.kind == ".csv":
            fh = open(self._tmp_dir / "data.csv", "w", newline="")
            fh.write(",".join(column_names(self.layout)) + "\n")
            self._files["csv"] = fh
        else:
            nx = self.layout.nx
            shapes = {"t": (self.n_samples,), "x": (self.n_samples, nx)}
            for k in ENERGY_NAMES:
                c = ENERGY_COLUMNS[k]
                shapes[k] = (self.n_samples,) if c.stop - c.start == 1 else (self.n_samples, c.stop - c.start)
            for k, shape in shapes.items():
                fh = open(self._tmp_dir / f"{k}.npy", "wb")
                np.lib.format.write_array_header_1_0(
                    fh, {"descr": np.lib.format.dtype_to_descr(np.dtype(float)), "fortran_order": False,
                         "shape": shape})
                self._files[k] = fh
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self._close()
        except OSError:  # flushing onto a full disk what is being thrown away
            pass
        if self._tmp_dir is not None:
            shutil.rmtree(self._tmp_dir, ignore_errors=True)
            self._tmp_dir = None

    def _close(self) -> None:
        files, self._files = list(self._files.values()), {}
        failed = None
        for fh in files:  # every one closed, even when one's flush fails
            try:
                fh.close()
            except OSError as exc:
                failed = failed or exc
        if failed is not None:
            raise failed

    # -- writing --------------------------------------------------------------------------------
    def write(self, blk: Block) -> None:
        """Append one block of samples (a disk that fills: :class:`~vscmg.model.files.WriteFailed`)."""
        with disk_errors(self.path):
            self._write(blk)

    def _write(self, blk: Block) -> None:
        n = len(blk.t)
        if self.written + n > self.n_samples:
            raise ValueError(f"{self.path}: more than the {self.n_samples} samples announced")
        if self.kind == ".csv":
            np.savetxt(self._files["csv"], table(blk.t, blk.x, blk.energy), delimiter=",", fmt=CSV_FORMAT)
        else:
            self._files["t"].write(np.ascontiguousarray(blk.t, dtype=float).tobytes())
            self._files["x"].write(np.ascontiguousarray(blk.x, dtype=float).tobytes())
            for k in ENERGY_NAMES:
                self._files[k].write(np.ascontiguousarray(blk.E[:, ENERGY_COLUMNS[k]], dtype=float).tobytes())
        self.written += n

    def commit(self) -> None:
        """Move the complete file into place (all announced samples must have been written)."""
        with disk_errors(self.path):
            self._commit()

    def _commit(self) -> None:
        if self.written != self.n_samples:
            raise ValueError(f"{self.path}: {self.written} samples written, {self.n_samples} announced")
        self._close()
        assert self._tmp_dir is not None
        if self.kind == ".csv":
            out = self._tmp_dir / "data.csv"
        else:
            out = self._tmp_dir / "data.npz"
            names = np.array(self.layout.state_names())
            with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
                for k in ("t", "x", "state_names", *ENERGY_NAMES):
                    with zf.open(f"{k}.npy", "w", force_zip64=True) as dst:
                        if k == "state_names":
                            np.lib.format.write_array(dst, names, allow_pickle=False)
                        else:
                            with open(self._tmp_dir / f"{k}.npy", "rb") as src:
                                shutil.copyfileobj(src, dst, 1 << 20)
        os.chmod(out, new_file_mode())
        os.replace(out, self.path)
