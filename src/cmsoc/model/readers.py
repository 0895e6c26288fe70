"""Readers of matrices and geometry exported by FE programs (``type = "matrices"``).

Matrix formats (``[model] format``; ``"auto"`` detects by content, not by the
file's extension):

==================  ===========================================================
``matrix_market``   ``%%MatrixMarket`` coordinate or array files (scipy.io.mmread)
``npz``             ``scipy.sparse.save_npz`` or ``numpy.savez`` with one array
``abaqus``          ``*MATRIX GENERATE`` coordinate output: ``node_i, dof_i,
                    node_j, dof_j, value`` a line, one triangle or both; dof
                    1..6 = ux uy uz rx ry rz (plane models 1, 2, 6).  Carries
                    its own DOF map.
``nastran_dmig``    a Nastran punch file of DMIG entries (``PARAM,EXTOUT,DMIGPCH``),
                    read by pyyeti (``pip install cmsoc[nastran]``) once its text
                    and cards are checked (a problem is named by line and card).
                    Carries its own DOF map (grid, component).
``harwell_boeing``  Harwell–Boeing ``RUA`` / ``RSA`` (ANSYS ``HBMAT``); the DOF
                    map is ANSYS' mapping file, given as ``dofs``.
``text``            a dense matrix as whitespace-separated numbers, one row a
                    line (the layout of ``numpy.savetxt`` / ``numpy.loadtxt``;
                    ``#`` starts a comment, blank lines are skipped), any
                    extension.  Only by ``format = "text"``: ``"auto"`` never
                    picks it (see :func:`detect_format`).
==================  ===========================================================

Scalar points (Nastran DMIG component 0, a DOF map's ``node,0`` or ``node,s``)
are DOFs of no node, labelled ``<id>.s``.

DOF maps (``dofs``): ``node,dof`` a line (``27,ux``; dof a name or 1..6), an
ANSYS mapping file (``equation node dof`` a line, ``UX``, ``ROTZ``), or one
label a line.  Nodes: ``id,x,y[,z]`` a line; elements: ``name,node_i,node_j``
a line.  A header line is allowed in the CSV files.  Every problem names the
file and, for a malformed entry, its line.
"""

from __future__ import annotations

import io
import re
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.io
import scipy.sparse as sp

from ..errors import InputError
from ..tolerances import MAX_DOFS, MODES_MEMORY_LIMIT

FORMATS = ("auto", "matrix_market", "npz", "abaqus", "nastran_dmig", "harwell_boeing", "text")
DOF_NAMES = ("ux", "uy", "uz", "rx", "ry", "rz")
SCALAR = "s"        # a scalar point (Nastran SPOINT, component 0; a Craig–Bampton modal coordinate): "<id>.s"
_ANSYS_DOFS = {"ux": "ux", "uy": "uy", "uz": "uz", "rotx": "rx", "roty": "ry", "rotz": "rz"}
_HB_TYPE = re.compile(r"^[RCPI][SUHZR][AE]$", re.IGNORECASE)


@dataclass(frozen=True, eq=False)
class MatrixFile:
    """A matrix read from a file, with the (node, dof) of each row if the file carries them."""

    matrix: sp.csr_matrix
    format: str
    dofs: tuple[tuple[str, str], ...] | None = None


def _err(field: str, path: Path, message: str, line: int | None = None) -> InputError:
    where = f"{path.name}, line {line}" if line is not None else path.name
    return InputError(field, f"{where}: {message}")


def _text(path: Path, field: str) -> str:
    """The file's text; one that is not UTF-8 is refused naming the line and column of its first bad byte."""
    try:
        data = path.read_bytes()
    except OSError as err:
        raise _err(field, path, f"cannot read ({err.strerror or err})") from None
    try:
        return data.decode("utf-8", errors="strict")
    except UnicodeDecodeError as err:
        line, column = _position(data, err.start)
        kind = "a binary file" if b"\x00" in data[:4096] else "text in another encoding: save it as UTF-8"
        raise _err(field, path, f"not a UTF-8 text file (byte 0x{data[err.start]:02x} at column {column}): "
                                f"{kind}", line) from None


def _position(data, start: int) -> tuple[int, int]:
    """(line, column), both from 1, of character or byte ``start`` of ``data`` (str or bytes)."""
    nl = b"\n" if isinstance(data, bytes) else "\n"
    return data.count(nl, 0, start) + 1, start - (data.rfind(nl, 0, start) + 1) + 1


