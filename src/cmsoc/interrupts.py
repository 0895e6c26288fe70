"""Ctrl-C that numerical libraries cannot swallow.

CasADi turns a KeyboardInterrupt raised inside IPOPT's callbacks into a
solver failure ("NonIpopt_Exception_Thrown"), which a stage would then report
as a diagnostic and the command would finish with status 0.  The command line
installs :func:`install`: the SIGINT handler records the interrupt before it
raises KeyboardInterrupt, and :func:`check` (called where a solver failure is
turned into a diagnostic, and before any output is written) raises it again.

Readiness (for whoever sends the SIGINT: a test, a supervisor).  With the
environment variable ``CMSOC_READY_FILE`` set, a process appends the line
``ready <pid>`` to that file once :func:`install` has put the handler in place,
so the sender waits for the line instead of guessing a start-up time.  With
``CMSOC_READY_AT = "module:qualified.name"`` as well (e.g. ``casadi.casadi:Opti.solve``)
the line is written only when that function is first entered after :func:`install`,
so that the interrupt lands inside that computation.
"""

from __future__ import annotations

import os
import signal
import sys

READY_FILE = "CMSOC_READY_FILE"
READY_AT = "CMSOC_READY_AT"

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
        return
    _announce()


def _write_ready(path: str) -> None:
    with open(path, "a", encoding="utf-8") as f:      # one short append: whole lines, also from several processes
        f.write(f"ready {os.getpid()}\n")


def _announce() -> None:
    """The readiness line of the module docstring (nothing without ``CMSOC_READY_FILE``)."""
    path = os.environ.get(READY_FILE)
    if not path:
        return
    at = os.environ.get(READY_AT)
    if not at:
        _write_ready(path)
        return
    module, _, qualname = at.partition(":")

    def entered(frame, event, arg):
        if event == "call" and frame.f_code.co_qualname == qualname and frame.f_globals.get("__name__") == module:
            sys.setprofile(None)
            _write_ready(path)
    sys.setprofile(entered)


def check() -> None:
    """Raise KeyboardInterrupt if Ctrl-C was pressed, even if a library swallowed it."""
    if _pending:
        raise KeyboardInterrupt


def pending() -> bool:
    return _pending


def reset() -> None:
    global _pending
    _pending = False
