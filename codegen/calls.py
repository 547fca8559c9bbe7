"""Long CasADi calls that SIGINT and SIGTERM stop at once.

Python runs a signal's handler in the main thread between bytecodes, so a signal that arrives during one
call into CasADi (the MPC's warm-up: seconds on the VM; the C text of a large library) waits for the
call to return. CasADi releases the GIL while it evaluates a Function or writes C, so :func:`timed_call`
runs the call on a worker thread and waits for it in a way a signal interrupts: the handler's exception
(KeyboardInterrupt, the command line's ``Terminated``) is raised in the caller at once, and every
``finally`` on the way out runs as usual.

The abandoned call runs on to its end on its (daemon) thread, at the lowest CPU priority, and its
result is dropped; the process may exit meanwhile. So only calls that write nothing go through here
(they compute and return): a call that wrote files could still be writing them after the caller
removed its temporary folder.

Off the main thread (a sweep's worker, a user's thread) no signal is delivered, and the call is made
directly.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from typing import Any, Callable


def timed_call(fn: Callable[..., Any], *args) -> tuple[Any, float]:
    """``fn(*args)`` and the CPU seconds it took (its own thread's: the call's, not the wait's), made so
    that a signal to the process acts at once (see the module's docstring)."""
    if threading.current_thread() is not threading.main_thread():
        c0 = time.thread_time()
        out = fn(*args)
        return out, time.thread_time() - c0
    box: dict[str, Any] = {}

    def work() -> None:
        c0 = time.thread_time()
        try:
            box["out"] = fn(*args)
        except BaseException as exc:  # handed to the caller, raised there
            box["exc"] = exc
        box["cpu"] = time.thread_time() - c0

    worker = threading.Thread(target=work, name="vscmg-call", daemon=True)
    worker.start()
    try:
        worker.join()  # a lock wait: a signal's handler runs now, and its exception leaves the call behind
    except BaseException:
        _give_way(worker)
        raise
    if "exc" in box:
        raise box.pop("exc")
    return box["out"], box["cpu"]


def interruptible(fn: Callable[..., Any], *args) -> Any:
    """``fn(*args)``, made so that a signal to the process acts at once (:func:`timed_call`)."""
    return timed_call(fn, *args)[0]


def _give_way(worker: threading.Thread) -> None:
    """The abandoned call at the lowest CPU priority (Linux: a thread's own nice value), so that on a busy
    machine it does not slow the caller's way out (the interpreter's exit took 0.7 s beside it, 0.15 s
    alone, with two cores loaded)."""
    if not sys.platform.startswith("linux") or worker.native_id is None:  # elsewhere nice is the process's
        return
    try:
        os.setpriority(os.PRIO_PROCESS, worker.native_id, 19)
    except OSError:  # the thread just ended
        pass