# -- detection ---------------------------------------------------------------
def detect_format(path: Path, field: str) -> str:
    """The matrix format of ``path`` from its content.

    Dense ``text`` is never detected: a file of whitespace-separated numbers
    is as well a headerless coordinate list (``i j value`` a line, a 3-column
    dense matrix looks the same), a Matrix Market body without its banner or
    a vector, and a guess would read any of them silently as something else.
    ``format = "text"`` says what it is.

    Raises
    ------
    InputError
        Naming the file when no format matches.
    """
    if not path.is_file():
        raise InputError(field, f"file not found: {path}")
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if head.startswith(b"PK"):
        return "npz"
    text = head.decode("latin-1")
    if text.lstrip().startswith("%%MatrixMarket"):
        return "matrix_market"
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if any(re.match(r"^DMIG[\s*,]", ln, re.IGNORECASE) for ln in lines[:50] if not ln.startswith("$")):
        return "nastran_dmig"
    if len(lines) >= 4 and _HB_TYPE.match(lines[2][:3]) and len(lines[1].split()) >= 4 \
            and all(tok.isdigit() for tok in lines[1].split()):
        return "harwell_boeing"
    data = [ln for ln in lines if not ln.lstrip().startswith("*")]
    data = data[:-1] if len(head) == 4096 else data          # the last line may be cut off
    if data and _abaqus_fields(data[0].rstrip().rstrip(",")) is not None:   # the reader checks the rest
        return "abaqus"
    raise _err(field, path, "unrecognised matrix format (Matrix Market, npz, Abaqus *MATRIX GENERATE, "
                            "Nastran DMIG punch, Harwell-Boeing); give format = ... (a dense matrix as "
                            "whitespace-separated text: format = \"text\", never detected)")


def _abaqus_fields(line: str):
    parts = [p.strip() for p in line.split(",")]
    if len(parts) != 5:
        return None
    try:
        return parts[0], int(parts[1]), parts[2], int(parts[3]), float(parts[4])
    except ValueError:
        return None


# -- matrices ----------------------------------------------------------------
def read_matrix_file(path: Path, fmt: str, field: str, role: str = "") -> MatrixFile:
    """Read one matrix file.

    Parameters
    ----------
    path : Path
    fmt : str
        One of :data:`FORMATS`.
    field : str
        The configuration field (``"model.mass"``) for messages.
    role : str
        ``"mass"``, ``"stiffness"`` or ``"damping"``: picks the DMIG matrix of
        a punch file holding several (the one whose name starts with M, K, B).

    Returns
    -------
    MatrixFile

    Raises
    ------
    InputError
        Naming the file (and the line of a malformed entry); also when the
        file is of another format than ``fmt``.
    """
    if fmt not in FORMATS:
        raise InputError("model.format", f"unknown format {fmt!r} (one of: {', '.join(FORMATS)})")
    if not path.is_file():
        raise InputError(field, f"file not found: {path}")
    found = detect_format_quiet(path)
    if fmt == "auto":
        fmt = detect_format(path, field)
    elif found is not None and found != fmt:
        raise _err(field, path, f"is {_article(found)} {found} file, not {fmt} (format = {fmt!r})")
    reader = {"matrix_market": _read_mm, "npz": _read_npz, "abaqus": _read_abaqus,
              "nastran_dmig": _read_dmig, "harwell_boeing": _read_hb, "text": _read_text}[fmt]
    return reader(path, field, role)


def detect_format_quiet(path: Path) -> str | None:
    try:
        return detect_format(path, "")
    except InputError:
        return None


def _read_mm(path: Path, field: str, role: str) -> MatrixFile:
    _check_mm_size(path, field)
    try:
        A = scipy.io.mmread(str(path))
    except Exception as err:        # scipy's messages: malformed header, bad entry
        raise _err(field, path, f"malformed Matrix Market file ({err})") from None
    if np.iscomplexobj(A.data if sp.issparse(A) else A):
        raise _err(field, path, "complex matrix: M and K must be real")
    return MatrixFile(sp.csr_matrix(A, dtype=float), "matrix_market")


def _check_mm_size(path: Path, field: str) -> None:
    """Refuse a Matrix Market file by its header, before anything is allocated, whatever its name (``.dat``
    as ``.mtx``): more rows or columns than :data:`~cmsoc.tolerances.MAX_DOFS`, a dense (``array``) body
    or coordinate entries of more than :data:`~cmsoc.tolerances.MODES_MEMORY_LIMIT`, or more entries than
    the file can hold (a coordinate entry takes at least 6 bytes: ``1 1 1`` and its line end)."""
    try:
        rows, cols, entries, layout, kind, symmetry = scipy.io.mminfo(str(path))
    except Exception as err:        # noqa: BLE001  scipy's messages: malformed header
        raise _err(field, path, f"malformed Matrix Market header ({str(err)[:120]})") from None
    if kind in ("complex", "pattern"):
        raise _err(field, path, f"a {kind} Matrix Market file; M, K and C must be real")
    if max(rows, cols) > MAX_DOFS:
        raise _err(field, path, f"{rows:,} × {cols:,} is above the limit of {MAX_DOFS:,} DOFs")
    if layout == "array":
        need = 8.0 * rows * cols
        if need > MODES_MEMORY_LIMIT:
            raise _err(field, path, f"a dense {rows:,} × {cols:,} matrix needs {need / 2**30:.1f} GiB (limit "
                                    f"{MODES_MEMORY_LIMIT / 2**30:.0f} GiB); export it sparse (coordinate)")
        return
    size = path.stat().st_size
    if entries > size // 6:
        raise _err(field, path, f"the header declares {entries:,} entries, more than a file of {size:,} bytes "
                                "can hold (truncated?)")
    need = 24.0 * entries * (1 if symmetry == "general" else 2)         # (row, column, value) each, mirrored
    if need > MODES_MEMORY_LIMIT:
        raise _err(field, path, f"{entries:,} entries need {need / 2**30:.1f} GiB (limit "
                                f"{MODES_MEMORY_LIMIT / 2**30:.0f} GiB)")


