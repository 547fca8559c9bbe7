"""Bounded work: estimate what a run needs before it starts, and refuse what cannot fit.

A run that cannot finish or cannot fit (``dt = 1e-300`` is refused by the scenario loader; here a
trajectory file larger than the free disk, a slew replay whose fine steps cannot be held in memory) is
refused before any work with the estimate in the message, as bad input (exit status 2). A simulation
itself holds one block of samples at a time (it streams ``--out``), whatever its duration.
"""

from __future__ import annotations

import os

from vscmg.model.energy import N_ENERGY
from vscmg.model.layout import Layout
from vscmg.model.files import free_disk, human_bytes
from vscmg.model.params import Shape
from vscmg.model.validate import MAX_STEPS, InputError

MEMORY_SHARE = 0.5  # of the memory available now


def available_memory() -> int | None:
    """Bytes of memory available now (Linux: MemAvailable), else the physical memory, else None."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return None


def check_memory(source: str, key: str, need: float, what: str, hint: str = "") -> None:
    """Refuse ``need`` bytes when they exceed the share of memory available now."""
    avail = available_memory()
    if avail is None:
        return
    budget = MEMORY_SHARE * avail
    if need > budget:
        raise InputError(source, key, f"{what} would hold about {human_bytes(need)} in memory, more than the "
                                      f"{human_bytes(budget)} this machine can give it{hint}")


def check_steps(source: str, key: str, steps: float, what: str) -> None:
    if steps > MAX_STEPS:
        raise InputError(source, key, f"{what} is {steps:.3g} RK4 steps, more than the {MAX_STEPS:.0e} one run "
                                      "takes (hours of computing at a few microseconds a step)")


def logged_bytes(scenario, log_every: int) -> float:
    """Bytes a run holds when it keeps every logged sample in memory (a sweep case: its figures use the
    whole logged trajectory): the samples, their stacked copy and the energy figures."""
    samples = scenario.integrator.steps // max(log_every, 1) + 2
    return 3.0 * samples * 8 * (1 + Layout(scenario.spacecraft.shape).nx + N_ENERGY)


def check_logged(scenario, log_every: int, key: str = "sweep.log_every", copies: int = 1) -> None:
    """Refuse a run that keeps its whole logged trajectory (``copies`` of it: a case and its reference)
    when that cannot fit in the memory available now."""
    check_memory(scenario.source, key, copies * logged_bytes(scenario, log_every),
                 f"{scenario.integrator.steps} steps logged every {log_every}", ": log fewer samples "
                 "(a larger sweep.log_every) or a shorter integrator.duration")


def check_closed_loop(scenario) -> None:
    """A closed loop keeps every FSW call (its state, commands, steering outputs and energy figures) for
    its summary and plot: refuse a run with more calls than can be held (about 2 KB a call for three
    devices: 1e9 calls is terabytes)."""
    calls = scenario.integrator.duration / scenario.control.fsw_dt + 1
    shape = scenario.spacecraft.shape
    per_call = 3 * 8 * (2 * Layout(shape).nx + N_ENERGY + 6 * 2 * shape.n + 3)
    check_memory(scenario.source, "control.fsw_dt", calls * per_call,
                 f"{scenario.integrator.duration:g} s of FSW calls every {scenario.control.fsw_dt:g} s "
                 f"({calls:.3g} calls)", ": a shorter integrator.duration or a longer control.fsw_dt")


CSV_BYTES_PER_VALUE = 24  # "%.17g" and a comma: up to 24 characters, 21 to 23 typically
NPZ_COPIES = 2  # the .npy members while streaming, then the zip made of them


def trajectory_bytes(scenario, log_every: int, suffix: str) -> float:
    """Bytes of a ``--out`` trajectory (.csv or .npz) of ``scenario`` logged every ``log_every`` steps;
    a closed loop logs a row per FSW call (every ``log_every``-th), with the 3 N + 1 commands held from
    it, and its .npz also every call's outputs."""
    from vscmg.control.chain import log_sizes

    shape = scenario.spacecraft.shape
    steps = scenario.integrator.steps
    values = 1 + Layout(shape).nx + N_ENERGY
    calls, per_call = 0, 0
    if scenario.control is None:
        samples = steps // max(log_every, 1) + 2
    else:
        calls = steps // scenario.control.steps_per_fsw + 1
        samples = calls // max(log_every, 1) + 2
        values += 3 * shape.n + 1
        per_call = 1 + sum(log_sizes(shape.n).values()) + 3  # fsw_t, the outputs, the integral fsw_z
    if suffix.lower() == ".csv":
        return float(samples) * values * CSV_BYTES_PER_VALUE
    return (float(samples) * values + float(calls) * per_call) * 8 * NPZ_COPIES


def check_trajectory_file(scenario, log_every: int, path: str, key: str = "--out") -> None:
    """Refuse a streamed trajectory that cannot fit on the disk it goes to (memory is bounded by the
    streaming; the file is not)."""
    from pathlib import Path

    need = trajectory_bytes(scenario, log_every, Path(path).suffix)
    free = free_disk(path)
    if free is not None and need > free:
        steps = scenario.integrator.steps
        raise InputError(path, key, f"{steps} steps logged every {log_every} make a file of about "
                                    f"{human_bytes(need)}, more than the {human_bytes(free)} free there: "
                                    "log fewer samples (a larger --log-every)")


def check_replay(source: str, shape: Shape, intervals: int, substeps: int, replays: int = 1) -> None:
    """Refuse a slew replay of ``intervals * substeps`` fine steps that cannot finish or fit."""
    steps = intervals * substeps
    check_steps(source, "--substeps", float(steps), f"{intervals} intervals x {substeps} substeps")
    nx, nu = Layout(shape).nx, 2 * shape.n
    per_step = 8 * (3 * nx + 3 * nu)  # the reference, the flown states, the feedforward and feedback torques
    check_memory(source, "--substeps", 2 * replays * per_step * steps,
                 f"a replay of {intervals} intervals x {substeps} substeps", ": use fewer --substeps")
