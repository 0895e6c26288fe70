"""Atomic file output: write to a temporary file in the same folder, then rename.

An interrupted run leaves either the old file or the new one, never half of it.
A folder of figures is written the same way as a whole (:func:`replaced_folder`):
into a temporary sibling folder that replaces the old one at the end, so an
interrupted run never leaves a mix of old and new figures.  Figures carry no
dates and fixed SVG ids: identical runs write identical bytes.
"""

from __future__ import annotations

import io
import os
import shutil
import signal
import tempfile
from contextlib import contextmanager
from pathlib import Path

FIGURE_SUFFIXES = (".png", ".svg")
CROP_LIMIT = 4.0        # a tight crop box larger than this × the figure is an artist out of place: not cropped


from ..atomic import _umask, atomic_write_bytes, atomic_write_text  # noqa: E402,F401  (re-exported)


def save_figure(fig, stem: str | Path, formats=("png", "svg")) -> list[Path]:
    """Save a matplotlib figure as ``stem.png`` and ``stem.svg`` (atomically, byte-reproducibly:
    no dates in the metadata, a fixed salt for the SVG ids; SVG text stays text)."""
    import matplotlib

    out = []
    metadata = {"svg": {"Date": None}, "png": {"Software": None}, "pdf": {"CreationDate": None}}
    with matplotlib.rc_context({"svg.hashsalt": "cmsoc", "svg.fonttype": "none"}), fixed_layout(fig, 120) as crop:
        for fmt in formats:
            buf = io.BytesIO()
            fig.savefig(buf, format=fmt, dpi=120, metadata=metadata.get(fmt), bbox_inches=crop)
            out.append(atomic_write_bytes(Path(f"{stem}.{fmt}"), buf.getvalue()))
    return out


@contextmanager
def fixed_layout(fig, dpi: float):
    """Lay ``fig`` out once and yield the box to crop every save to, so that each save draws the
    figure once.

    A layout engine runs at every draw, and ``bbox_inches="tight"`` draws twice to find its
    box.  Here a tight-layout engine runs once (at the PNG's resolution, so the draw reuses
    its text measurements) and is set aside, and the crop box (everything drawn, padded by
    ``savefig.pad_inches``) is measured once: the same picture as ``bbox_inches="tight"``,
    nothing clipped.  Other engines (constrained layout) keep running and crop with "tight".
    The figure's engine and resolution are restored afterwards.
    """
    import matplotlib

    engine, old_dpi = fig.get_layout_engine(), fig.dpi
    fig.set_dpi(dpi)
    crop = "tight"
    if getattr(fig, "_cmsoc_fixed", False) and engine is None:
        try:                            # laid out by hand (3-D pictures): drawn as it is, nothing measured
            yield None
        finally:
            fig.set_dpi(old_dpi)
        return
    try:
        if engine is not None and getattr(engine, "adjust_compatible", False):
            engine.execute(fig)
            with matplotlib.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
                fig.set_layout_engine(None)          # no engine: savefig's pre-draw is skipped too
        if fig.get_layout_engine() is None:
            crop = fig.get_tightbbox(fig._get_renderer()).padded(matplotlib.rcParams["savefig.pad_inches"])
            width, height = fig.get_size_inches()
            if not (crop.width <= CROP_LIMIT * width and crop.height <= CROP_LIMIT * height):
                crop = None         # an artist far outside (enormous coordinates): keep the figure's own size
        yield crop
    finally:
        if engine is not None and fig.get_layout_engine() is None:
            fig.set_layout_engine(engine)
        fig.set_dpi(old_dpi)


NAME_MAX = 255 - 24     # a folder's name leaves room for the temporary sibling's ".<name>.<random>.new"


def folder_problem(folder: str | Path, allowed=FIGURE_SUFFIXES, what: str = "figures") -> str | None:
    """Why ``folder`` cannot be (re)placed as a whole by a folder of ``what``, or None.

    It must be a new folder, or an existing one that holds files with the ``allowed``
    suffixes only (it is replaced as a whole), neither the working folder nor one above
    it, in a folder that exists or can be created and written.  A symbolic link to a
    folder is judged (and later written) by its target: the link stays.  ``allowed=None``
    accepts any contents (a folder written file by file).  Never raises for a bad path.
    """
    try:
        return _folder_problem(Path(folder), allowed, what)
    except (OSError, ValueError) as err:              # a name too long, a NUL byte, a permission
        text = str(folder)
        return f"cannot use {text if len(text) <= 80 else text[:77] + '...'}: {getattr(err, 'strerror', None) or err}"


