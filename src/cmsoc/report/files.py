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

    On any error or an interrupt the temporary folder is removed and ``folder``
    keeps its old contents.  Ctrl-C is held back during the two renames.
    """
    folder = Path(folder).absolute()
    if folder.is_symlink():
        folder = folder.resolve()          # write through a link to a folder: the link stays a link
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".new", dir=folder.parent))
    old = None
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        blocked = hasattr(signal, "pthread_sigmask")
        if blocked:
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            if folder.exists():
                old = folder.parent / f"{tmp.name[:-4]}.old"
                os.rename(folder, old)
            os.rename(tmp, folder)
        finally:
            if blocked:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None and old.exists():
            if folder.exists():              # the swap was done: the interrupt came after it
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.rename(old, folder)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
