"""Where a model's Functions run: compiled C or the CasADi virtual machine, chosen once for every consumer.

The simulator, the slew transcription and the sweeps all take a :class:`Backend` and resolve ``AUTO``
with :func:`resolve_backend`; the command lines take its values (``--backend auto|compiled|casadi``).
"""

from __future__ import annotations

import enum
import sys

from .build import compiler_available


class Backend(enum.StrEnum):
    """Where the model's Functions run (the values are the command lines' ``--backend`` words)."""

    AUTO = "auto"  # compiled C when a C compiler is found, the CasADi VM otherwise
    COMPILED = "compiled"  # generated C, compiled and loaded with casadi.external
    CASADI = "casadi"  # the CasADi virtual machine on the symbolic Functions

    @property
    def label(self) -> str:
        """How messages name it ("compiled C", "the CasADi VM")."""
        return {"auto": "compiled C or the CasADi VM", "compiled": "compiled C", "casadi": "the CasADi VM"}[self.value]


def resolve_backend(backend: Backend | str = Backend.AUTO, who: str | None = "vscmg") -> Backend:
    """``backend`` as a Backend, ``AUTO`` made concrete: compiled C when a compiler is found, else the
    CasADi VM, with a one-line notice on stderr naming ``who`` (None: no notice).

    Raises ValueError for a word that is not a backend.
    """
    backend = Backend(backend)
    if backend is not Backend.AUTO:
        return backend
    if compiler_available():
        return Backend.COMPILED
    if who is not None:
        print(f"{who}: no C compiler found; running in the CasADi virtual machine", file=sys.stderr)
    return Backend.CASADI
