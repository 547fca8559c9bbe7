"""Random states and controls for identity tests of the model's Functions."""

from __future__ import annotations

import numpy as np

from vscmg.model.layout import Layout
from vscmg.model.params import Spacecraft


def random_states(rng: np.random.Generator, sc: Spacecraft, lay: Layout, k: int, rate: float = 0.3):
    """k pairs (x, u): near the seed's orbit, MRPs inside the unit ball, body and gimbal rates of
    about ``rate`` rad/s, wheel speeds up to 500 rad/s, torques of about 0.01 N m."""
    for _ in range(k):
        x = np.concatenate([[7e6, 1e5, -2e6], rng.normal(size=3) * 7e3, rng.uniform(-0.5, 0.5, 3),
                            rng.normal(size=3) * rate, rng.uniform(-3, 3, sc.n), rng.normal(size=sc.n) * rate,
                            rng.uniform(-500, 500, sc.n), rng.uniform(-3, 3, lay.n_theta)])
        yield x, rng.normal(size=lay.nu) * 0.01
