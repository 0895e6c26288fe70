"""The one checkpoint of the distributed routes: fingerprint, checksum, atomic write, validated load.

A route on Dask (the exhaustive enumeration in chunks, branch and bound's subtrees as tasks) keeps what its
finished tasks found in a checkpoint, so that a run interrupted and resumed from it gives exactly the
result of an uninterrupted run.  Every route writes and reads its checkpoint here: the same file
layout, the same checks, the same messages.  The route gives its name (a :class:`Route`), the inputs of
its fingerprint and its own data; this module knows nothing of models, settings or placement.

What a checkpoint holds
-----------------------
* a header (JSON): the route's ``format`` and ``version``, the problem's ``fingerprint``, a readable
  description of the problem (``problem``: it names what differs when another problem's checkpoint is
  refused), the route's own data (its *payload*: plain JSON, e.g. the finished tasks) and the ``checksum``;
* named numpy arrays: the route's bulk data (a chunk's sets and values), none for some routes.

A route with arrays (:attr:`Route.arrays`) is stored as a numpy ``.npz`` (the header in the array
``meta``; no pickles), one without as the header's JSON text.  :func:`load` reads either.  Every write is
atomic (:func:`cmsoc.atomic.atomic_write_bytes`: a temporary file in the same folder, then ``os.replace``),
so an interrupted run leaves the old checkpoint or the new one, never half of one.

Fingerprint (:func:`fingerprint`): SHA-256 of the route's format and version and of the problem's
definition, in the order the route gives it; its arrays rounded to FINGERPRINT_BITS bits of their largest
entry (:func:`cmsoc.tolerances.rounded_bytes`), so the same problem computed with another BLAS kernel
(another last bit) is the same problem and a changed model is not.  Checksum: SHA-256 of the header (but
its checksum, keys sorted) and of every array's name, type, shape and bytes.

Loading (:func:`load`) refuses, with :class:`~cmsoc.errors.InputError` on ``--resume`` naming the file: a
file that is not a checkpoint of the route (unreadable, empty, another route's), another format version,
a checksum that does not match, another problem's fingerprint (naming what differs), and content the
route's reader finds inconsistent (it raises :class:`Damaged`; helpers: :func:`check_done`,
:func:`differs`).  A checkpoint is used whole or not at all: resuming promises the result of an
uninterrupted run, and a damaged file could only break that promise.

Compatibility: the formats and versions are those of the files written before this module (the
exhaustive route's version 2, branch and bound's version 1), so those files keep loading; a file of
another version is refused naming both versions.
"""

from __future__ import annotations

import hashlib
import io
import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, TypeVar

import numpy as np

from ..atomic import atomic_write_bytes
from ..errors import InputError
from ..tolerances import CHECKPOINT_RTOL, rounded_bytes

__all__ = ["Route", "Checkpoint", "Damaged", "Throttled", "fingerprint", "save", "load", "check_folder",
           "check_done", "differs", "discard_checkpoints", "CHECKPOINT_SECONDS"]

CHECKPOINT_SECONDS = 1.0        # the least wait between two rewrites of a checkpoint (Throttled)
AFRESH = "delete it, or run without --resume to start afresh"
_RESERVED = ("format", "version", "fingerprint", "problem", "checksum")
_ZIP = b"PK"                    # the first bytes of an .npz (a zip archive)

T = TypeVar("T")


@dataclass(frozen=True)
class Route:
    """A route's checkpoint: its ``format`` and ``version`` (in the file and in the fingerprint); its
    ``title`` in messages ("not a cmsoc exhaustive-search checkpoint"); whether it holds ``arrays``
    (stored as ``.npz``, else as JSON text); ``defined_by``: what else defines its problem beyond the
    described sizes (the words when another problem's checkpoint differs in nothing described)."""

    format: str
    version: int
    title: str
    arrays: bool
    defined_by: str


@dataclass(frozen=True, eq=False)
class Checkpoint:
    """A checkpoint as read and checked by :func:`load`: the route's ``payload`` (the header's other
    keys), its ``arrays`` and the described ``problem``."""

    route: Route
    fingerprint: str
    payload: dict
    arrays: Mapping[str, np.ndarray] = field(default_factory=dict)
    problem: dict = field(default_factory=dict)


class Damaged(Exception):
    """Why the content of a checkpoint (checksum and fingerprint correct) cannot be used: raised by a
    route's reader, said by :func:`load` as an InputError naming the file."""


