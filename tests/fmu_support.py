"""Shared by the FMU tests: building FMUs once per session and driving them with fmpy's FMI 2.0 classes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vscmg.model.layout import Layout

ROOT = Path(__file__).resolve().parents[1]
GROUPS = ("r_BN_N", "v_BN_N", "sigma_BN", "omega_BN_B", "gamma", "gammaDot", "Omega")
"""The state groups Basilisk's records hold (theta is not among them)."""


def basilisk_final(path: Path) -> dict[str, np.ndarray]:
    """The final states of a ``*.bsk.json`` record beside a scenario (Basilisk 2.12.1's results)."""
    data = json.loads(path.read_text())
    return {g: np.asarray(data[g], dtype=float) for g in GROUPS}


def element_names(lay: Layout, group: str) -> list[str]:
    """FMI's 1-based names of a state group's entries (``sigma_BN[1]``...)."""
    sl = getattr(lay, group)
    return [f"{group}[{j + 1}]" for j in range(sl.stop - sl.start)] if group != "theta" else \
        [f"theta[{i + 1}]" for i in lay.shape.jitter_indices]


def relative_errors(final: dict[str, np.ndarray], ref: dict[str, np.ndarray]) -> dict[str, float]:
    """|got - want| / |want| per state group."""
    return {g: float(np.linalg.norm(final[g] - ref[g]) / np.linalg.norm(ref[g])) for g in ref}


class Instance:
    """One FMI 2.0 instance of an FMU (fmpy's FMU2Slave / FMU2Model on the extracted folder)."""

    def __init__(self, unzipped: Path, kind: str = "cs", name: str = "instance"):
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Model, FMU2Slave

        self.md = read_model_description(str(unzipped))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        cls, part = (FMU2Slave, self.md.coSimulation) if kind == "cs" else (FMU2Model, self.md.modelExchange)
        self.fmu = cls(guid=self.md.guid, unzipDirectory=str(unzipped), modelIdentifier=part.modelIdentifier,
                       instanceName=name)
        self.states = [v.name for v in self.md.modelVariables if v.derivative is None and v.causality == "local"
                       and not v.name.startswith("der(")]
        self.fmu.instantiate()

    def start(self, t0: float = 0.0, values: dict[str, float] | None = None) -> None:
        self.fmu.setupExperiment(startTime=t0)
        if values:
            self.set(values)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def set(self, values: dict[str, float]) -> None:
        self.fmu.setReal([self.vr[k] for k in values], [float(v) for v in values.values()])

    def get(self, names: list[str]) -> np.ndarray:
        return np.array(self.fmu.getReal([self.vr[k] for k in names]), dtype=float)

    def x(self) -> np.ndarray:
        return self.get(self.states)

    def group(self, lay: Layout, group: str) -> np.ndarray:
        return self.get(element_names(lay, group))

    def close(self) -> None:
        self.fmu.freeInstance()  # fmpy's freeInstance unloads the library too (once: a second dlclose of
        # the same handle would unload it under another instance of the same FMU)
