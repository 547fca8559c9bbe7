"""The simulator: fixed-step RK4 on the model's (symbolic or compiled) Functions."""

from .run import Backend, prepare_model, simulate
from .simulator import SimResult, Simulator

__all__ = ["Backend", "SimResult", "Simulator", "prepare_model", "simulate"]
