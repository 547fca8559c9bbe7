"""Writing trajectories: CSV and NPZ, written to a temporary file and moved into place (never half-written)."""

from __future__ import annotations

import numpy as np

from vscmg.model.files import check_output_path

from .simulator import SimResult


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
