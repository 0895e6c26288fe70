"""Optimisation engines usable as a library, independent of the structural model.

:func:`solve_mesp` — certified maximum-entropy sampling (max ldet C[S, S], |S| = s).
"""

from .mesp import BOUNDS, MespResult, log_det, solve_mesp

__all__ = ["solve_mesp", "MespResult", "log_det", "BOUNDS"]
