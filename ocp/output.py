"""Writing a solved slew: CSV (the nodes) or NPZ (the nodes and the replay), never half-written; reading
its nodes back (:func:`read_nodes`: the onboard MPC's first plan, docs/mpc.md)."""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vscmg.model.files import check_output_path, write_results

from .replay import ReplayResult
from .solution import SlewSolution


def node_table(sol: SlewSolution) -> tuple[list[str], np.ndarray]:
    """t, every state entry, the torques of the interval starting at the node (NaN at the last node),
    and the manipulability det(A A^T)."""
    lay = sol.layout
    u = np.vstack([sol.u, np.full((1, lay.nu), np.nan)])
    names = ["t"] + lay.state_names() + lay.control_names() + ["manipulability"]
    return names, np.hstack([sol.t[:, None], sol.x, u, sol.manipulability()[:, None]])


def write_solution(sol: SlewSolution, path: str, replayed: ReplayResult | None = None) -> None:
    p = check_output_path(path)

    def arrays() -> dict:
        out = {"t": sol.t, "x": sol.x, "u": sol.u, "state_names": np.array(sol.layout.state_names()),
               "control_names": np.array(sol.layout.control_names()), "manipulability": sol.manipulability(),
               "summary": np.array(json.dumps(sol.summary()))}
        if replayed is not None:
            out.update(replay_t=replayed.t, replay_x=replayed.x, replay_x_ref=replayed.x_ref,
                       replay_u_ff=replayed.u_ff, replay_u_fb=replayed.u_fb,
                       replay_state_names=np.array(replayed.layout.state_names()),
                       replay_summary=np.array(json.dumps(replayed.summary())))
        return out

    write_results(p, lambda: node_table(sol), arrays)


MAX_SOLUTION_BYTES = 256 * 2**20
"""The largest solution file :func:`read_nodes` reads (a slew of 100 000 intervals of 18 states is 30 MB)."""


@dataclass(frozen=True)
class NodeTable:
    """The nodes of a slew solution read back from a ``vscmg slew --out`` file: t (N + 1,), x (N + 1, nx)
    in the layout ``state_names`` names, u (N, nu) held over each interval, ``control_names``."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]


def read_nodes(path: str | Path) -> NodeTable:
    """The nodes of the solution file ``path`` that :func:`write_solution` wrote (``.npz``: the arrays
    ``t``, ``x``, ``u``, ``state_names``, ``control_names``; ``.csv``: :func:`node_table`'s columns). A
    file that is not one raises ValueError saying why, in words for a one-line message."""
    p = Path(path)
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise ValueError(f"cannot be read ({exc.strerror or exc})") from None
    if size > MAX_SOLUTION_BYTES:
        raise ValueError(f"is larger than {MAX_SOLUTION_BYTES // 2**20} MB: not a slew solution")
    if p.suffix.lower() == ".npz":
        table = _read_npz(p)
    elif p.suffix.lower() == ".csv":
        table = _read_csv(p)
    else:
        raise ValueError("is neither .npz nor .csv (the files vscmg slew --out writes)")
    N = table.u.shape[0]
    if N < 1 or table.t.shape != (N + 1,) or table.x.shape != (N + 1, len(table.state_names)) \
            or table.u.shape[1] != len(table.control_names):
        raise ValueError(f"holds t {table.t.shape}, x {table.x.shape} and u {table.u.shape}, not the nodes and "
                         f"intervals of one slew")
    for name, v in (("t", table.t), ("x", table.x), ("u", table.u)):
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name} holds a NaN or an infinity")
    if not np.all(np.diff(table.t) > 0):
        raise ValueError("its node times do not increase")
    return table


def _read_npz(p: Path) -> NodeTable:
    keys = ("t", "x", "u", "state_names", "control_names")
    try:
        with np.load(p, allow_pickle=False) as z:
            arrays = {k: z[k] for k in keys if k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"is not a readable .npz ({type(exc).__name__}: {exc})") from None
    except AttributeError:  # a plain .npy array saved under the name, not an archive
        raise ValueError("is a single array, not the archive vscmg slew --out writes") from None
    missing = [k for k in keys if k not in arrays]
    if missing:
        raise ValueError(f"has no {', '.join(missing)}: not a vscmg slew --out file")
    try:
        t, x, u = (np.array(arrays[k], dtype=float) for k in ("t", "x", "u"))
    except (TypeError, ValueError):
        raise ValueError("its t, x or u are not numbers") from None
    states, controls = (tuple(str(v) for v in np.ravel(arrays[k])) for k in ("state_names", "control_names"))
    return NodeTable(np.ravel(t), np.atleast_2d(x), np.atleast_2d(u), states, controls)


def _read_csv(p: Path) -> NodeTable:
    try:
        with open(p, encoding="utf-8") as fh:
            header = fh.readline().strip().split(",")
            rows = np.loadtxt(fh, delimiter=",", ndmin=2)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"is not a readable CSV of numbers ({exc})") from None
    if header[:1] != ["t"] or header[-1:] != ["manipulability"] or rows.shape[1] != len(header):
        raise ValueError("is not the node table vscmg slew --out writes (columns t, the states, the torques, "
                         "manipulability)")
    controls = [i for i, h in enumerate(header) if h.startswith(("u_g[", "u_s["))]
    if not controls:
        raise ValueError("has no torque columns (u_g[i], u_s[i])")
    states = list(range(1, controls[0]))
    u = rows[:-1, controls]
    if not np.all(np.isnan(rows[-1, controls])):
        raise ValueError("its last node holds torques: not the node table vscmg slew --out writes")
    return NodeTable(rows[:, 0], rows[:, states], u, tuple(header[i] for i in states),
                     tuple(header[i] for i in controls))
