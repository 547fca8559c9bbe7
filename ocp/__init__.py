"""Minimum-torque slews of a VSCMG spacecraft: the problem, its transcription, the servo replay.

    from vscmg.ocp import load_problem, MultipleShooting, replay

    problem = load_problem("examples/problems/slew_pyramid.toml")   # or SlewProblem(...) from objects
    method = MultipleShooting()                                     # multiple shooting, IPOPT
    solution = method.solve(problem)                                # builds the NLP once per shape
    again = method.solve(problem.replace(sigma_BN_final=(0.3, 0, 0)), warm_start=solution)
    flown = replay(problem, solution)                               # feedforward + servo, fine step

The problem (``vscmg.ocp.problem``) knows nothing of how it is solved; the transcription method
(``vscmg.ocp.method``, on the NLP of ``vscmg.ocp.nlp`` and the starts of ``vscmg.ocp.starts``) is
chosen at solve time, as in rockit.
"""

from .attitude import attitude_error, eigen_axis_path, shadow
from .continuation import duration_continuation, stretched
from .guess import Trajectory, eigen_axis_guess
from .problem import (NodeConstraint, SlewProblem, gimbal_torque_axes, load_problem, manipulability,
                      manipulability_bound, problem_from_dict)
from .replay import ReplayResult, ServoGains, replay
from .solution import SlewSolution
from .method import MultipleShooting, shape_key, solve_slew
from .nlp import Transcription

__all__ = ["MultipleShooting", "NodeConstraint", "ReplayResult", "ServoGains", "SlewProblem", "SlewSolution",
           "Trajectory", "Transcription", "attitude_error", "eigen_axis_guess", "eigen_axis_path",
           "gimbal_torque_axes", "load_problem", "manipulability", "manipulability_bound", "problem_from_dict",
           "replay", "shadow", "shape_key", "solve_slew", "duration_continuation", "stretched"]
