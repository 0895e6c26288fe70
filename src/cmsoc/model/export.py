"""Export any FE model as the files of a ``type = "matrices"`` model (``cmsoc-place export``).

Written: ``M.mtx``, ``K.mtx`` (``C.mtx`` with a damping matrix), Matrix Market
with 17 significant digits (a lossless round trip); ``dofs.csv`` (``node,dof``
a line for models with nodes, else one label a line); ``nodes.csv``
(``id,x,y[,z]``) and ``elements.csv`` (``name,node_i,node_j``: one row per
*member*, i.e. per line of a frame, so ``members`` candidates are the same);
``model.toml``, a ready-to-use ``[model]`` table.

Every file is written to a temporary name and renamed into place, so an
interrupted export leaves no partial file; a new folder appears only once
complete.
"""

from __future__ import annotations

import io
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import scipy.io

from .base import FEModel

FILES = ("M.mtx", "K.mtx", "dofs.csv", "nodes.csv", "elements.csv", "model.toml")


def export_texts(model: FEModel) -> dict[str, str]:
    """The exported files of ``model`` as {file name: text}.

    Notes
    -----
    Slave DOFs of rigid bodies are not independent DOFs, so the imported model
    sees them as fixed: forces and outputs there are lost (a warning is
    written into ``model.toml``).
    """
    out: dict[str, str] = {}
    mats = {"M.mtx": model.mass, "K.mtx": model.stiffness}
    if model.damping is not None:
        mats["C.mtx"] = model.damping
    for name, A in mats.items():
        buf = io.BytesIO()
        scipy.io.mmwrite(buf, A.tocoo(), precision=17)   # general: exact, whatever the rounding asymmetry
        out[name] = buf.getvalue().decode("ascii")
    mesh = model.mesh
    lines = ['[model]', 'type = "matrices"', 'format = "matrix_market"', 'mass = "M.mtx"', 'stiffness = "K.mtx"']
    if "C.mtx" in mats:
        lines.append('damping = "C.mtx"')
    lines.append('dofs = "dofs.csv"')
    if mesh is None:
        out["dofs.csv"] = "\n".join(model.dof_labels) + "\n"
    else:
        pairs = [lab.rpartition(".") for lab in model.dof_labels]
        out["dofs.csv"] = "node,dof\n" + "".join(f"{node},{dof}\n" for node, _, dof in pairs)
        ids = [mesh.label(k + 1) for k in range(mesh.n_nodes)]
        out["nodes.csv"] = ("id,x,y\n" if mesh.dim == 2 else "id,x,y,z\n") + "".join(
            f"{i}," + ",".join(repr(float(v)) for v in xyz) + "\n" for i, xyz in zip(ids, mesh.coords))
        out["elements.csv"] = "name,node_i,node_j\n" + "".join(
            f"{ln.label},{mesh.label(ln.nodes[0])},{mesh.label(ln.nodes[-1])}\n" for ln in mesh.lines)
        lines += ['nodes = "nodes.csv"', 'elements = "elements.csv"']
        slaves = _slave_nodes(model)
        if slaves:
            lines.insert(0, f"# warning: nodes {', '.join(slaves[:5])}{' ...' if len(slaves) > 5 else ''} follow "
                            "rigid bodies or ties; those DOFs are not independent and read as fixed in the imported model "
                            "(M, K and the modes are the same)")
    out["model.toml"] = "\n".join(lines) + "\n"
    return out


def _slave_nodes(model: FEModel) -> list[str]:
    """Nodes with DOFs that are combinations of other nodes' (rigid-body slaves, tied DOFs)."""
    T = model.transform.tocsr()
    rows = np.flatnonzero(np.diff(T.indptr) > 0)
    own = np.zeros(model.n_full, bool)
    own[model.dof_owner] = True
    nd = len(model.node_dofs)
    nodes = sorted({int(r) // nd + 1 for r in rows if not own[r]})
    return [model.mesh.label(n) for n in nodes]


def export_model(model: FEModel, out_dir: str | Path) -> list[Path]:
    """Write the exported files of ``model`` into ``out_dir`` (created if need be), atomically.

    Returns
    -------
    list of Path
        The files written.
    """
    out_dir = Path(out_dir)
    texts = export_texts(model)
    if not out_dir.exists():
        parent = out_dir.parent if str(out_dir.parent) else Path(".")
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=parent))
        try:
            for name, text in texts.items():
                (tmp / name).write_text(text)
            os.replace(tmp, out_dir)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    else:
        for name, text in texts.items():
            fd, tmp_name = tempfile.mkstemp(prefix=f".{name}.", dir=out_dir)
            try:
                with os.fdopen(fd, "w") as fh:
                    fh.write(text)
                os.replace(tmp_name, out_dir / name)
            except BaseException:
                Path(tmp_name).unlink(missing_ok=True)
                raise
    return [out_dir / name for name in texts]