def check_npz_size(path: Path, field: str) -> None:
    """Refuse an npz above :data:`~cmsoc.tolerances.MAX_DOFS` from its stored shape before it is loaded: a
    sparse file's ``shape`` array (a COO file of one entry declaring 1e8 × 1e8 would allocate its CSR row
    pointers), or the header of a single dense array (compressed, a file of kilobytes can declare GiBs),
    whose float64 entries must also fit :data:`~cmsoc.tolerances.MODES_MEMORY_LIMIT`.  Both routes to an
    npz (:func:`read_matrix_file` and :func:`cmsoc.model.matrices.read_matrix`) check it here."""
    dense = False
    try:
        with zipfile.ZipFile(str(path)) as z:
            names = z.namelist()
            if "shape.npy" in names:
                with z.open("shape.npy") as fh:
                    shape = tuple(int(v) for v in np.lib.format.read_array(fh, allow_pickle=False))
            elif len(names) == 1 and names[0].endswith(".npy"):
                with z.open(names[0]) as fh:
                    major, _ = np.lib.format.read_magic(fh)
                    header = (np.lib.format.read_array_header_1_0 if major == 1 else
                              np.lib.format.read_array_header_2_0)
                    shape, dense = tuple(int(d) for d in header(fh)[0]), True
            else:
                return
    except Exception:               # noqa: BLE001  not an npz we can read: the readers below say what it is
        return
    dims = " × ".join(f"{d:,}" for d in shape)
    if shape and max(shape) > MAX_DOFS:
        raise _err(field, path, f"{dims} is above the limit of {MAX_DOFS:,} DOFs")
    need = 8.0 * float(np.prod([float(d) for d in shape])) if dense else 0.0
    if need > MODES_MEMORY_LIMIT:
        raise _err(field, path, f"a dense {dims} matrix needs {need / 2**30:.1f} GiB (limit "
                                f"{MODES_MEMORY_LIMIT / 2**30:.0f} GiB); save it sparse (scipy.sparse.save_npz)")


def _read_npz(path: Path, field: str, role: str) -> MatrixFile:
    check_npz_size(path, field)
    try:
        return MatrixFile(sp.load_npz(str(path)).tocsr().astype(float), "npz")
    except (ValueError, KeyError, zipfile.BadZipFile, OSError):
        pass
    try:
        with np.load(str(path)) as data:
            if len(data.files) != 1:
                raise _err(field, path, f"expected one array, found {data.files}")
            return MatrixFile(sp.csr_matrix(np.asarray(data[data.files[0]], dtype=float)), "npz")
    except InputError:
        raise
    except Exception as err:
        raise _err(field, path, f"malformed npz file ({err})") from None


def _dof_name(code: int, field: str, path: Path, line: int | None, scalar: bool = True) -> str:
    if 1 <= code <= 6:
        return DOF_NAMES[code - 1]
    if code == 0 and scalar:
        return SCALAR
    raise _err(field, path, f"DOF {code} is not a structural DOF (1..6 = ux uy uz rx ry rz"
                            f"{', 0 = a scalar point' if scalar else ''})", line)


def _read_abaqus(path: Path, field: str, role: str) -> MatrixFile:
    text = _text(path, field)
    rows = []
    numbers = []
    for k, ln in enumerate(text.splitlines(), start=1):
        s = ln.strip()
        if not s or s.startswith("*"):
            continue
        f = _abaqus_fields(s.rstrip(","))
        if f is None:
            raise _err(field, path, f"expected 'node_i, dof_i, node_j, dof_j, value', got {s[:60]!r}", k)
        if not np.isfinite(f[4]):
            raise _err(field, path, f"non-finite value {f[4]}", k)
        rows.append((f[0], _dof_name(f[1], field, path, k, False), f[2], _dof_name(f[3], field, path, k, False), k))
        numbers.append(f[4])
    if not rows:
        raise _err(field, path, "no matrix entries")
    a = np.array([(r[0], r[1]) for r in rows], dtype=object)
    b = np.array([(r[2], r[3]) for r in rows], dtype=object)
    dofs = sort_dofs({(n, d) for n, d in a} | {(n, d) for n, d in b})
    index = {dof: i for i, dof in enumerate(dofs)}
    i = np.array([index[(n, d)] for n, d in a])
    j = np.array([index[(n, d)] for n, d in b])
    v = np.array(numbers)
    return MatrixFile(_symmetric_from_entries(i, j, v, len(dofs), field, path, [r[4] for r in rows]),
                      "abaqus", tuple(dofs))


def _symmetric_from_entries(i, j, v, n, field, path, lines) -> sp.csr_matrix:
    """Entries of one triangle or both -> the full symmetric matrix.

    With one triangle each off-diagonal entry is mirrored; with both, the
    mirrored entries must agree (the symmetry check of M and K follows).
    """
    key = np.minimum(i, j) * n + np.maximum(i, j)
    _, first, counts = np.unique(key, return_index=True, return_counts=True)
    if np.any(counts > 2) or np.any((counts == 2) & (i[first] == j[first])):
        bad = first[np.flatnonzero((counts > 2) | ((counts == 2) & (i[first] == j[first])))[0]]
        raise _err(field, path, "entry given more than once", lines[bad])
    upper, lower = np.any(i < j), np.any(i > j)
    if upper and lower:        # both triangles: take them as given
        A = sp.coo_matrix((v, (i, j)), shape=(n, n))
    else:
        off = i != j
        A = sp.coo_matrix((np.concatenate([v, v[off]]), (np.concatenate([i, j[off]]), np.concatenate([j, i[off]]))),
                          shape=(n, n))
    return A.tocsr()


