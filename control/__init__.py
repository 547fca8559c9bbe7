"""Basilisk's VSCMG flight-software chain on the model: guidance, mrpFeedback, vscmgVelocitySteering,
vscmgGimbalRateServo (CasADi Functions), and one closed-loop FSW period (docs/control.md).

Layering: this package imports only ``vscmg.model``.
"""

from .chain import LOG_NAMES, ChainNumbers, chain_numbers, fsw_chain, period_function
from .laws import gimbal_rate_servo, guidance, mrp_feedback, sub_mrp, velocity_steering
from .schedule import Tick, ticks

__all__ = ["LOG_NAMES", "ChainNumbers", "Tick", "chain_numbers", "fsw_chain", "gimbal_rate_servo", "guidance",
           "mrp_feedback", "period_function", "sub_mrp", "ticks", "velocity_steering"]
