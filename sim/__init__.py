"""The simulator: fixed-step RK4 on the model's (symbolic or compiled) Functions."""

from vscmg.codegen import Backend

from .run import prepare_model, simulate
from .simulator import NonFiniteState, SimResult, Simulator

__all__ = ["Backend", "NonFiniteState", "SimResult", "Simulator", "prepare_model", "simulate"]