def _read_dmig(path: Path, field: str, role: str) -> MatrixFile:
    """A DMIG punch file, read by pyyeti once :func:`_dmig_cards` has checked it: every problem pyyeti
    would meet as a Python exception (a byte that is not text, a card with too few fields, a blank or a
    word where a number belongs) is named here by its line and card."""
    try:
        from pyyeti.nastran import bulk
    except ImportError:
        raise _err(field, path, "reading Nastran DMIG needs pyyeti: pip install 'cmsoc[nastran]'") from None
    text = _punch_text(path, field)
    if not _dmig_cards(text, field, path, bulk):
        raise _err(field, path, "no DMIG matrix found")
    try:
        found = bulk.rddmig(io.StringIO(text), square=True)      # a text handle: read as a punch, no INCLUDEs
    except Exception:               # noqa: BLE001  what the checks above do not know: said without pyyeti's words
        raise _err(field, path, "malformed DMIG punch file: pyyeti cannot assemble its matrices from the cards "
                                "(their fields passed the checks of header and column cards)") from None
    names = list(found)
    letter = {"mass": "M", "stiffness": "K", "damping": "B"}.get(role, "")
    if len(names) == 1:
        name = names[0]
        other = {"M": "mass", "K": "stiffness", "B": "damping"}.get(name[:1].upper())
        if letter and other is not None and other != role:        # a file of K only given as the mass, say
            raise _err(field, path, f"holds only DMIG {name.upper()}, by its name the {other} matrix, not the "
                                    f"{role} (a DMIG name starting with M / K / B is the mass / stiffness / damping)")
    else:
        hits = [n for n in names if n.upper().startswith(letter)] if letter else []
        if len(hits) != 1:
            raise _err(field, path, f"holds DMIG matrices {', '.join(names)}: cannot tell which is the {role} "
                                    "matrix (one name starting with M / K / B, or one matrix a file)")
        name = hits[0]
    df = found[name]
    if list(df.index) != list(df.columns):
        raise _err(field, path, f"DMIG {name} is not square over one set of DOFs")
    dofs = []
    for grid, comp in df.index:
        dofs.append((str(int(grid)), _dof_name(int(comp), field, path, None)))   # component 0: a scalar point
    A = sp.csr_matrix(np.asarray(df.to_numpy(), dtype=float))
    return MatrixFile(A, "nastran_dmig", tuple(dofs))


# A control character other than tab and the line ends (NUL, ESC, form feed...): a punch file is text
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f]")
_DMIG_FORMS = {1: "square", 2: "rectangular", 6: "symmetric", 9: "rectangular"}


def _punch_text(path: Path, field: str) -> str:
    """A punch file's text: UTF-8 (ASCII, as Nastran writes it) without control characters."""
    text = _text(path, field)
    bad = _CONTROL.search(text)
    if bad is not None:
        line, column = _position(text, bad.start())
        code = ord(bad.group())
        what = "a NUL byte" if code == 0 else f"the control character 0x{code:02x}"
        raise _err(field, path, f"{what} at column {column}: a DMIG punch file is text (a binary file, or "
                                "damaged text)", line)
    return text


@dataclass(frozen=True)
class _Card:
    """A DMIG card as pyyeti's ``rdcards`` reads it: its fields after the card name (a blank is ""), the
    line of its first field and the fields a line holds (8: small field and free field; 4: large field),
    so that field k lies on line ``line + k // per_line``."""

    fields: list
    line: int
    per_line: int

    def line_of(self, k: int) -> int:
        return self.line + k // self.per_line


