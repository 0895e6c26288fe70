"""The REAL EIGENVALUES table of a Nastran f06 (or NX .out), and a comparison of eigenvalues with it.

Which table: the first one headed "(BEFORE AUGMENTATION OF RESIDUAL VECTORS)" where present (SOL
145/146 and residual-vector runs print it before the augmented one and the "ACTUAL MODES USED"), else
the first table.  A table continued over pages (the header repeated, the mode numbers running on) is
read whole.

Each f06 prints 7 significant digits of ω² (``%.6E``); rigid-body eigenvalues in it are printed
rounding noise (±1e-7 where the elastic ones are 1e5), so :func:`compare_modes` compares them
absolutely: |λ| ≤ RIGID_RTOL · λ_first elastic (reference/notes.md, "Fourth-wave leads").
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..tolerances import F06_RIGID_RTOL as RIGID_RTOL   # |ω²| ≤ it × the first elastic: rigid

HEADER = "R E A L   E I G E N V A L U E S"
BEFORE = "BEFORE AUGMENTATION"
_NUM = r"[-+]?\d*\.?\d+(?:[EeDd][-+]?\d+)?"
_ROW = re.compile(rf"^\s+(\d+)\s+(\d+)\s+({_NUM})\s+({_NUM})\s+({_NUM})\s+({_NUM})\s+({_NUM})\s*$")


@dataclass(frozen=True)
class F06Eigenvalues:
    path: Path
    subtitle: str                 # the line under the header ("(BEFORE AUGMENTATION ...)") or ""
    mode: np.ndarray
    order: np.ndarray             # extraction order
    eigenvalue: np.ndarray        # ω² [rad²/s²]
    radians: np.ndarray
    cycles: np.ndarray
    generalized_mass: np.ndarray
    generalized_stiffness: np.ndarray

    @property
    def count(self) -> int:
        return len(self.mode)


def _tables(lines: list[str]) -> list[tuple[str, list[tuple]]]:
    """Every table as (subtitle, rows); a table whose first mode continues the previous one (same
    subtitle) is merged into it."""
    tables: list[tuple[str, list[tuple]]] = []
    i = 0
    while i < len(lines):
        if HEADER not in lines[i]:
            i += 1
            continue
        sub = lines[i + 1].strip() if i + 1 < len(lines) and lines[i + 1].strip().startswith("(") else ""
        rows = []
        j = i + 1
        while j < len(lines) and (not rows or _ROW.match(lines[j])):
            m = _ROW.match(lines[j])
            if m:
                rows.append(tuple(float(x.replace("D", "E")) for x in m.groups()))
            elif j > i + 8:          # no row in the first lines after the header: an empty table
                break
            j += 1
        if tables and rows and tables[-1][0] == sub and tables[-1][1] and rows[0][0] == tables[-1][1][-1][0] + 1:
            tables[-1][1].extend(rows)
        elif rows:
            tables.append((sub, rows))
        i = j
    return tables


def read_real_eigenvalues(path: Path, field: str = "model.f06") -> F06Eigenvalues:
    """The REAL EIGENVALUES table of an f06 (module docstring).

    Raises
    ------
    InputError
        ``field``: no such file, or no table in it.
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="latin-1").splitlines()
    except OSError as exc:
        raise InputError(field, f"{path.name}: cannot read ({exc.strerror or exc})") from None
    tables = _tables(lines)
    if not tables:
        raise InputError(field, f"{path.name}: no REAL EIGENVALUES table")
    before = [t for t in tables if BEFORE in t[0]]
    sub, rows = (before or tables)[0]
    a = np.array(rows, float)
    return F06Eigenvalues(path, sub, a[:, 0].astype(int), a[:, 1].astype(int), a[:, 2], a[:, 3], a[:, 4],
                          a[:, 5], a[:, 6])


@dataclass(frozen=True)
class ModeComparison:
    ours: np.ndarray              # ω² compared (the first ``count``)
    f06: np.ndarray
    rigid: np.ndarray             # bool: compared absolutely (both rigid)
    difference: np.ndarray        # relative |ω²_ours − ω²_f06| / ω²_f06 (elastic); |ω²_ours| / λ_e (rigid)
    first_elastic: float          # λ_e, the f06's first elastic ω²
    source: str = ""              # the f06's file name and table

    @property
    def count(self) -> int:
        return len(self.f06)

    @property
    def worst(self) -> float:
        """The worst relative difference over the elastic modes."""
        el = ~self.rigid
        return float(self.difference[el].max()) if el.any() else 0.0

    @property
    def rigid_ok(self) -> bool:
        """Every mode the f06 has as rigid is rigid in ours too (|ω²| ≤ RIGID_RTOL · λ_e)."""
        return bool(np.all(self.difference[self.rigid] <= RIGID_RTOL))

    def lines(self) -> list[str]:
        """The comparison as the terminal shows it: a line per mode and a summary."""
        out = [f"against the f06 ({self.source}): ω² per mode, elastic modes relatively, rigid ones against "
               f"the first elastic ω² = {self.first_elastic:.6g}",
               f"{'mode':>4} {'ω² ours':>14} {'ω² f06':>14} {'difference':>10}"]
        out += [f"{i + 1:>4} {a:>14.7g} {b:>14.7g} {d:>10.1e}{' (rigid)' if r else ''}"
                for i, (a, b, r, d) in enumerate(zip(self.ours, self.f06, self.rigid, self.difference))]
        out.append(f"{self.count} modes compared, worst elastic difference {self.worst:.1e} (the f06 prints 7 "
                   f"digits: ~1e-6 is its resolution); {int(self.rigid.sum())} rigid "
                   + ("within" if self.rigid_ok else "NOT within") + f" {RIGID_RTOL:.0e} of the first elastic")
        return out

    def to_dict(self) -> dict:
        return {"source": self.source, "count": self.count, "n_rigid": int(self.rigid.sum()), "worst_relative": self.worst,
                "rigid_ok": self.rigid_ok, "first_elastic": self.first_elastic,
                "modes": [{"ours": float(a), "f06": float(b), "rigid": bool(r), "difference": float(d)}
                          for a, b, r, d in zip(self.ours, self.f06, self.rigid, self.difference)]}


def compare_modes(omega2_ours, f06: F06Eigenvalues, rigid_tol: float = RIGID_RTOL) -> ModeComparison:
    """Mode by mode, the f06's ω² against ours (ascending; as many as both have).  A mode is rigid in
    the f06 when |λ| ≤ rigid_tol · λ_e (λ_e the first larger eigenvalue); rigid modes are compared
    absolutely (|ω²_ours| / λ_e), the elastic ones relatively."""
    ref = np.asarray(f06.eigenvalue, float)
    ours = np.sort(np.asarray(omega2_ours, float))
    n = min(len(ref), len(ours))
    ref, ours = ref[:n], ours[:n]
    scale = np.abs(ref).max() if n else 1.0
    elastic = ref[np.abs(ref) > rigid_tol * scale]
    lam_e = float(elastic.min()) if elastic.size else float(scale)
    rigid = np.abs(ref) <= rigid_tol * lam_e
    diff = np.where(rigid, np.abs(ours) / lam_e, np.abs(ours - ref) / np.where(rigid, 1.0, np.abs(ref)))
    table = f06.subtitle.strip("() ").lower() or "REAL EIGENVALUES"
    return ModeComparison(ours, ref, rigid, diff, lam_e, f"{Path(f06.path).name}, {table}")