# -- fingerprint and checksum ---------------------------------------------------------------------------
def fingerprint(route: Route, *parts) -> str:
    """SHA-256 of the route's format and version and of ``parts`` in order: an ndarray rounded
    (:func:`~cmsoc.tolerances.rounded_bytes`: another BLAS kernel's last bits are the same problem),
    ``bytes`` as they are, anything else by its ``repr``."""
    h = hashlib.sha256(f"{route.format} {route.version}\n".encode())
    for part in parts:
        if isinstance(part, np.ndarray):
            h.update(rounded_bytes(part))
        elif isinstance(part, bytes):
            h.update(part)
        else:
            h.update(repr(part).encode())
    return h.hexdigest()


def _checksum(header: dict, arrays: Mapping[str, np.ndarray]) -> str:
    """SHA-256 of the header (but its checksum) and of every array: name, type, shape and bytes."""
    h = hashlib.sha256(json.dumps({k: v for k, v in header.items() if k != "checksum"}, sort_keys=True).encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"\n{name} {a.dtype.str} {a.shape}\n".encode())
        h.update(a.tobytes())
    return h.hexdigest()


# -- writing --------------------------------------------------------------------------------------------
def save(path: str | Path, route: Route, key: str, payload: dict, arrays: Mapping[str, np.ndarray] | None = None,
         problem: dict | None = None) -> None:
    """Write the checkpoint ``path`` atomically: the header (``key`` the fingerprint, ``problem`` the
    description, ``payload`` the route's JSON data) and ``arrays``, with the checksum of both.
    InputError (``--out``) when it cannot be written."""
    clash = sorted(set(payload) & set(_RESERVED))
    if clash:
        raise ValueError(f"the payload of a checkpoint cannot hold the key {clash[0]!r}")
    arrays = dict(arrays or {})
    if arrays and not route.arrays:
        raise ValueError(f"the {route.title} checkpoint holds no arrays")
    header = {"format": route.format, "version": route.version, "fingerprint": key, "problem": problem or {},
              **payload}
    header["checksum"] = _checksum(header, arrays)
    if route.arrays:
        buf = io.BytesIO()
        np.savez(buf, meta=np.array(json.dumps(header)), **arrays)
        data = buf.getvalue()
    else:
        data = json.dumps(header).encode()
    try:
        atomic_write_bytes(path, data)
    except OSError as err:
        raise InputError("--out", f"cannot write the checkpoint {path}: {err.strerror or err}") from None


class Throttled:
    """A checkpoint rewrite that runs at most as often as its own cost allows: after a write of w
    seconds the next one waits max(CHECKPOINT_SECONDS, 4w), so rewriting a file that grows with every
    finished task costs at most a fifth of the run (not tasks² writes); :meth:`flush` writes what is
    pending (at the end, and on the way out of an interrupted run).  A run killed outright loses at
    most the tasks of the last wait, which a resumed run computes again."""

    def __init__(self, write: Callable[[], None]):
        self.write, self.next, self.pending = write, 0.0, False

    def __call__(self) -> None:
        now = time.monotonic()
        if now < self.next:
            self.pending = True
            return
        self.write()
        took = time.monotonic() - now
        self.next, self.pending = now + max(CHECKPOINT_SECONDS, 4 * took), False

    def flush(self) -> None:
        if self.pending:
            self.write()
            self.pending = False


def check_folder(path: str | Path, resume: bool, route: Route) -> None:
    """The checkpoint ``path`` can be written: it is not a folder, and its folder is not a file
    (InputError on ``--resume`` or ``--out``, before any work)."""
    path = Path(path)
    where = "--resume" if resume else "--out"
    if path.is_dir():
        raise InputError(where, f"the checkpoint {path} is a folder, not a file: remove or rename it")
    folder = path.parent
    while not (folder.exists() or folder.is_symlink()) and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise InputError(where, f"the checkpoint folder {folder} is a file, not a folder: remove or rename it "
                                f"(the {route.title} route on Dask keeps its checkpoints there)")


def discard_checkpoints(folder: str | Path) -> None:
    """Remove the checkpoint folder of a completed run (``search --resume`` has nothing left to resume)."""
    folder = Path(folder)
    if folder.is_dir() and not folder.is_symlink():
        shutil.rmtree(folder, ignore_errors=True)


