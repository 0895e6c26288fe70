"""BLAS threads only where they pay.

cmsoc's dense linear algebra is mostly small (4–300 unknowns: the control
stage, maneuvers, per-set scoring), where OpenBLAS' thread start-up and
spinning cost more than they give — on a busy machine by an order of
magnitude.  Large problems (the modal analysis of big models, Newmark on the
full model) keep every core.

* :func:`single_threaded_blas` — the command line's default, set once at
  start-up.
* :func:`blas_threads` — a context manager for a block that pays for threads
  (``with blas_threads(None): ...`` uses every core).

Both use threadpoolctl when it is installed, and do nothing otherwise.
"""

from __future__ import annotations

import os
from contextlib import contextmanager

_LIMITER = None


def _controller():
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:          # optional: without it, BLAS keeps its own default
        return None
    global _LIMITER
    if _LIMITER is None:
        _LIMITER = ThreadpoolController()
    return _LIMITER


def single_threaded_blas() -> None:
    """Limit BLAS to one thread for the rest of the process (small dense problems)."""
    ctl = _controller()
    if ctl is not None:
        ctl.limit(limits=1, user_api="blas")


@contextmanager
def blas_threads(n: int | None = None):
    """Run a block with ``n`` BLAS threads (None: one per core), then restore the previous limit."""
    ctl = _controller()
    if ctl is None:
        yield
        return
    with ctl.limit(limits=n or os.cpu_count() or 1, user_api="blas"):
        yield
