"""OpenSeesPy bridge: import ``openseespy`` portably, extract M, K and the DOF map of a model.

OpenSeesPy's Linux wheel (``openseespylinux``) bundles its BLAS/LAPACK and
Fortran runtime in ``openseespylinux/lib`` but does not put them on the
library path, so a plain ``import openseespy.opensees`` fails unless
``LD_LIBRARY_PATH`` points there.  :func:`import_opensees` preloads those
libraries with :mod:`ctypes` (``RTLD_GLOBAL``) first, which works on a fresh
machine after ``pip install "cmsoc[opensees]"`` without any environment
setting.

M and K are obtained as OpenSees assembles them (notes.md, FE interop):
``system('FullGeneral')``, a transient analysis, then
``integrator('GimmeMCK', 1, 0, 0)`` + ``analyze(1, 0.0)`` + ``printA('-ret')``
gives M, ``('GimmeMCK', 0, 0, 1)`` gives K; equation numbers come from
``nodeDOFs`` (−1: constrained).
"""

from __future__ import annotations

import ctypes
import importlib.util
from pathlib import Path

import numpy as np
import scipy.sparse as sp

_DOF_NAMES = {2: {3: ("ux", "uy", "rz"), 2: ("ux", "uy")}, 3: {6: ("ux", "uy", "uz", "rx", "ry", "rz"),
                                                              3: ("ux", "uy", "uz")}}
_PRELOAD = ("libquadmath.so.0", "libgfortran.so.4", "libgomp.so.1", "libblas.so.3", "liblapack.so.3")


def import_opensees():
    """``openseespy.opensees``, after preloading the wheel's bundled libraries (Linux).

    Raises
    ------
    ImportError
        When openseespy is not installed (``pip install "cmsoc[opensees]"``).
    """
    spec = importlib.util.find_spec("openseespylinux")
    if spec is not None and spec.origin:
        lib = Path(spec.origin).parent / "lib"
        for name in _PRELOAD:
            if (lib / name).is_file():
                ctypes.CDLL(str(lib / name), mode=ctypes.RTLD_GLOBAL)
    import openseespy.opensees as ops
    return ops


def dof_map(ops) -> tuple[np.ndarray, list[tuple[str, str]]]:
    """Equation numbers -> (node, dof) of the current model (after an analysis has numbered them).

    Returns
    -------
    order : ndarray
        The equation number of each free DOF, in (node, dof) order.
    pairs : list of (node, dof)
        Node tag as a string and DOF name, in the same order.
    """
    ndm = len(ops.nodeCoord(ops.getNodeTags()[0]))
    eqs, pairs = [], []
    for tag in ops.getNodeTags():
        dofs = ops.nodeDOFs(tag)
        names = _DOF_NAMES[ndm][len(dofs)]
        for name, eq in zip(names, dofs):
            if eq >= 0:
                eqs.append(eq)
                pairs.append((str(tag), name))
    return np.array(eqs, dtype=np.int64), pairs


def mass_stiffness(ops) -> tuple[sp.csr_matrix, sp.csr_matrix, list[tuple[str, str]]]:
    """M, K over the free DOFs of the current OpenSees model, in (node, dof) order, and their DOF map.

    Sets up a one-step transient analysis with the full general system (the
    model's analysis settings are replaced).
    """
    ops.wipeAnalysis()
    ops.system("FullGeneral")
    ops.numberer("Plain")
    ops.constraints("Plain")
    ops.algorithm("Linear")
    out = {}
    for name, coef in (("M", (1.0, 0.0, 0.0)), ("K", (0.0, 0.0, 1.0))):
        ops.integrator("GimmeMCK", *coef)
        ops.analysis("Transient")
        ops.analyze(1, 0.0)
        n = ops.systemSize()
        out[name] = np.array(ops.printA("-ret")).reshape(n, n)
    eqs, pairs = dof_map(ops)
    pick = np.ix_(eqs, eqs)
    return sp.csr_matrix(out["M"][pick]), sp.csr_matrix(out["K"][pick]), pairs
