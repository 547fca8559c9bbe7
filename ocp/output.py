"""Writing a solved slew: CSV (the nodes) or NPZ (the nodes and the replay), never half-written."""

from __future__ import annotations

import json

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
