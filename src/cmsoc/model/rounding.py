"""The rounding of matrices as a file gives them: how many significant digits its numbers keep.

A free structure's zero eigenvalues come out of rounded matrices as small numbers of either sign; how
small depends on the rounding of the entries (:func:`cmsoc.modal.rigid_tolerance`).  A binary file keeps
its floating-point type (float64: ε/2 = 1.1e-16 relative); a text file keeps the digits it prints — a
Nastran DMIG punch 10 (``1.234567890D+03``), a Matrix Market file written by scipy 17.  The digits of a
text file are those of its longest mantissa among the numbers read (a format prints every entry with
the same precision; an exact entry such as ``0.0`` or ``1.`` says nothing about it).

    ε_entries = ½ · 10^(1 − d),  d the significant digits kept
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

FLOAT64_RTOL = float(np.finfo(np.float64).eps) / 2          # 1.1e-16
SAMPLE_BYTES = 1 << 20          # the digits are read off the first MiB of a text file
_NUMBER = re.compile(rb"[-+]?(\d+)(?:\.(\d*))?(?:[EeDd][-+]?\d+)?|[-+]?\.(\d+)(?:[EeDd][-+]?\d+)?")


def digits_rtol(digits: float) -> float:
    """½·10^(1−d), at least float64's ε/2."""
    return max(0.5 * 10.0 ** (1 - digits), FLOAT64_RTOL)


def text_digits(path: Path) -> int | None:
    """The most significant digits any number in the first MiB of the text file ``path`` keeps (None: no
    number with a fractional part, e.g. an integer-valued file)."""
    with open(path, "rb") as fh:
        data = fh.read(SAMPLE_BYTES)
    best = None
    for m in _NUMBER.finditer(data):
        whole, frac, bare = m.group(1), m.group(2), m.group(3)
        if bare is not None:
            whole, frac = b"", bare
        if frac is None:
            continue                                    # an integer (a DOF number, a count): no precision
        digits = (whole + frac).lstrip(b"0")
        digits = digits.rstrip(b"0") if not digits else digits
        if digits and (best is None or len(digits) > best):
            best = len(digits)
    return best


def entry_rtol(path: Path, fmt: str, dtype=np.float64) -> float:
    """The relative rounding of the entries of a matrix file of format ``fmt``.

    ``npz`` (binary): the array's floating-point type; text formats (``matrix_market``, ``abaqus``,
    ``nastran_dmig``, ``harwell_boeing``, ``text``): the digits the file prints (:func:`text_digits`).
    """
    if fmt == "npz":
        return max(float(np.finfo(dtype).eps) / 2, FLOAT64_RTOL) if np.issubdtype(dtype, np.floating) \
            else FLOAT64_RTOL
    d = text_digits(path)
    return digits_rtol(d) if d is not None else FLOAT64_RTOL
