"""Models for Python users: a frame from arrays, a model from M, K and its DOF names.

Both build the typed spec (:mod:`cmsoc.model.spec`) and hand it to
:func:`cmsoc.model.build.build_model`, so the model keeps its spec and a scenario can scale it.
A frame's materials and sections are checked against real materials (E in MPa, an area in cm²:
:mod:`cmsoc.model.plausibility`): each implausible value is an
:class:`~cmsoc.model.plausibility.ImplausibleInputWarning` (never an error; ``check=False`` skips
them), and :func:`cmsoc.model.plausibility.check_model` returns the findings of any model on request.

>>> import numpy as np, cmsoc
>>> truss = cmsoc.frame_from_arrays(
...     np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), np.array([[0, 1], [1, 2], [0, 2]]),
...     materials={"steel": cmsoc.Material(E=2.1e11, density=7850.0, yield_stress=3.55e8)},
...     sections={"bar": cmsoc.SectionSpec("steel", area=1e-4, Iz=1e-9)},
...     supports={0: "all", 1: ("uy",)})
>>> truss.n_dof
6
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from ..errors import InputError
from .base import FEModel
from .build import build_model
from .rounding import FLOAT64_RTOL
from .spec import ElementSpec, FrameSpec, LumpedSpec, Material, PointMassSpec, SectionSpec, SupportSpec


def frame_from_arrays(coords, elements, *, materials: Mapping[str, Material], sections: Mapping[str, SectionSpec],
                      element_sections: Sequence[str] | None = None, supports: Mapping[int, object] | None = None,
                      point_masses: Mapping[int, float] | None = None, node_ids: Sequence[str] | None = None,
                      element_names: Sequence[str] | None = None, title: str = "", check: bool = True) -> FEModel:
    """A plane (coordinates (n, 2)) or space (n, 3) frame with one member per element.

    Parameters
    ----------
    coords : array (n, 2) or (n, 3)
        Node coordinates [m]; node k is called ``node_ids[k]`` (default ``str(k + 1)``).
    elements : int array (m, 2)
        Each member's two nodes, as 0-based rows of ``coords``.
    materials, sections : mapping
        :class:`~cmsoc.model.spec.Material` and :class:`~cmsoc.model.spec.SectionSpec` by name.
    element_sections : sequence of str, optional
        The section of each element (default: the only section).
    supports : mapping of int to "all" or tuple of DOF names, optional
        Fixed DOFs by 0-based node.
    point_masses : mapping of int to float, optional
        A point mass [kg] (every translation) by 0-based node.
    node_ids, element_names : sequence of str, optional
        The nodes' ids and the members' names (default ``"<i>-<j>"``).
    title : str
        The model's title.
    check : bool
        Warn of materials and sections no real structure has (a likely unit mistake:
        :class:`~cmsoc.model.plausibility.ImplausibleInputWarning`, never an error).

    Returns
    -------
    FEModel
        Built from a :class:`~cmsoc.model.spec.FrameSpec`, so scenarios, member candidates and
        capacities work as for a frame read from a configuration.
    """
    if np.iscomplexobj(coords):
        raise InputError("coords", "complex coordinates: node coordinates must be real")
    x = np.asarray(coords, dtype=float)
    conn = np.asarray(elements)
    if x.ndim != 2 or x.shape[1] not in (2, 3) or not len(x):
        raise InputError("coords", f"must be an (n, 2) or (n, 3) array of node coordinates, got shape {x.shape}")
    if conn.ndim != 2 or conn.shape[1] != 2 or not np.issubdtype(conn.dtype, np.integer) \
            or conn.min(initial=0) < 0 or conn.max(initial=0) >= len(x):
        raise InputError("elements", f"must be an (m, 2) integer array of rows of coords (0 to {len(x) - 1})")
    ids = [str(k + 1) for k in range(len(x))] if node_ids is None else [str(i) for i in node_ids]
    if len(ids) != len(x):
        raise InputError("node_ids", f"{len(ids)} ids for {len(x)} nodes")
    if element_sections is None:
        if len(sections) != 1:
            raise InputError("element_sections", f"give the section of each element (sections: {', '.join(sections)})")
        element_sections = [next(iter(sections))] * len(conn)
    names = [""] * len(conn) if element_names is None else list(element_names)
    if len(element_sections) != len(conn) or len(names) != len(conn):
        raise InputError("element_sections", f"one section and name per element ({len(conn)} elements)")
    spec = FrameSpec(
        kind="frame2d" if x.shape[1] == 2 else "frame3d", materials=materials, sections=sections,
        nodes={ids[k]: tuple(x[k]) for k in range(len(x))},
        elements=tuple(ElementSpec((ids[i], ids[j]), s, n, field=f"elements[{e}]")
                       for e, ((i, j), s, n) in enumerate(zip(conn.tolist(), element_sections, names))),
        supports=tuple(SupportSpec((ids[k],), dofs, field=f"supports[{i}]")
                       for i, (k, dofs) in enumerate((supports or {}).items())),
        point_masses=tuple(PointMassSpec(ids[k], m, field=f"point_masses[{i}]")
                           for i, (k, m) in enumerate((point_masses or {}).items())),
        title=title)
    return build_model(spec, check=check)


def model_from_matrices(mass, stiffness, dofs: Sequence[str] | None = None, damping=None, title: str = "",
                        matrix_rtol: float = FLOAT64_RTOL) -> FEModel:
    """A model from M, K (and C) over named DOFs (dense arrays or scipy sparse matrices).

    Complex matrices are refused (an :class:`~cmsoc.errors.InputError` naming ``model.mass``,
    ``model.stiffness`` or ``model.damping``), never cast to their real part.

    Parameters
    ----------
    mass : array_like or sparse matrix
        M, symmetric, positive definite on the DOFs that carry mass (massless DOFs, zero rows, are
        condensed statically).
    stiffness : array_like or sparse matrix
        K of the same size, symmetric and positive semi-definite (rigid-body modes allowed).
    dofs : sequence of str, optional
        One unique name per row; None: ``"0"``, ``"1"``, ….
    damping : array_like or sparse matrix, optional
        C of the same size.
    title : str
        The model's title.
    matrix_rtol : float
        The relative rounding of the entries: by default that of float64 matrices computed by another
        program (1.1e-16; 5e-10 for matrices printed with 10 digits; 0 for exact ones).  A free
        structure's rigid-body eigenvalues within it count as zero (:func:`cmsoc.modal.rigid_tolerance`).

    Returns
    -------
    FEModel
        Of kind ``"matrices"``, built from a :class:`~cmsoc.model.spec.LumpedSpec`.
    """
    return build_model(LumpedSpec(mass, stiffness, damping, None if dofs is None else tuple(dofs), title=title,
                                  kind="matrices", matrix_rtol=matrix_rtol))