def _dmig_cards(text: str, field: str, path: Path, bulk) -> list[_Card]:
    """The DMIG cards of a punch file, checked as pyyeti's ``rddmig`` needs them.

    Each matrix is a header card (NAME, 0, IFO, TIN, TOUT, POLAR, -, NCOL) followed by its column cards
    (NAME, GJ, CJ, -, then G, C, value for each row entry).  Refused, naming the line: an INCLUDE (not
    followed), a card without a name, a matrix whose first card is not its header, a header with too few
    fields or of another form or type (complex), a second header, a header without columns, a matrix
    given in two places, and in a column card a field missing, blank or not a number where a grid, a
    component (0..6) or a finite value belongs.
    """
    starts = []
    for k, raw in enumerate(text.split("\n"), start=1):          # the lines rdcards takes as card starts
        line = raw.expandtabs()
        low = line.lower()
        if low.startswith("include"):
            raise _err(field, path, "an INCLUDE in a DMIG punch file is not followed: give the included "
                                    "DMIG cards in the file itself", k)
        if low.startswith("dmig"):
            large = "," not in line and "*" in line[:72].rstrip()[:8]
            starts.append((k, 4 if large else 8))
    if not starts:
        return []
    try:
        raw_cards = bulk.rdcards(io.StringIO(text), name="dmig", return_var="list", blank="")
    except Exception:               # noqa: BLE001  pyyeti's words: the line is the first card's
        raise _err(field, path, "malformed DMIG punch file: its cards cannot be split into fields",
                   starts[0][0]) from None
    if len(raw_cards) != len(starts):
        raise _err(field, path, f"malformed DMIG punch file: {len(starts)} lines start a DMIG card, "
                                f"{len(raw_cards)} cards were read")
    cards = [_Card(list(c), k, per) for c, (k, per) in zip(raw_cards, starts)]
    seen: dict[str, int] = {}
    i = 0
    while i < len(cards):
        head = cards[i]
        name = _dmig_name(head, field, path)
        key = name.lower()
        if key in seen:
            raise _err(field, path, f"DMIG {name} again (its header card is at line {seen[key]}): a matrix's "
                                    "column cards must follow its header card", head.line)
        seen[key] = head.line
        form = _dmig_header(head, name, field, path)
        j = i + 1
        while j < len(cards) and isinstance(cards[j].fields[0], str) and cards[j].fields[0].lower() == key:
            _dmig_column(cards[j], name, form, head.line, field, path)
            j += 1
        if j == i + 1:
            raise _err(field, path, f"DMIG {name} has a header card but no column cards (a truncated file?)",
                       head.line)
        i = j
    return cards


def _dmig_name(card: _Card, field: str, path: Path) -> str:
    name = card.fields[0] if card.fields else ""
    if not isinstance(name, str) or not name:
        got = "nothing" if name == "" else repr(name)
        raise _err(field, path, f"a DMIG card without a matrix name: its field 2 holds {got}, a name such as "
                                "KAAX expected", card.line)
    return name


def _dmig_header(card: _Card, name: str, field: str, path: Path) -> int:
    """The form IFO of a header card, its fields checked."""
    f = card.fields
    first = f[1] if len(f) > 1 else ""
    if isinstance(first, int) and first > 0:
        raise _err(field, path, f"the first DMIG {name} card is a column card (GJ = {first}): the header card "
                                f"(DMIG, {name}, 0, IFO, TIN, ...) must come first", card.line)
    if first == "":
        raise _err(field, path, f"the first DMIG {name} card has too few fields: its header card (DMIG, {name}, 0, "
                                "IFO, TIN, ...) expected", card.line)
    if first != 0:
        raise _err(field, path, f"the first DMIG {name} card has {first!r} in field 3: its header card (DMIG, "
                                f"{name}, 0, IFO, TIN, ...) expected", card.line)
    if len(f) < 4 or f[2] == "" or f[3] == "":
        raise _err(field, path, f"the DMIG {name} header card has too few fields: after {name} and 0 it needs "
                                "the form IFO (1, 2, 6 or 9) and the type TIN (1 or 2: real)", card.line)
    form, kind = f[2], f[3]
    if form not in _DMIG_FORMS or not isinstance(form, int):
        raise _err(field, path, f"the DMIG {name} header card has the form IFO = {form!r}: 1 (square), 6 "
                                "(symmetric), 2 or 9 (rectangular) expected", card.line_of(2))
    if kind in (3, 4) and isinstance(kind, int):
        raise _err(field, path, f"DMIG {name} is complex (TIN = {kind}): M, K and C must be real", card.line_of(3))
    if kind not in (1, 2) or not isinstance(kind, int):
        raise _err(field, path, f"the DMIG {name} header card has the type TIN = {kind!r}: 1 or 2 (real) expected",
                   card.line_of(3))
    ncol = f[7] if len(f) > 7 else ""
    if form == 9 and not (isinstance(ncol, int) and ncol > 0):
        raise _err(field, path, f"DMIG {name} has the form IFO = 9 but no column count NCOL (field 9)",
                   card.line_of(7))
    return form


def _dmig_column(card: _Card, name: str, form: int, header: int, field: str, path: Path) -> None:
    """A column card's fields: GJ, CJ, a blank, then (G, C, value[, blank]) for each row entry."""
    f = card.fields
    if len(f) < 3 or f[1] == "" or f[2] == "":
        raise _err(field, path, f"a DMIG {name} column card has too few fields: it needs the grid GJ and the "
                                "component CJ of its column", card.line)
    gj, cj = f[1], f[2]
    if gj == 0:
        raise _err(field, path, f"a second DMIG {name} header card (the first at line {header}): one header "
                                "card a matrix", card.line)
    _dmig_id(gj, f"the grid GJ of a DMIG {name} column card", card.line_of(1), form == 9, field, path)
    _dmig_component(cj, f"DMIG {name} column {gj}", card.line_of(2), form == 9, field, path)
    if len(f) > 3 and f[3] != "":
        raise _err(field, path, f"the field after CJ of the DMIG {name} column {gj}-{cj} holds {f[3]!r}: it is "
                                "blank, the row entries (G, C, value) follow it", card.line_of(3))
    column = f"DMIG {name} column {gj}-{cj}"
    for k in range(4, len(f), 4):
        entry = f[k:k + 3]
        what = f"row entry {(k - 4) // 4 + 1} of {column}"
        if len(entry) < 3 or "" in entry:
            missing = [w for w, v in zip(("grid G", "component C", "value"), entry + [""] * 3) if v == ""]
            raise _err(field, path, f"{what} has no {' and no '.join(missing)} (grid, component and value "
                                    "expected; a truncated card?)", card.line_of(k + len(entry) if len(entry) < 3
                                                                                 else k + entry.index("")))
        g, c, value = entry
        _dmig_id(g, f"the grid G of {what}", card.line_of(k), False, field, path)
        _dmig_component(c, what, card.line_of(k + 1), False, field, path)
        if isinstance(value, str) or not np.isfinite(value):
            raise _err(field, path, f"the value of {what} is {value!r}: a finite number expected",
                       card.line_of(k + 2))


