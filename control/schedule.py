"""When the FSW runs and over which RK4 steps each of its commands is held (docs/control.md).

Basilisk's measured semantics, with M = fsw_dt / dt steps per FSW period and S steps in all; the FSW
runs at t_k = k fsw_dt for every t_k <= T (k = 0..S // M):

* ``dyn_first`` (and ``sampling = "synchronous"``): u_k is held over the steps (t_k, t_{k+1}]; the
  FSW at t_k sees the hub at t_k and the devices at t_k - dt (at 0 for k = 0). The last command
  (at T when M divides S) is computed and reported but never integrated.
* ``fsw_first``: u_k is held over (t_k - dt, t_{k+1} - dt] (u_0 from t = 0); the FSW at t_k sees the
  hub at t_k - dt and the devices at t_k - 2 dt (both clamped at 0).

In both cases the devices are sampled one step before the hold interval starts (clamped at 0), so one
period Function serves both schedules: only the hold intervals differ.
"""

from __future__ import annotations

from dataclasses import dataclass

from vscmg.model.control_table import ControlConfig, Schedule


@dataclass(frozen=True)
class Tick:
    k: int  # FSW call index (t_k = k fsw_dt)
    start: int  # first step of the hold interval (the navigation sample is the state after `start` steps)
    hold_steps: int  # RK4 steps the command is held over (0: computed, never integrated)


def ticks(ctrl: ControlConfig, n_steps: int) -> list[Tick]:
    """Every FSW call of a run of ``n_steps`` RK4 steps, with the steps its command is held over."""
    m = ctrl.steps_per_fsw
    out = []
    for k in range(n_steps // m + 1):
        if ctrl.schedule is Schedule.FSW_FIRST:
            start, end = max(k * m - 1, 0), min((k + 1) * m - 1, n_steps)
        else:
            start, end = k * m, min((k + 1) * m, n_steps)
        out.append(Tick(k, start, end - start))
    return out


def runs(tk: list[Tick]) -> list[tuple[int, int, int]]:
    """(first tick index, count, hold_steps) of the maximal runs of consecutive ticks with equal hold steps."""
    out: list[tuple[int, int, int]] = []
    for j, t in enumerate(tk):
        if out and out[-1][2] == t.hold_steps:
            a, c, s = out[-1]
            out[-1] = (a, c + 1, s)
        else:
            out.append((j, 1, t.hold_steps))
    return out
