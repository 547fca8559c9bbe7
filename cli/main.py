"""The ``vscmg`` command line: one sub-command per consumer.

Each sub-command lives beside what it drives and registers itself here through a
``register(subparsers)`` function that adds its parser and sets ``func(args) -> int``.
Bad input (:class:`vscmg.model.validate.InputError`, or a bad option) becomes one line on stderr and exit
status 2. SIGTERM stops a run as SIGINT does (temporary files are removed); a closed stdout (``| head``)
ends it quietly.
"""

from __future__ import annotations

import _thread
import argparse
import importlib
import os
import signal
import sys
import time

# the sub-commands, in the order of --help: name, the module that adds it (``register(subparsers)``),
# and its one-line summary (shown by ``vscmg --help``, which imports none of the modules)
SUBCOMMANDS = (
    ("simulate", "vscmg.cli.simulate", "integrate a scenario file with fixed-step RK4"),
    ("codegen", "vscmg.codegen.cli", "write embeddable C of a scenario's spacecraft"),
    ("slew", "vscmg.ocp.cli", "solve a minimum-torque slew (multiple shooting, IPOPT) and replay it"),
    ("verify", "vscmg.verify.cli", "prove the balanced-limit reductions and cross-check the equations of motion"),
    ("sweep", "vscmg.sweep.cli", "run a sweep or Monte Carlo of scenarios or slews on dask.distributed"),
)


class OneLineParser(argparse.ArgumentParser):
    """argparse with its errors on one line (``vscmg simulate: error: ...; see vscmg simulate --help``)."""

    def error(self, message: str):
        from vscmg.model.validate import one_line

        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every ``finally`` (temporary files) runs."""


def _on_signal(signum, frame):
    """SIGINT: KeyboardInterrupt; SIGTERM: :class:`Terminated`; but never inside a callback of CasADi's.

    Building an expression, CasADi's wrapper calls back into its own Python code from C while it
    resolves an overload (:data:`CASADI_CALLBACKS`: it tries each argument type) and discards any
    exception raised there, a signal's too: the signal was lost (about 1 run in 10 stopped while its
    model or MPC was being built ran on to its end). There the signal is sent again a moment later
    (:data:`RESEND_AFTER`, from a thread of its own: sent from here it would find this handler's frame,
    inside the callback still), until it finds the main thread elsewhere. A signal that finds a
    deferring handler still running defers too (raised there, it would be discarded with it)."""
    f = frame
    while f is not None and f.f_code is not _on_signal.__code__:
        f = f.f_back
    if f is not None or _in_a_casadi_callback(frame):
        _thread.start_new_thread(_send_again, (signum,))
        return
    raise KeyboardInterrupt() if signum == signal.SIGINT else Terminated()


CASADI_CALLBACKS = frozenset({"shape", "DM_from_array", "IM_from_array", "SX_from_array", "DM_from_csc", "toarray"})
"""The functions of CasADi's Python module its wrapper calls from C to resolve an overload (a profile of
the model's and the MPC's build and runs; ``shape`` calls ``size1`` and ``size2`` in Python)."""


def _in_a_casadi_callback(frame) -> bool:
    """Whether ``frame`` runs in one of :data:`CASADI_CALLBACKS` (or what it calls in CasADi's module)."""
    while frame is not None and (frame.f_globals.get("__name__") or "").split(".")[0] == "casadi":
        if frame.f_code.co_name in CASADI_CALLBACKS:
            return True
        frame = frame.f_back
    return False


RESEND_AFTER = 0.002
"""[s] the delay before a signal that arrived in a callback of CasADi's is sent again (a callback lasts
microseconds)."""


def _send_again(signum: int) -> None:
    time.sleep(RESEND_AFTER)
    os.kill(os.getpid(), signum)


def parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The command line's parser. Only the sub-command that ``argv`` names is imported (its module
    registers its options); without one (``vscmg --help``, a typo) every sub-command is listed by its
    summary and none is imported, so the listing takes no time."""
    from vscmg import __version__

    ap = OneLineParser(prog="vscmg", description=__doc__.splitlines()[0].replace("``", ""))
    ap.add_argument("--version", action="version", version=f"vscmg {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    args = sys.argv[1:] if argv is None else argv
    chosen = next((a for a in args if not a.startswith("-")), None)
    for name, module, summary in SUBCOMMANDS:
        if name == chosen:
            importlib.import_module(module).register(sub)
        else:
            sub.add_parser(name, help=summary, add_help=False)
    return ap


def main(argv: list[str] | None = None) -> int:
    try:
        import vscmg.model  # noqa: F401  (cheap; says so when a folder named vscmg shadows the package)

        ap = parser(argv)
        args = ap.parse_args(argv)  # (--help and --version exit here, having imported no model)
        from vscmg.model.files import DISK_FULL, WriteFailed
        from vscmg.model.validate import InputError, one_line
    except ImportError as exc:  # e.g. a clone folder named vscmg shadowing the package
        print(f"vscmg: error: {exc}", file=sys.stderr)
        return 2
    previous = {}
    if _main_thread():
        previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, _on_signal)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # (an ignored SIGINT stays ignored)
            previous[signal.SIGINT] = signal.signal(signal.SIGINT, _on_signal)
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"vscmg {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except WriteFailed as exc:  # a full disk: a machine fault, the output left as it was
        print(f"vscmg {args.command}: error: {one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"vscmg {args.command}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"vscmg {args.command}: terminated", file=sys.stderr)
        return 143
    except BrokenPipeError:  # the reader went away (| head): nothing more to say, and no traceback
        _silence_stdout()
        return 141
    except OSError as exc:
        if exc.errno not in DISK_FULL:
            raise
        # a full disk on a write no owner named (every output goes through model.files, which does)
        print(f"vscmg {args.command}: error: {one_line(exc.filename or '')}: {one_line(exc.strerror or exc)}",
              file=sys.stderr)
        return 1
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
