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


def _handler_once(signum, frame):
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # the clean-up that follows is not interrupted again
    _handler(signum, frame)


def install(once: bool = False) -> None:
    """Record SIGINT in this process (main thread only; elsewhere a no-op).

    ``once``: the first SIGINT interrupts, later ones are ignored (a worker process whose
    parent forwards Ctrl-C that the terminal already delivered)."""
    try:
        signal.signal(signal.SIGINT, _handler_once if once else _handler)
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
