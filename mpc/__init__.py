"""Onboard nonlinear MPC of VSCMG slews (docs/mpc.md): the slew's problem re-solved in flight
(:class:`MpcFunctions`: the stages, the real-time SQP step, the warm-up) on a Riccati interior-point QP
(:mod:`vscmg.mpc.qp`), and the closed loop through it (:func:`simulate_mpc`)."""

from .loop import MpcLoop, MpcResult, simulate_mpc
from .nlp import STATUS, MpcFunctions

__all__ = ["MpcFunctions", "MpcLoop", "MpcResult", "STATUS", "simulate_mpc"]
