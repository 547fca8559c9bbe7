"""Sweep results: one row per case, written as Parquet or CSV (atomically), plus an append-only journal.

While a sweep runs, every finished case is appended to ``RESULTS.<suffix>.journal.jsonl`` (one JSON
object a line, flushed), so a sweep stopped in any way loses no finished case: the next run with the
same ``--out`` reads the results file and the journal, and skips the cases whose hash it finds there.
At the end the table is written to a temporary file and moved onto ``RESULTS`` and the journal removed.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

from vscmg.model.validate import InputError
from vscmg.model.files import atomic_write, check_name_length, check_writable, disk_errors, new_file_mode

FORMATS = (".parquet", ".csv")
BASE_COLUMNS = ("case", "case_hash", "draw", "status", "error")
INT_COLUMNS = ("case", "draw")


def check_results_path(path: str) -> Path:
    p = Path(path)
    if p.suffix.lower() not in FORMATS:
        raise InputError(path, "--out", f"unknown format {p.suffix or '(none)'!r} (expected .parquet or .csv)")
    check_writable(p, "--out")
    check_name_length(p, "--out", JOURNAL_SUFFIX)
    if p.suffix.lower() == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise InputError(path, "--out", "Parquet needs pyarrow (pip install pyarrow), or write .csv") from None
    return p


JOURNAL_SUFFIX = ".journal.jsonl"
"""Added to the results file's name to name its journal (written beside it while the sweep runs)."""


def journal_path(path: Path) -> Path:
    return path.with_name(path.name + JOURNAL_SUFFIX)


def columns_of(rows: list[dict], key_columns: list[str], meta: tuple[str, ...]) -> list[str]:
    cols = list(BASE_COLUMNS) + [k for k in key_columns if k not in BASE_COLUMNS]
    seen = set(cols) | set(meta)
    for r in rows:
        for k in r:
            if k not in seen:
                cols.append(k)
                seen.add(k)
    return cols + [m for m in meta if any(m in r for r in rows)]


def _is_list_col(values) -> bool:
    return any(isinstance(v, (list, tuple)) for v in values)


def _arrow_table(rows: list[dict], cols: list[str]):
    import pyarrow as pa

    arrays = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        if c in INT_COLUMNS:
            arrays[c] = pa.array(vals, type=pa.int64())
        elif any(isinstance(v, str) for v in vals):
            arrays[c] = pa.array([None if v is None else str(v) for v in vals], type=pa.string())
        elif _is_list_col(vals):
            arrays[c] = pa.array([None if v is None else [float(x) for x in v] for v in vals],
                                 type=pa.list_(pa.float64()))
        else:
            arrays[c] = pa.array([None if v is None else float(v) for v in vals], type=pa.float64())
    return pa.table(arrays)


def _csv_cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)  # shortest round-trip text
    if isinstance(v, (list, tuple)):
        return json.dumps(list(v))
    return str(v)


def write_results(rows: list[dict], path: Path, key_columns: list[str], meta: tuple[str, ...]) -> None:
    cols = columns_of(rows, key_columns, meta)
    mode = new_file_mode()  # the temporary file is 0600: give the result a plain file's mode
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        table = _arrow_table(rows, cols)

        def w(tmp):
            pq.write_table(table, tmp)
            os.chmod(tmp, mode)
    else:
        def w(tmp):
            with open(tmp, "w", newline="") as fh:
                wr = csv.writer(fh)
                wr.writerow(cols)
                for r in rows:
                    wr.writerow([_csv_cell(r.get(c)) for c in cols])
            os.chmod(tmp, mode)
    atomic_write(path, w)


def _parse_cell(col: str, s: str):
    if s == "":
        return None
    if col in INT_COLUMNS:
        return int(s)
    if col in ("case_hash", "status", "error", "worker"):
        return s
    if s.startswith("["):
        try:
            return json.loads(s)
        except ValueError:
            return s
    try:
        return float(s)
    except ValueError:
        return s


def read_results(path: Path) -> list[dict]:
    """Rows of a results file (Parquet or CSV); missing values are None. A file that is not one (what a
    resume would overwrite) is an :class:`InputError` naming it: nothing is run, nothing written."""
    try:
        rows = _read_rows(path)
    except (OSError, ValueError, csv.Error) as exc:  # pyarrow's ArrowInvalid is a ValueError
        what = "Parquet" if path.suffix.lower() == ".parquet" else "CSV"
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(str(path), "--out", f"exists but cannot be read as a {what} results table to resume "
                                             f"({first}): move it away or choose another --out") from None
    out = []
    for r in rows:
        out.append({k: v for k, v in r.items() if v is not None})
    return out


def _read_rows(path: Path) -> list[dict]:
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pylist()
    with open(path, newline="") as fh:
        rd = csv.reader(fh)
        header = next(rd, None)
        if header is None:
            return []
        return [{c: _parse_cell(c, s) for c, s in zip(header, line)} for line in rd]


def read_journal(path: Path) -> list[dict]:
    """Rows of a journal; a torn last line (a run killed mid-write) is ignored."""
    if not path.exists():
        return []
    out = []
    with open(path) as fh:
        for line in fh:
            line = line.strip()
            if not line:
                continue
            try:
                out.append(json.loads(line))
            except ValueError:
                continue
    return out


class Journal:
    def __init__(self, path: Path):
        self.path = path
        self.fh = None

    def append(self, row: dict) -> None:
        with disk_errors(self.path):  # a full disk: one line (a torn last line is ignored on resume)
            if self.fh is None:
                self.fh = open(self.path, "a")
            self.fh.write(json.dumps(row) + "\n")
            self.fh.flush()

    def close(self, remove: bool = False) -> None:
        if self.fh is not None:
            self.fh.close()
            self.fh = None
        if remove and self.path.exists():
            os.unlink(self.path)
