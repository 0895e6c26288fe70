"""Ctrl-C that numerical libraries cannot swallow.

CasADi turns a KeyboardInterrupt raised inside IPOPT's callbacks into a
solver failure ("NonIpopt_Exception_Thrown"), which a stage would then report
as a diagnostic and the command would finish with status 0.  The command line
installs :func:`install`: the SIGINT handler records the interrupt before it
raises KeyboardInterrupt, and :func:`check` (called where a solver failure is
turned into a diagnostic, and before any output is written) raises it again.
"""

from __future__ import annotations

import signal

_pending = False


def _handler(signum, frame):
    global _pending
    _pending = True
    raise KeyboardInterrupt


def install() -> None:
    """Record SIGINT in this process (main thread only; elsewhere a no-op)."""
    try:
        signal.signal(signal.SIGINT, _handler)
    except ValueError:           # not the main thread
        pass


def check() -> None:
    """Raise KeyboardInterrupt if Ctrl-C was pressed, even if a library swallowed it."""
    if _pending:
        raise KeyboardInterrupt


def pending() -> bool:
    return _pending


def reset() -> None:
    global _pending
    _pending = False