def _dmig_id(value, what: str, line: int, column_number: bool, field: str, path: Path) -> None:
    if not isinstance(value, int) or value <= 0:
        noun = "column number" if column_number else "grid or scalar point number"
        raise _err(field, path, f"{what} is {value!r}: a positive {noun} expected", line)


def _dmig_component(value, what: str, line: int, rectangular: bool, field: str, path: Path) -> None:
    if not isinstance(value, int):
        raise _err(field, path, f"the component of {what} is {value!r}: 0 (a scalar point) to 6 expected", line)
    if not rectangular:
        _dof_name(value, field, path, line)


_FORTRAN = re.compile(r"\(\s*(?:\d+P\s*,?\s*)?(\d*)\s*([IEDFG])\s*(\d+)(?:\.\d+)?\s*\)", re.IGNORECASE)


def _fortran_fields(lines: list[str], fmt: str, count: int, kind, field, path, first_line: int) -> np.ndarray:
    m = _FORTRAN.match(fmt.strip())
    if m is None:
        raise _err(field, path, f"unsupported Fortran format {fmt.strip()!r}", first_line)
    per, width = int(m.group(1) or 1), int(m.group(3))
    out = []
    convert = lambda tok: kind(tok.replace("D", "E").replace("d", "e"))
    for k, ln in enumerate(lines):
        for c in range(per):
            tok = ln[c * width:(c + 1) * width].strip()
            if not tok:
                continue
            try:
                out.append(convert(tok))
            except ValueError:
                # fields narrower than the format says but blank-separated (scipy.io.hb_write declares
                # E25.16 and writes 24 characters): read the block by whitespace if that is unambiguous
                try:
                    out = [convert(t) for ln2 in lines for t in ln2.split()]
                except ValueError:
                    raise _err(field, path, f"malformed entry {tok!r}", first_line + k) from None
                if len(out) != count:
                    raise _err(field, path, f"malformed entry {tok!r}", first_line + k) from None
                return np.array(out)
    if len(out) < count:
        raise _err(field, path, f"expected {count} entries from line {first_line}, found {len(out)}")
    return np.array(out[:count])


def _read_hb(path: Path, field: str, role: str) -> MatrixFile:
    lines = _text(path, field).splitlines()
    try:
        totcrd, ptrcrd, indcrd, valcrd, *rest = (int(x) for x in lines[1].split())
        mxtype = lines[2][:3].upper()
        nrow, ncol, nnz = (int(x) for x in lines[2][3:].split()[:3])
        ptrfmt, indfmt, valfmt = lines[3][:16], lines[3][16:32], lines[3][32:52]
    except (IndexError, ValueError):
        raise _err(field, path, "malformed Harwell-Boeing header (lines 1-4)") from None
    rhscrd = rest[0] if rest else 0
    if max(nrow, ncol) > MAX_DOFS:
        raise _err(field, path, f"{nrow:,} × {ncol:,} is above the limit of {MAX_DOFS:,} DOFs", 3)
    if mxtype[0] != "R" or mxtype[2] != "A":
        raise _err(field, path, f"matrix type {mxtype}: only real assembled matrices (RUA, RSA) are supported", 3)
    if mxtype[1] not in "SU":
        raise _err(field, path, f"matrix type {mxtype}: M and K must be symmetric (RSA) or stored in full (RUA)", 3)
    start = 4 + (1 if rhscrd > 0 else 0)
    p0, i0, v0 = start, start + ptrcrd, start + ptrcrd + indcrd
    ptr = _fortran_fields(lines[p0:i0], ptrfmt, ncol + 1, int, field, path, p0 + 1) - 1
    ind = _fortran_fields(lines[i0:v0], indfmt, nnz, int, field, path, i0 + 1) - 1
    val = _fortran_fields(lines[v0:v0 + valcrd], valfmt, nnz, float, field, path, v0 + 1)
    if ptr[0] != 0 or np.any(np.diff(ptr) < 0) or ptr[-1] != nnz or np.any((ind < 0) | (ind >= nrow)):
        raise _err(field, path, "inconsistent column pointers or row indices")
    A = sp.csc_matrix((val, ind, ptr), shape=(nrow, ncol))
    if mxtype[1] == "S":
        coo = A.tocoo()
        if np.any(coo.row < coo.col) and np.any(coo.row > coo.col):
            raise _err(field, path, "RSA file holds entries of both triangles")
        A = A + A.T - sp.diags(A.diagonal())
    return MatrixFile(sp.csr_matrix(A, dtype=float), "harwell_boeing")


