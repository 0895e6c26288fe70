"""Exact Nastran matrices: OP4 / OP2 files at full precision, with their DOF order.

``[model] type = "nastran"`` reads a mass and a stiffness matrix written by
Nastran (``OUTPUT4`` / ``OUTPUT2``, the NAS2CAM DMAP, ``EXTSEOUT``) bit for
bit — no printed digits in between — and labels each row with its
``(grid, dof)`` from the USET table (``USETTAB``) of an OP2 file or from a
DOF map file.

* OP4, binary or ascii (:mod:`pyyeti.nastran.op4`); names are
  case-insensitive.  A NAS2CAM OP4 holds one block of matrices per
  superelement (``SE_START`` markers, the residual last); its matrices are
  matched with the superelement list of the OP2 beside it.
* OP2 holding the matrices themselves (``OUTPUT2`` of KAA, MAA, KHH, ...).
* DOF order: the rows of the set named by the matrix (``MAA``/``KAA``: the
  a-set, ``MGG``/``KGG``: the g-set, ``MLL``: the l-set, ...) taken from the
  USET table in its (internal) order, as :func:`pyyeti.nastran.n2p.mksetpv`
  does.  Grid DOFs are ``(id, "ux" .. "rz")``; scalar points — the modal
  coordinates (q-set) of a Craig–Bampton system — ``(id, "s")``.

The number of significant digits the file stores (:attr:`NastranMatrices.digits`:
binary double ≈ 15.95, single ≈ 7.2, ascii as its Fortran format says) is
what the modal layer needs to tell rigid-body modes from elastic ones: a
rounded free-free stiffness has rigid ω² of either sign at the level of its
rounding (see :func:`rigid_noise`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..tolerances import MAX_DOFS
from .readers import DOF_NAMES, SCALAR, read_dof_map

# -- constants ---------------------------------------------------------------
#: significant decimal digits of a binary value of OP4/OP2 matrix type 1 (real single) and 2 (real double)
BINARY_DIGITS = {1: -math.log10(2.0 ** -24), 2: -math.log10(2.0 ** -53)}     # 7.22, 15.95
REAL_TYPES = (1, 2)             # OP4/OP2 matrix types: 1 real single, 2 real double (3, 4 complex)
SYMMETRIC_FORM = 6              # the OP4 form of a symmetric matrix
#: |A − Aᵀ|max ≤ SYMMETRY_FACTOR · 10^(−digits) · |A|max counts as symmetric (Nastran's MAA: 6e-16 · |A|max)
SYMMETRY_FACTOR = 100.0
#: first-order rounding bound of a rigid ω² (see :func:`rigid_noise`): half a unit in the last digit
HALF_UNIT = 0.5
SE_START, LOOP_END = "se_start", "loop_end"     # the markers of a NAS2CAM OP4
RESIDUAL = 0                    # superelement 0, the residual structure (written last by NAS2CAM)
#: USET set letters a matrix name may end with (MAA, KGG, MLL, ...)
SET_LETTERS = frozenset("mabcelrsoqfnguvtjkdhpxyz")
MATRIX_SET = {"x": "a"}         # EXTSEOUT's KXX / MXX are the a-set (boundary + modal) of that superelement
_ASCII_HEADER = re.compile(r"^\s*(-?\d+)\s+(-?\d+)\s+(-?\d+)\s+(-?\d+)\s*([A-Za-z][^\s]*)\s+(\S+)")
_FORTRAN_E = re.compile(r"[EDG]\s*(\d+)\s*\.\s*(\d+)", re.IGNORECASE)


@dataclass(frozen=True, eq=False)
class NastranMatrices:
    """A mass and a stiffness matrix read from Nastran output, with their DOFs.

    Attributes
    ----------
    mass, stiffness : scipy.sparse.csr_matrix
        n × n, the values as stored (not symmetrised: Nastran's are
        symmetric to a few ulp).
    dofs : tuple of (str, str)
        ``(grid id, dof)`` of each row; dof one of ``ux uy uz rx ry rz`` or
        ``"s"`` for a scalar point (a modal coordinate of a Craig–Bampton
        system, Nastran component 0).
    source : str
        Where the matrices and their DOF order came from, for reports.
    digits : float
        Significant decimal digits of the stored values: ≈ 15.95 for binary
        double precision, ≈ 7.22 for single, the Fortran format's for ascii
        (``1P,3E23.16``: 17, limited by the matrix type).
    """

    mass: sp.csr_matrix
    stiffness: sp.csr_matrix
    dofs: tuple[tuple[str, str], ...]
    source: str
    digits: float

    @property
    def size(self) -> int:
        """The number of DOFs."""
        return len(self.dofs)


# -- the reader ----------------------------------------------------------------
def read_nastran_matrices(path: Path, mass: str = "MAA", stiffness: str = "KAA", uset: Path | None = None,
                          dofs: Path | None = None, field: str = "model.matrices",
                          superelement: int | None = None) -> NastranMatrices:
    """Read a mass and a stiffness matrix from a Nastran OP4 or OP2 file.

    Parameters
    ----------
    path : Path
        An ``.op4`` (binary or ascii) or ``.op2`` file holding both matrices.
    mass, stiffness : str
        The matrix names (case-insensitive).
    uset : Path, optional
        An OP2 with the USET table giving the DOF order; by default the
        ``.op2`` of the same stem beside an ``.op4`` if there is one, the
        file itself for an ``.op2``.
    dofs : Path, optional
        A DOF map (``node,dof`` a line, :func:`cmsoc.model.readers.read_dof_map`);
        takes precedence over ``uset``.
    field : str
        The configuration field, for messages.
    superelement : int, optional
        Of a NAS2CAM file with several superelements, the one to read
        (default: the residual, 0).

    Returns
    -------
    NastranMatrices

    Raises
    ------
    InputError
        Naming ``field`` and the file: a file that cannot be read (with the
        first line of the reader's error), a missing matrix (listing those
        the file has), a matrix above ``MAX_DOFS`` (from its header, before
        loading), a non-square, complex, non-finite or non-symmetric matrix,
        M and K of different sizes, no DOF order or one of another length.
    """
    path = Path(path)
    pyyeti = _pyyeti(field, path)
    if not path.is_file():
        raise InputError(field, f"file not found: {path}")
    kind = _kind(path, field)
    if kind == "op4":
        M, K, digits, block = _from_op4(pyyeti, path, mass, stiffness, field, superelement,
                                        Path(uset) if uset is not None else path.with_suffix(".op2"))
    else:
        M, K, digits, block = _from_op2(pyyeti, path, mass, stiffness, field)
    n = M.shape[0]
    if K.shape != M.shape:
        raise InputError(field, f"{path.name}: {mass.upper()} is {_dims(M.shape)} but {stiffness.upper()} is "
                                f"{_dims(K.shape)}")
    for name, A in ((mass, M), (stiffness, K)):
        _check_values(A, name.upper(), digits, path, field)

    if dofs is not None:
        labels = _dofs_from_map(Path(dofs), field)
        how = f"DOF order from {Path(dofs).name}"
        if len(labels) != n:
            raise InputError(field, f"{Path(dofs).name}: {len(labels)} DOFs for the {_dims(M.shape)} matrices "
                                    f"of {path.name}")
    else:
        upath = Path(uset) if uset is not None else (path if kind == "op2" else path.with_suffix(".op2"))
        if uset is None and not upath.is_file():
            raise InputError(field, f"{path.name}: no DOF order: give dofs = a DOF map or uset = the OP2 with "
                                    f"the USET table ({upath.name} not found)")
        letter = _set_letter(mass)
        se = block if block is not None else superelement
        labels, se_used = _dofs_from_uset(pyyeti, upath, letter, n, field, se)
        se_text = f", superelement {se_used}" if se_used is not None else ""
        how = f"DOF order from {upath.name} USET ({letter}-set{se_text})"
    where = f"superelement {block}: " if block is not None else ""
    source = f"{path.name}: {where}{mass.upper()}, {stiffness.upper()} ({n}×{n}), {how}"
    return NastranMatrices(sp.csr_matrix(M), sp.csr_matrix(K), tuple(labels), source, float(digits))


def rigid_noise(stiffness, mass, phi: np.ndarray, omega2: np.ndarray, digits: float) -> np.ndarray:
    """First-order bound of the rounding error of each ω² from matrices stored to ``digits`` digits.

    Every stored entry is within half a unit of its last digit,
    ``|δA_ij| ≤ HALF_UNIT · 10^(1 − digits) · |A_ij|``, so for a mass-normalised
    mode φ, ``|δω²| ≤ HALF_UNIT · 10^(1 − digits) · (|φ|ᵀ|K||φ| + |ω²| |φ|ᵀ|M||φ|)``.
    For a rigid mode ``|φ|ᵀ|K||φ|`` is far above ``φᵀKφ ≈ 0``: that is the
    size of the "rigid" ω² a rounded free-free K gives, of either sign.

    Parameters
    ----------
    stiffness, mass : array_like or sparse, n × n
    phi : ndarray, n × m
        Mass-normalised modes.
    omega2 : ndarray, m
    digits : float

    Returns
    -------
    ndarray, m
    """
    absK, absM = abs(sp.csr_matrix(stiffness)), abs(sp.csr_matrix(mass))
    P = np.abs(np.asarray(phi, dtype=float))
    unit = HALF_UNIT * 10.0 ** (1.0 - digits)
    return unit * (np.einsum("ij,ij->j", P, absK @ P) + np.abs(omega2) * np.einsum("ij,ij->j", P, absM @ P))


# -- helpers -------------------------------------------------------------------
def _pyyeti(field: str, path: Path):
    try:
        from pyyeti.nastran import n2p, op2, op4
    except ImportError:
        raise InputError(field, f"{Path(path).name}: reading Nastran OP4/OP2 needs pyyeti: "
                                "pip install 'cmsoc[nastran]'") from None
    return op4, op2, n2p


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0]}" if text else type(err).__name__


def _dims(shape) -> str:
    return f"{shape[0]}×{shape[1]}"


def _kind(path: Path, field: str) -> str:
    suffix = path.suffix.lower()
    if suffix in (".op4", ".op2"):
        return suffix[1:]
    with open(path, "rb") as fh:
        head = fh.read(64)
    if b"NASTRAN" in head.upper() or head[:4] in (b"\x04\x00\x00\x00", b"\x00\x00\x00\x04"):
        return "op2"          # OP2 files begin with a 4-byte record: the date or the label
    return "op4"


def _is_ascii(path: Path) -> bool:
    with open(path, "rb") as fh:
        head = fh.read(80)
    return bool(head) and all(32 <= b < 127 or b in (9, 10, 13) for b in head)


def _from_op4(pyyeti, path, mass, stiffness, field, superelement, op2path):
    op4 = pyyeti[0]
    try:
        names, sizes, forms, mtypes = op4.dir(str(path), verbose=False)
    except Exception as err:              # pyyeti raises struct.error, RuntimeError, ValueError ...
        raise InputError(field, f"{path.name}: cannot read as an OP4 file ({_first_line(err)})") from None
    names = [str(nm).lower() for nm in names]
    block_of = _blocks(names)
    hits = {}
    for want in (mass, stiffness):
        hits[want] = [i for i, nm in enumerate(names) if nm == want.lower()]
        if not hits[want]:
            have = sorted({nm.upper() for nm in names if nm not in (SE_START, LOOP_END)})
            raise InputError(field, f"{path.name}: no matrix {want.upper()} (it holds {', '.join(have) or 'none'})")
    block = None
    if block_of is None:
        if superelement is not None:
            raise InputError(field, f"{path.name}: superelement = {superelement} given but the file has no "
                                    "NAS2CAM superelement blocks (SE_START)")
        iM, iK = hits[mass][-1], hits[stiffness][-1]      # the last of several of one name
    else:
        # NAS2CAM: block b holds the matrices of superelement selist[b] (the residual last)
        selist = _op2_selist(pyyeti, path, op2path, field, max(block_of.values()) + 1)
        se_of = {i: selist[b] for i, b in block_of.items() if b < len(selist)}
        have_both = [se for se in selist if any(se_of.get(i) == se for i in hits[mass])
                     and any(se_of.get(i) == se for i in hits[stiffness])]
        if superelement is not None:
            block = int(superelement)
            if block not in have_both:
                raise InputError(field, f"{path.name}: no {mass.upper()} and {stiffness.upper()} of superelement "
                                        f"{block} (superelements with both: {', '.join(map(str, have_both)) or 'none'})")
        elif not have_both:
            raise InputError(field, f"{path.name}: {mass.upper()} and {stiffness.upper()} belong to no one "
                                    "superelement")
        else:
            block = RESIDUAL if RESIDUAL in have_both else have_both[-1]
        iM = [i for i in hits[mass] if se_of.get(i) == block][-1]
        iK = [i for i in hits[stiffness] if se_of.get(i) == block][-1]
    for i in (iM, iK):
        rows, cols = sizes[i]
        if max(rows, cols) > MAX_DOFS:
            raise InputError(field, f"{path.name}: {names[i].upper()} is {rows:,} × {cols:,}, above the limit of "
                                    f"{MAX_DOFS:,} DOFs")
        if mtypes[i] not in REAL_TYPES:
            raise InputError(field, f"{path.name}: {names[i].upper()} is complex (OP4 type {mtypes[i]}): mass and "
                                    "stiffness must be real")
        if rows != cols:
            raise InputError(field, f"{path.name}: {names[i].upper()} is not square ({rows} × {cols})")
    try:
        _, mats, _, _ = op4.load(str(path), into="list", sparse=False)
    except Exception as err:
        raise InputError(field, f"{path.name}: cannot read as an OP4 file ({_first_line(err)})") from None
    digits = min(BINARY_DIGITS[mtypes[iM]], BINARY_DIGITS[mtypes[iK]])
    if _is_ascii(path):
        digits = min(digits, _ascii_digits(path, {mass.lower(), stiffness.lower()}))
    M, K = (np.asarray(mats[i]) for i in (iM, iK))
    return M, K, digits, block


def _blocks(names):
    """{index: block number} of a NAS2CAM OP4 (matrices after each SE_START), None without markers."""
    if SE_START not in names:
        return None
    out, b = {}, -1
    for i, nm in enumerate(names):
        if nm == SE_START:
            b += 1
        elif nm != LOOP_END:
            out[i] = b
    return out


def _op2_selist(pyyeti, path: Path, op2path: Path, field: str, blocks: int) -> list[int]:
    if not op2path.is_file():
        raise InputError(field, f"{path.name}: a NAS2CAM file with {blocks} superelement "
                                f"blocks: the superelement list is in {op2path.name}, not found")
    nas = _rdn2c(pyyeti, op2path, field)
    selist = [int(s) for s in np.atleast_2d(nas["selist"])[:, 0]]
    return selist


def _ascii_digits(path: Path, wanted: set[str]) -> float:
    digits = math.inf
    with open(path, encoding="latin-1") as fh:
        for line in fh:
            m = _ASCII_HEADER.match(line)
            if m and m.group(5).lower() in wanted:
                e = _FORTRAN_E.search(m.group(6))
                if e:
                    scale = 1 if m.group(6).upper().startswith("1P") else 0
                    digits = min(digits, int(e.group(2)) + scale)
    return digits


def _from_op2(pyyeti, path, mass, stiffness, field):
    op2 = pyyeti[1]
    try:
        with op2.OP2(str(path)) as o2:
            directory = o2.directory(verbose=False, with_trailers=True)
            upper = {nm.upper(): nm for nm in directory}
            for want in (mass, stiffness):
                if want.upper() not in upper:
                    raise InputError(field, f"{path.name}: no matrix {want.upper()} (it holds "
                                            f"{', '.join(sorted(upper)) or 'nothing'})")
                trailer = directory[upper[want.upper()]][-1].trailer
                ncol, nrow, form, mtype = trailer[1:5]
                if max(nrow, ncol) > MAX_DOFS:
                    raise InputError(field, f"{path.name}: {want.upper()} is {nrow:,} × {ncol:,}, above the limit "
                                            f"of {MAX_DOFS:,} DOFs")
                if mtype not in REAL_TYPES:
                    raise InputError(field, f"{path.name}: {want.upper()} is not a real matrix (OP2 type {mtype})")
            mats = o2.rdop2mats([upper[mass.upper()], upper[stiffness.upper()]])
    except InputError:
        raise
    except Exception as err:
        raise InputError(field, f"{path.name}: cannot read as an OP2 file ({_first_line(err)})") from None
    types = [directory[upper[w.upper()]][-1].trailer[4] for w in (mass, stiffness)]
    M, K = (np.asarray(mats[upper[w.upper()]]) for w in (mass, stiffness))
    if np.iscomplexobj(M) or np.iscomplexobj(K):
        raise InputError(field, f"{path.name}: complex matrices: mass and stiffness must be real")
    for w, A in ((mass, M), (stiffness, K)):
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise InputError(field, f"{path.name}: {w.upper()} is not square ({_dims(np.atleast_2d(A).shape)})")
    return M, K, min(BINARY_DIGITS[t] for t in types), None


def _check_values(A, name, digits, path, field):
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise InputError(field, f"{path.name}: {name} is not square ({_dims(np.atleast_2d(A).shape)})")
    if np.iscomplexobj(A):
        raise InputError(field, f"{path.name}: {name} is complex: mass and stiffness must be real")
    if not np.all(np.isfinite(A)):
        raise InputError(field, f"{path.name}: {name} has entries that are not finite numbers")
    big = float(np.max(np.abs(A))) if A.size else 0.0
    asym = float(np.max(np.abs(A - A.T))) if A.size else 0.0
    if asym > SYMMETRY_FACTOR * 10.0 ** (-digits) * big:
        raise InputError(field, f"{path.name}: {name} is not symmetric (|A − Aᵀ| up to {asym:.3g} against "
                                f"|A| up to {big:.3g})")


def _dofs_from_map(path: Path, field: str) -> list[tuple[str, str]]:
    pairs = read_dof_map(path, field)
    if pairs and isinstance(pairs[0], str):
        raise InputError(field, f"{path.name}: the DOF map of Nastran matrices needs 'node,dof' lines "
                                "(dof ux..rz, 1..6, or 0 / s for a scalar point)")
    return [(str(node), dof) for node, dof in pairs]


def _set_letter(name: str) -> str:
    tail = name.lower()[-2:]
    if len(tail) == 2 and tail[0] == tail[1] and tail[0] in SET_LETTERS:
        return MATRIX_SET.get(tail[0], tail[0])
    return "a"


def _rdn2c(pyyeti, path: Path, field: str) -> dict:
    op2 = pyyeti[1]
    try:
        with op2.OP2(str(path)) as o2:
            names = {nm.upper() for nm in o2.directory(verbose=False)}
            if not any(nm.startswith("USET") for nm in names):
                raise InputError(field, f"{path.name}: no USET table (it holds {', '.join(sorted(names))})")
            return o2.rdn2cop2()
    except InputError:
        raise
    except Exception as err:
        raise InputError(field, f"{path.name}: cannot read the USET table ({_first_line(err)})") from None


def _dofs_from_uset(pyyeti, path: Path, letter: str, n: int, field: str, se):
    if not path.is_file():
        raise InputError(field, f"file not found: {path}")
    n2p = pyyeti[2]
    nas = _rdn2c(pyyeti, path, field)
    usets = nas.get("uset") or {}
    if not usets:
        raise InputError(field, f"{path.name}: no USET table")
    if se is None:
        se = RESIDUAL if RESIDUAL in usets else list(usets)[-1]
    if se not in usets:
        raise InputError(field, f"{path.name}: no USET table of superelement {se} (it has "
                                f"{', '.join(map(str, usets))})")
    table = usets[se]
    try:
        pv = n2p.mksetpv(table, "g", letter)
    except Exception as err:
        raise InputError(field, f"{path.name}: cannot take the {letter}-set from USET ({_first_line(err)})") from None
    rows = list(table.index[np.asarray(pv, dtype=bool)])
    if len(rows) != n:
        raise InputError(field, f"{path.name}: the USET {letter}-set of superelement {se} has {len(rows)} DOFs "
                                f"but the matrices are {n}×{n}")
    labels = []
    for gid, comp in rows:
        comp = int(comp)
        labels.append((str(int(gid)), SCALAR if comp == 0 else DOF_NAMES[comp - 1]))
    return labels, (se if len(usets) > 1 else None)
