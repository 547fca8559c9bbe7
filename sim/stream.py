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

A run may carry more (:class:`Extra`: the closed loop's commands held from each sample, and every FSW
call's outputs): a member of one row per sample is also columns of the ``.csv``, after the energy
figures; a member of other rows (one per FSW call) is in the ``.npz`` only. The open and the closed
loop write through this one class.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vscmg.model.energy import ENERGY_COLUMNS, ENERGY_NAMES
from vscmg.model.files import CSV_FORMAT, disk_errors, new_file_mode
from vscmg.model.layout import Layout

from .simulator import Block, column_names, table


@dataclass(frozen=True)
class Extra:
    """An array a trajectory carries beside t, x and the energy figures: ``name`` in the .npz, ``rows``
    rows of shape ``row`` (() for a vector of ``rows`` numbers). ``columns``: its names in the .csv, one
    per value of a row, when it has one row per sample; empty for a member of the .npz only."""

    name: str
    rows: int
    row: tuple[int, ...] = ()
    columns: tuple[str, ...] = ()


class TrajectoryFile:
    """Write ``n_samples`` logged samples of a ``layout`` state to ``path`` (.csv or .npz), streamed;
    ``extras``: what else it carries, in this order after the energy figures."""

    def __init__(self, path: str | os.PathLike, layout: Layout, n_samples: int, extras: tuple[Extra, ...] = ()):
        self.path = Path(path)
        self.layout, self.n_samples = layout, n_samples
        self.kind = self.path.suffix.lower()
        if self.kind not in (".csv", ".npz"):
            raise ValueError(f"{path}: unknown trajectory format {self.kind!r}")
        for e in extras:
            if e.columns and (e.rows != n_samples or len(e.columns) != int(np.prod(e.row))):
                raise ValueError(f"{path}: extra {e.name!r}: columns need one row per sample and one name per value")
        self.extras = {e.name: e for e in extras}
        self.written = 0
        self._rows_written = dict.fromkeys(self.extras, 0)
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
            extra = [c for e in self.extras.values() for c in e.columns]
            fh.write(",".join(column_names(self.layout) + extra) + "\n")
            self._files["csv"] = fh
        else:
            nx = self.layout.nx
            shapes = {"t": (self.n_samples,), "x": (self.n_samples, nx)}
            for k in ENERGY_NAMES:
                c = ENERGY_COLUMNS[k]
                shapes[k] = (self.n_samples,) if c.stop - c.start == 1 else (self.n_samples, c.stop - c.start)
            shapes.update({e.name: (e.rows, *e.row) for e in self.extras.values()})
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
    def write(self, blk: Block, columns: dict[str, np.ndarray] | None = None) -> None:
        """Append one block of samples, with the rows of every extra that has columns (``columns``: name
        -> its rows for these samples). A disk that fills: :class:`~vscmg.model.files.WriteFailed`."""
        with disk_errors(self.path):
            self._write(blk, columns or {})

    def _write(self, blk: Block, columns: dict[str, np.ndarray]) -> None:
        n = len(blk.t)
        if self.written + n > self.n_samples:
            raise ValueError(f"{self.path}: more than the {self.n_samples} samples announced")
        per_sample = [e.name for e in self.extras.values() if e.columns]
        if sorted(columns) != sorted(per_sample):
            raise ValueError(f"{self.path}: a block carries {sorted(columns)}, the file {sorted(per_sample)}")
        if self.kind == ".csv":
            cols = [table(blk.t, blk.x, blk.energy)] + [np.reshape(columns[k], (n, -1)) for k in per_sample]
            np.savetxt(self._files["csv"], np.hstack(cols), delimiter=",", fmt=CSV_FORMAT)
        else:
            self._files["t"].write(np.ascontiguousarray(blk.t, dtype=float).tobytes())
            self._files["x"].write(np.ascontiguousarray(blk.x, dtype=float).tobytes())
            for k in ENERGY_NAMES:
                self._files[k].write(np.ascontiguousarray(blk.E[:, ENERGY_COLUMNS[k]], dtype=float).tobytes())
        for k in per_sample:
            self._append(k, columns[k])
        self.written += n

    def append(self, name: str, rows: np.ndarray) -> None:
        """Append rows to the extra ``name`` that has no columns (the .npz's only; a .csv ignores it)."""
        if self.extras[name].columns:
            raise ValueError(f"{self.path}: {name!r} is written with the samples (write)")
        with disk_errors(self.path):
            self._append(name, rows)

    def _append(self, name: str, rows: np.ndarray) -> None:
        e = self.extras[name]
        rows = np.ascontiguousarray(rows, dtype=float).reshape(-1, *e.row)
        if self._rows_written[name] + len(rows) > e.rows:
            raise ValueError(f"{self.path}: more than the {e.rows} rows of {name!r} announced")
        if self.kind == ".npz":
            self._files[name].write(rows.tobytes())
        self._rows_written[name] += len(rows)

    def commit(self) -> None:
        """Move the complete file into place (all announced samples must have been written)."""
        with disk_errors(self.path):
            self._commit()

    def _commit(self) -> None:
        if self.written != self.n_samples:
            raise ValueError(f"{self.path}: {self.written} samples written, {self.n_samples} announced")
        for k, e in self.extras.items():
            if self._rows_written[k] != e.rows:
                raise ValueError(f"{self.path}: {self._rows_written[k]} rows of {k!r} written, {e.rows} announced")
        self._close()
        assert self._tmp_dir is not None
        if self.kind == ".csv":
            out = self._tmp_dir / "data.csv"
        else:
            out = self._tmp_dir / "data.npz"
            names = np.array(self.layout.state_names())
            with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
                for k in ("t", "x", "state_names", *ENERGY_NAMES, *self.extras):
                    with zf.open(f"{k}.npy", "w", force_zip64=True) as dst:
                        if k == "state_names":
                            np.lib.format.write_array(dst, names, allow_pickle=False)
                        else:
                            with open(self._tmp_dir / f"{k}.npy", "rb") as src:
                                shutil.copyfileobj(src, dst, 1 << 20)
        os.chmod(out, new_file_mode())
        os.replace(out, self.path)