_TEXT_CHUNK = 1 << 20


def _data_lines(path: Path, field: str):
    """(line number, fields) of the lines of a text matrix that hold numbers (``#`` comments and blank
    lines skipped), read line by line: nothing is held but the current line."""
    try:
        with open(path, encoding="utf-8", errors="strict") as fh:
            for k, ln in enumerate(fh, start=1):
                parts = ln.split("#", 1)[0].split()
                if parts:
                    yield k, parts
    except UnicodeDecodeError:
        raise _err(field, path, "not a UTF-8 text file") from None
    except OSError as err:
        raise _err(field, path, f"cannot read ({err.strerror or err})") from None


def _first_row_width(path: Path, field: str) -> tuple[int, int]:
    """(line number, number of fields) of the first data line of a text matrix, counted in chunks so that
    a single enormous line is not read whole."""
    try:
        fh = open(path, "rb")
    except OSError as err:
        raise _err(field, path, f"cannot read ({err.strerror or err})") from None
    with fh:
        line, count, inside, comment, seen = 1, 0, False, False, False
        while True:
            chunk = fh.read(_TEXT_CHUNK)
            if not chunk:
                return (line, count) if seen else (0, 0)
            for tok in re.split(rb"(\n|#)", chunk):
                if tok == b"\n":
                    if seen:
                        return line, count
                    line, comment, inside = line + 1, False, False
                elif tok == b"#":
                    comment, inside = True, False
                elif tok and not comment:
                    words = tok.split()
                    if words:
                        # a word continued from the previous piece is not counted twice
                        count += len(words) - (1 if inside and not tok[:1].isspace() else 0)
                        seen = True
                    inside = not tok[-1:].isspace()


def _bad_text_entry(path: Path, field: str, n: int) -> InputError:
    """The first line of a text matrix that is ragged, not numeric or not finite (the slow scan after
    the fast parser failed)."""
    rows = 0
    for k, parts in _data_lines(path, field):
        rows += 1
        if rows > n:
            return _err(field, path, f"more than {_count(n, 'row')}, but the first row has {_count(n, 'entry')}: "
                                     "a dense matrix must be square", k)
        if len(parts) != n:
            return _err(field, path, f"{_count(len(parts), 'entry')}, but the first row has {n} (ragged rows)", k)
        for c, tok in enumerate(parts, start=1):
            try:
                v = float(tok)
            except ValueError:
                hint = " (entries are separated by blanks, not commas)" if "," in tok else ""
                return _err(field, path, f"entry {c} is not a number: {tok[:40]!r}{hint}", k)
            if not np.isfinite(v):
                return _err(field, path, f"entry {c} is not finite ({tok[:40]})", k)
    return _err(field, path, f"{_count(rows, 'row')} of {_count(n, 'entry')}: a dense matrix must be square")


def _count(k: int, noun: str) -> str:
    return f"{k:,} {noun}" if k == 1 else f"{k:,} {noun[:-1] + 'ies' if noun.endswith('y') else noun + 's'}"


def _read_text(path: Path, field: str, role: str) -> MatrixFile:
    """A dense matrix as whitespace-separated text (``format = "text"``), one row a line.

    The size is taken from the first row before anything is read: above
    :data:`~cmsoc.tolerances.MAX_DOFS` columns, or a dense float64 matrix of
    more than :data:`~cmsoc.tolerances.MODES_MEMORY_LIMIT`, is refused with the
    number.  Ragged or extra rows, non-numeric and non-finite entries are
    refused with their line.
    """
    first, n = _first_row_width(path, field)
    if n == 0:
        raise _err(field, path, "no matrix entries (a dense matrix: one row of numbers a line)")
    if n > MAX_DOFS:
        raise _err(field, path, f"the first row has {n:,} entries: a {n:,} × {n:,} matrix is above the limit "
                                f"of {MAX_DOFS:,} DOFs", first)
    need = 8 * n * n
    if need > MODES_MEMORY_LIMIT:
        raise _err(field, path, f"the first row has {n:,} entries: a dense {n:,} × {n:,} matrix needs "
                                f"{need / 2**30:.1f} GiB (limit {MODES_MEMORY_LIMIT / 2**30:.0f} GiB); export it "
                                "sparse (Matrix Market coordinate, npz)", first)
    try:
        # the C parser; max_rows n + 1 (data rows only) bounds what a longer file costs
        with warnings.catch_warnings():     # NumPy's note that comment lines do not count towards max_rows
            warnings.simplefilter("ignore", UserWarning)
            A = np.loadtxt(path, dtype=float, comments="#", ndmin=2, max_rows=n + 1, encoding="utf-8")
    except UnicodeDecodeError:
        raise _err(field, path, "not a UTF-8 text file") from None
    except (ValueError, IndexError):
        raise _bad_text_entry(path, field, n) from None
    except OSError as err:
        raise _err(field, path, f"cannot read ({err.strerror or err})") from None
    if A.shape != (n, n) or not np.all(np.isfinite(A)):
        raise _bad_text_entry(path, field, n)
    return MatrixFile(sp.csr_matrix(A), "text")


