"""The spacecraft the checks run on (``vscmg verify``'s default models).

* ``seed3`` - the seed's three-device spacecraft (``model.library.seed_spacecraft``: the numbers of
  ``examples/scenarios/jitter_fully_coupled_gravity.toml``), with gravity, in whichever mode a check
  needs (every device in the same mode, or mixed).
* ``randomN`` - a random spacecraft with N devices (``model.library.random_spacecraft`` with a fixed
  seed: random right-handed gimbal frames, positions, inertias, imbalances), without gravity unless a
  check asks for it. The same seed gives the same numbers in every mode.

The checks sample their random points *around* a subject's numbers (``verify.sampling``), so a
subject fixes the number of devices, the gravity flag and the scale of the numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vscmg.model.library import random_spacecraft, seed_spacecraft
from vscmg.model.params import Mode, Spacecraft

RANDOM_SEED = 20240605
MIXED = (Mode.BALANCED, Mode.JITTER_SIMPLE, Mode.JITTER_FULLY_COUPLED)


@dataclass(frozen=True)
class Subject:
    name: str
    kind: str  # "seed" | "random"
    n: int
    gravity: bool

    def spacecraft(self, modes: Mode | tuple[Mode, ...], gravity: bool | None = None) -> Spacecraft:
        g = self.gravity if gravity is None else gravity
        if isinstance(modes, Mode):
            modes = (modes,) * self.n
        if self.kind == "seed":
            return seed_spacecraft(modes, gravity=g)
        return random_spacecraft(np.random.default_rng(RANDOM_SEED), self.n, modes, gravity=g)

    def mixed_modes(self) -> tuple[Mode, ...]:
        """Every mode at least once when n >= 3 (cycling balanced, simple jitter, fully coupled)."""
        return tuple(MIXED[i % 3] for i in range(self.n))


def seed_subject() -> Subject:
    return Subject("seed3", "seed", 3, True)


def random_subject(n: int) -> Subject:
    if n < 1:
        raise ValueError("a spacecraft needs at least one device")
    return Subject(f"random{n}", "random", n, False)


def default_subjects(n_random: int = 4) -> list[Subject]:
    return [seed_subject(), random_subject(n_random)]