def _folder_problem(folder: Path, allowed, what: str) -> str | None:
    if str(folder) in ("", "."):
        return f"give a folder for the {what}, not the working folder"
    if len(folder.name.encode()) > NAME_MAX:
        return f"the folder name is {len(folder.name.encode())} bytes long, more than the {NAME_MAX} this allows"
    if folder.exists() or folder.is_symlink():
        target = folder.resolve()
        if folder.is_symlink() and not target.exists():
            folder = target                        # a dangling link: its target is created
        elif not target.is_dir():
            return f"{folder} exists and is not a folder"
        else:
            here = Path.cwd().resolve()
            if target == here or target in here.parents:
                return f"{folder} is the working folder or holds it; give a folder of its own for the {what}"
            if allowed is not None:
                others = sorted(p.name for p in target.iterdir() if not (p.is_file() and p.suffix in allowed))
                if others:
                    return (f"{folder} holds other files than {what} ({', '.join(others[:3])}"
                            f"{', ...' if len(others) > 3 else ''}); it is replaced as a whole: give a new or an "
                            "empty folder")
            parent = target.parent
            return None if os.access(parent, os.W_OK | os.X_OK) else f"cannot write in {parent}"
    parent = folder.absolute().parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        return f"{parent} is not a folder"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"cannot write in {parent}"
    return None


@contextmanager
def replaced_folder(folder: str | Path):
    """Yield a new temporary folder beside ``folder``; on success it replaces ``folder`` as a whole
    (for a symbolic link: its target, so the link keeps pointing at the new contents).

    * Interrupted (Ctrl-C, an error): the temporary folder is removed, ``folder`` keeps its old contents.
    * Killed (SIGKILL, power loss): ``folder`` is the old one or the new one, never a mix, never missing —
      the swap is one atomic exchange (Linux ``renameat2(RENAME_EXCHANGE)``; elsewhere two renames under
      the lock) — and what the kill left beside it (``.<name>.*.new`` / ``.old``) is removed by the next
      run.  Each run holds an advisory lock (``flock``) on its temporary folder, so a leftover whose lock
      can be taken belongs to no living run.
    * Concurrent runs on the same folder: each writes its own temporary folder; the swaps are serialised
      by a lock on the parent folder, so the folder ends as one complete report (the last to finish).
    """
    folder = Path(folder).absolute()
    if folder.is_symlink():
        folder = folder.resolve()          # write through a link to a folder: the link stays a link
    folder.parent.mkdir(parents=True, exist_ok=True)
    _remove_leftovers(folder)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".new", dir=folder.parent))
    own = _lock(tmp, wait=True)            # ours while we live: the next run's cleanup leaves it alone
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        blocked = hasattr(signal, "pthread_sigmask")
        if blocked:
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            parent = _lock(folder.parent, wait=True)
            try:
                if folder.exists() and _exchange(tmp, folder):
                    pass                   # tmp now holds the old contents: removed below
                elif folder.exists():
                    old = folder.parent / f"{tmp.name[:-4]}.old"
                    os.rename(folder, old)
                    os.rename(tmp, folder)
                    tmp = old
                else:
                    os.rename(tmp, folder)
            finally:
                os.close(parent)
        finally:
            if blocked:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    finally:
        shutil.rmtree(tmp, ignore_errors=True)      # the unused new folder, or the old contents after a swap
        os.close(own)


def _lock(path: Path, wait: bool) -> int | None:
    """An open descriptor of ``path`` holding an exclusive ``flock`` (released when closed, or when the
    process dies); None when ``wait`` is false and another process holds it."""
    import fcntl
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
    except BlockingIOError:
        os.close(fd)
        return None
    return fd


def _remove_leftovers(folder: Path) -> None:
    """Remove ``.<name>.*.new`` / ``.<name>.*.old`` beside ``folder`` that no living run holds (a killed
    run's temporary folder or old contents)."""
    prefix = f".{folder.name}."
    try:
        entries = [p for p in folder.parent.iterdir() if p.name.startswith(prefix)
                   and p.name.endswith((".new", ".old")) and p.is_dir() and not p.is_symlink()]
    except OSError:
        return
    for p in entries:
        try:
            fd = _lock(p, wait=False)
        except OSError:                     # gone meanwhile
            continue
        if fd is None:
            continue                        # a living run's folder
        try:
            shutil.rmtree(p, ignore_errors=True)
        finally:
            os.close(fd)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 with RENAME_EXCHANGE); False where unavailable."""
    import ctypes
    import sys
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if renameat2(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    return False                            # e.g. a file system without exchange support: two renames
