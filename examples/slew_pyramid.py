"""Solve the reference slew (60 deg about b1 in 20 s, 4-VSCMG pyramid), reuse the NLP for a second
target, and fly the optimum through the servo replay.

    python examples/slew_pyramid.py [OUT_DIR]

The first run compiles the slew's interval functions once (cached under $VSCMG_CACHE_DIR or
~/.cache/vscmg); -O1 keeps that short, -O2 (the command line's default) solves a little faster.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from vscmg.ocp import MultipleShooting, load_problem, manipulability_bound, replay
from vscmg.ocp.plot import plot_slew

HERE = Path(__file__).resolve().parent

problem = load_problem(HERE / "problems" / "slew_pyramid.toml")
method = MultipleShooting(opt="-O1")  # the transcription: chosen apart from the problem
solution = method.solve(problem)
print(f"status: {solution.status} in {solution.iterations} iterations, {solution.solve_s:.2f} s")
print(f"objective: {solution.objective:.10g} N^2 m^2 s")
print(f"final attitude error: {solution.final_attitude_error():.2e} rad")
print(f"largest constraint violation: {solution.max_violation()[1]:.2e}")
print(f"smallest manipulability det(A A^T): {solution.manipulability().min():.2e} (the optimum passes a singularity)")

# The slew is not convex: a multi-start from guesses of other kinds (steered gimbals, other profiles)
best = method.solve(problem, starts=4)
print(f"multi-start: {best.objective:.10g} N^2 m^2 s from the {best.guess} guess "
      f"({best.reached_best} of {len(best.starts)} starts reached it)")
print(f"  its array: {best.singularity_warning() or 'never singular'}")

# A second target: the same NLP with new bounds (no rebuild, no compile), started from the first optimum
other = method.solve(problem.replace(sigma_BN_final=(math.tan(math.radians(55) / 4), 0.0, 0.0)),
                     guess=solution.trajectory)
print(f"55 deg instead: objective {other.objective:.6g} in {other.iterations} iterations; "
      f"NLPs built so far: {method.transcriptions}")

# Keeping the gimbal array away from singularities is a constraint the user adds (held along the path,
# inside every interval: 125 iterations from the documented guess at 0.01, about 400 at 0.1)
safe = method.solve(problem.with_constraint(manipulability_bound(0.01)))
print(f"with det(A A^T) >= 0.01: objective {safe.objective:.6g} ({safe.status})")

# Fly it: optimal torques as feedforward, gimbal servo and wheel-speed loop, 0.01 s steps
flown = replay(problem, solution)
g = flown.torque_stats()["gimbal"]
kind, excess = flown.largest_bound_excess()
print(f"replay: final attitude error {flown.final_attitude_error():.2e} rad; gimbal feedback peak "
      f"{g['feedback_peak']:.2e} N m = {100 * g['feedback_peak_ratio']:.3f} % of the feedforward's; "
      f"largest bound excess {100 * excess:.1f} % ({kind})")
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(".")
plot_slew(solution, str(out / "slew_pyramid.png"), flown)