# -- reading --------------------------------------------------------------------------------------------
def load(path: str | Path, route: Route, key: str, read: Callable[[Checkpoint], T] | None = None,
         problem: dict | None = None) -> T | Checkpoint:
    """The checkpoint ``path`` of ``route``, checked whole: readable as one, its version, its checksum,
    its fingerprint equal to ``key`` (else the message names what differs from ``problem``); then
    ``read`` (the route's reader: what it returns is returned) checks and decodes its content, raising
    :class:`Damaged` with the reason.  Every refusal is an InputError on ``--resume`` naming the file."""
    path = Path(path)
    header, arrays = _read(path, route)
    if header.get("version") != route.version:
        raise InputError("--resume", f"{path} was written by another version of cmsoc (checkpoint format "
                                     f"{_short(header.get('version'))}, this one reads {route.version}); {AFRESH}")
    if header.get("checksum") != _checksum(header, arrays):
        raise InputError("--resume", f"{path} does not match its checksum: it was changed or damaged after it "
                                     f"was written; {AFRESH}")
    theirs = header.get("problem") if isinstance(header.get("problem"), dict) else {}
    if header.get("fingerprint") != key:
        raise InputError("--resume", f"{path} is the checkpoint of another problem "
                         f"({_difference(theirs, problem or {}, route)}); delete it or run without resuming")
    payload = {k: v for k, v in header.items() if k not in _RESERVED}
    checkpoint = Checkpoint(route, key, payload, arrays, theirs)
    if read is None:
        return checkpoint
    try:
        return read(checkpoint)
    except Damaged as err:
        raise InputError("--resume", f"{path} is not a valid checkpoint: {err}; {AFRESH}") from None


def _read(path: Path, route: Route) -> tuple[dict, dict[str, np.ndarray]]:
    """The header and arrays of the file ``path`` (InputError when it cannot be read as a checkpoint
    of ``route``): an ``.npz`` archive with the header in ``meta``, or the header's JSON text."""
    if path.is_dir():
        raise InputError("--resume", f"the checkpoint {path} is a folder, not a file: remove or rename it")
    try:
        header, arrays = _decode(path)
        if not isinstance(header, dict):
            raise ValueError("not a checkpoint")
        if header.get("format") != route.format:
            other = header.get("format")
            raise ValueError(f"a {_short(other)} file" if isinstance(other, str) else "not a checkpoint")
    except Exception as err:                  # noqa: BLE001 - whatever the file holds, it is not a checkpoint
        why = "an empty file" if path.is_file() and path.stat().st_size == 0 else _first_line(err)
        raise InputError("--resume", f"{path} is not a cmsoc {route.title} checkpoint ({why}); {AFRESH}") from None
    return header, arrays


def _decode(path: Path) -> tuple[object, dict[str, np.ndarray]]:
    with open(path, "rb") as fh:
        head = fh.read(len(_ZIP))
    if head != _ZIP:
        try:
            return json.loads(path.read_bytes().decode("utf-8")), {}
        except UnicodeDecodeError:
            raise ValueError("neither an .npz archive nor text") from None
        except json.JSONDecodeError as err:
            raise ValueError(f"not an .npz archive, nor JSON: {err.msg} at line {err.lineno}, column {err.colno}") \
                from None
    with np.load(path, allow_pickle=False) as z:
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise ValueError("not an .npz archive")
        header = json.loads(str(z["meta"][()]))
        return header, {k: z[k] for k in z.files if k != "meta"}


def _difference(theirs: dict, ours: dict, route: Route) -> str:
    diff = [f"{k} {theirs.get(k)} there, {v} here" for k, v in ours.items() if theirs.get(k) != v]
    return ", ".join(diff) if diff else f"a different {route.defined_by}"


# -- the content checks the routes share -----------------------------------------------------------------
def check_done(done, n: int, what: str) -> list[int]:
    """``done``, the numbers of the finished tasks (``what``: "chunk", "task"), as a list: of
    integers, none twice, each one of the ``n`` of the plan (else :class:`Damaged`)."""
    if not isinstance(done, list) or not all(type(i) is int for i in done):
        raise Damaged(f"its list of finished {what}s is not a list of {what} numbers")
    if len(set(done)) != len(done):
        raise Damaged(f"a {what} is listed as finished twice")
    for i in done:
        if not 0 <= i < n:
            raise Damaged(f"{what} {i} is not one of the plan's {n} {what}s")
    return done


def differs(mine, theirs, floor: float = 0.0) -> np.ndarray:
    """Where a stored value (``theirs``) is not the rescored one (``mine``) to CHECKPOINT_RTOL, relative
    to max(|mine|, ``floor``): another BLAS kernel changes the last bits only, a tampered value more."""
    mine, theirs = np.asarray(mine, float), np.asarray(theirs, float)
    return ~(np.abs(mine - theirs) <= CHECKPOINT_RTOL * np.maximum(np.abs(mine), floor))


def _short(v, limit: int = 80) -> str:
    text = repr(v)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return text[0] if text else type(err).__name__