def sort_dofs(dofs) -> list[tuple[str, str]]:
    """(node, dof) pairs by node (numerically where the ids are numbers), then in DOF order ux .. rz."""
    def key(p):
        node, dof = p
        return (0, int(node), "") if node.isdigit() else (1, 0, node), DOF_NAMES.index(dof) if dof in DOF_NAMES else 9
    return sorted(dofs, key=key)


# -- DOF maps, nodes, elements --------------------------------------------------
def _csv_rows(path: Path, field: str):
    """(line number, fields) of the non-empty, non-comment lines of a CSV file."""
    if not path.is_file():
        raise InputError(field, f"file not found: {path}")
    out = []
    for k, ln in enumerate(_text(path, field).splitlines(), start=1):
        s = ln.strip()
        if not s or s.startswith("#"):
            continue
        out.append((k, [p.strip() for p in s.split(",")]))
    return out


def read_dof_map(path: Path, field: str = "model.dofs") -> list[str] | list[tuple[str, str]]:
    """A DOF map: ``[(node, dof), ...]`` (``node,dof`` lines or an ANSYS mapping file) or plain labels.

    Raises
    ------
    InputError
        Naming the file and line of an unknown DOF name or a duplicate.
    """
    rows = _csv_rows(path, field)
    if not rows:
        raise _err(field, path, "empty DOF map")
    pairs: list[tuple[str, str]] = []
    if all(len(f) == 1 for _, f in rows):
        ws = [(k, f[0].split()) for k, f in rows]
        body = [(k, t) for k, t in ws if t[0].isdigit()]          # ANSYS: a header, then "equation node dof"
        if body and all(len(t) == 3 and t[2].lower() in _ANSYS_DOFS for _, t in body):
            for k, (eq, node, dof) in body:
                if int(eq) != len(pairs) + 1:
                    raise _err(field, path, f"equation {eq} out of order (expected {len(pairs) + 1})", k)
                pairs.append((node, _ANSYS_DOFS[dof.lower()]))
            return _unique(pairs, [k for k, _ in body], field, path)
        labels = [f[0] for _, f in rows]
        if len(set(labels)) != len(labels):
            dup = next(lab for lab in labels if labels.count(lab) > 1)
            raise _err(field, path, f"duplicate DOF label {dup!r}")
        return labels
    if [x.lower() for x in rows[0][1]] == ["node", "dof"]:
        rows = rows[1:]
    for k, f in rows:
        if len(f) != 2 or not f[0]:
            raise _err(field, path, f"expected 'node,dof', got {','.join(f)!r}", k)
        dof = f[1].lower()
        if dof.isdigit():
            dof = _dof_name(int(dof), field, path, k)
        elif dof not in DOF_NAMES + (SCALAR,):
            raise _err(field, path, f"unknown DOF {f[1]!r} (one of {', '.join(DOF_NAMES)}, s or 1..6, 0 for a "
                                    "scalar point)", k)
        pairs.append((f[0], dof))
    return _unique(pairs, [k for k, _ in rows], field, path)


def _unique(pairs, lines, field, path):
    seen = {}
    for p, k in zip(pairs, lines):
        if p in seen:
            raise _err(field, path, f"DOF {p[0]}.{p[1]} listed twice (first on line {seen[p]})", k)
        seen[p] = k
    return pairs


def read_nodes(path: Path, field: str = "model.nodes") -> dict[str, np.ndarray]:
    """``id,x,y[,z]`` lines -> {id: coordinates} in file order (all rows of one dimension)."""
    rows = _csv_rows(path, field)
    out: dict[str, np.ndarray] = {}
    dim = None
    for n, (k, f) in enumerate(rows):
        try:
            xyz = np.array([float(x) for x in f[1:]])
        except ValueError:
            if n == 0:          # a header line
                continue
            raise _err(field, path, f"coordinates must be numbers, got {','.join(f[1:])!r}", k) from None
        if len(xyz) not in (2, 3) or not f[0]:
            raise _err(field, path, f"expected 'id,x,y' or 'id,x,y,z', got {','.join(f)!r}", k)
        if not np.all(np.isfinite(xyz)):
            raise _err(field, path, "non-finite coordinate", k)
        dim = dim or len(xyz)
        if len(xyz) != dim:
            raise _err(field, path, f"{len(xyz)} coordinates; the first node has {dim}", k)
        if f[0] in out:
            raise _err(field, path, f"node {f[0]!r} listed twice", k)
        out[f[0]] = xyz
    if not out:
        raise _err(field, path, "no nodes")
    return out


def read_elements(path: Path, field: str = "model.elements") -> list[tuple[str, str, str]]:
    """``name,node_i,node_j`` lines -> [(name, i, j)] (a header line ``name,node_i,node_j`` is skipped)."""
    rows = _csv_rows(path, field)
    if rows and [x.lower() for x in rows[0][1]] == ["name", "node_i", "node_j"]:
        rows = rows[1:]
    out = []
    for k, f in rows:
        if len(f) != 3 or not all(f):
            raise _err(field, path, f"expected 'name,node_i,node_j', got {','.join(f)!r}", k)
        out.append((f[0], f[1], f[2]))
    return out


def _article(word: str) -> str:
    return "an" if word[:1] in "aeiou" else "a"
