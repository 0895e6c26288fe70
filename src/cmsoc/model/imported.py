"""Models from other FE programs' files: a Nastran deck (assembled here, or with its exact matrices)
and an ANSYS ``.full`` file, built from their specs (:class:`~cmsoc.model.spec.NastranSpec`,
:class:`~cmsoc.model.spec.AnsysSpec`).

A Nastran model without ``matrices`` is the deck assembled by :mod:`cmsoc.model.nastran` (GRIDs,
bars, beams, rods, springs, masses, rigid elements, SPCs).  With ``matrices`` (an OP4 or OP2 written by
Nastran, :mod:`cmsoc.model.nastran_matrices`) M and K are Nastran's own at full precision over the DOFs
they carry (the a-set: its grid DOFs and modal scalar points), and the deck gives the geometry, members
and properties only — so it may hold elements the tool cannot build (shells, solids).  Either way the
model has the deck's nodes (in the basic system) and its line elements as members with their sections:
member candidates, capacities, strokes and pictures work as for a frame.
"""

from __future__ import annotations

import dataclasses

from ..errors import InputError
from .base import TRANSLATIONS, FEModel
from .matrices import node_dof_model
from .readers import DOF_NAMES, SCALAR
from .rounding import FLOAT64_RTOL, digits_rtol
from .spec import AnsysSpec, NastranSpec


def build_nastran_model(spec: NastranSpec, check: bool = True) -> FEModel:
    """The model of a Nastran deck (see the module docstring).  With ``check`` the deck's MAT1 and line
    properties are compared with real materials and the deck's lengths, with or without ``matrices``
    (:func:`~cmsoc.model.plausibility.check_deck`: warnings of a likely unit mistake, never errors)."""
    from . import nastran, plausibility

    for key in ("bdf", "f06", "matrices", "uset", "dofs"):
        path = getattr(spec, key)
        if path is not None and not path.is_file():
            raise InputError(f"model.{key}", f"file not found: {path}")
    deck = nastran.read_deck(spec.bdf, field="model.bdf")
    findings = plausibility.check_deck(deck) if check else ()
    if spec.matrices is None:
        nastran.check_deck(deck, "model.bdf")
        model = nastran.assemble_deck(deck, spec.title, "model.bdf")
        plausibility.report(findings)
        return dataclasses.replace(model, notes=deck_notes(deck), sections=_with_section_data(model.sections, spec))
    from .nastran_matrices import read_nastran_matrices
                                                                  # the deck gives geometry only: shells allowed
    mesh, sections = nastran.deck_geometry(deck)
    sections = _with_section_data(sections, spec)
    mats = read_nastran_matrices(spec.matrices, mass=spec.mass, stiffness=spec.stiffness, uset=spec.uset,
                                 dofs=spec.dofs, field="model.matrices")
    have = set(mats.dofs)
    held = lambda n: all((mesh.label(n), d) in have for d in TRANSLATIONS)
    members = tuple(ln for ln in mesh.lines if held(ln.nodes[0]) and held(ln.nodes[-1]))
    notes = deck_notes(deck) + (f"M and K: {mats.source}; the bulk data gives the geometry and "
                                f"{len(members)} of its {len(mesh.lines)} line elements as members (those whose "
                                "end grids keep their translations in the matrices)",)
    model = dof_model(mats.mass, mats.stiffness, mats.dofs, dataclasses.replace(mesh, lines=members),
                      sections=sections, kind="nastran", title=spec.title, matrix_rtol=digits_rtol(mats.digits),
                      field="model.matrices", source=mats.source)
    plausibility.report(findings)
    return dataclasses.replace(model, notes=notes)


def deck_notes(deck) -> tuple[str, ...]:
    """What a deck holds that the model does not build: SUPORT (reference DOFs of a free body, read and
    reported, never a support) and the cards that enter neither M nor K (aero, loads, case data)."""
    out = []
    if deck.suport:
        dofs = ", ".join(f"grid {g} components {c}" for g, c in deck.suport[:8]) + \
            (", ..." if len(deck.suport) > 8 else "")
        out.append(f"SUPORT read ({dofs}): Nastran's reference DOFs of a free body, not a support — the model is "
                   "free in them")
    if deck.unsupported:
        out.append("not built (M and K are given): " + ", ".join(f"{t} ({n})" for t, n in
                                                                 sorted(deck.unsupported.items())))
    if deck.ignored:
        shown = sorted(deck.ignored.items())
        out.append("ignored (no mass or stiffness): " + ", ".join(f"{t} ({n})" for t, n in shown[:10])
                   + (f" and {len(shown) - 10} more card types" if len(shown) > 10 else ""))
    return tuple(out)


def _with_section_data(sections, spec: NastranSpec):
    """The deck's sections with ``[model] sections`` applied (``"all"`` first, then by name)."""
    if not spec.sections:
        return sections
    unknown = sorted(set(spec.sections) - set(sections or {}) - {"all"})
    if unknown:
        shown = ", ".join(list(sections or {})[:8])
        raise InputError(f"model.sections.{unknown[0]}", f"the deck has no section {unknown[0]!r} (its sections: "
                                                         f"{shown or 'none'})")
    out = {}
    for name, sec in sections.items():
        data = {**spec.sections.get("all", {}), **spec.sections.get(name, {})}
        out[name] = dataclasses.replace(sec, **data) if data else sec
    return out


def build_ansys_model(spec: AnsysSpec) -> FEModel:
    """The model of an ANSYS ``.full`` file: M, K over the DOFs it keeps, labelled ``<node>.<dof>``; with
    the run's ``nodes`` (and ``elements``) a model with a mesh, the constrained DOFs fixed."""
    from .ansys import read_ansys_full
    from .lumped import build_lumped

    for key in ("full", "nodes", "elements"):
        path = getattr(spec, key)
        if path is not None and not path.is_file():
            raise InputError(f"model.{key}", f"file not found: {path}")
    if spec.elements is not None and spec.nodes is None:
        raise InputError("model.elements", 'elements need nodes = "nodes.csv" (id,x,y,z a line)')
    mats = read_ansys_full(spec.full, field="model.full")
    if spec.nodes is not None:
        from .mesh import mesh_elements
        from .readers import read_elements, read_nodes

        elems = read_elements(spec.elements, "model.elements") if spec.elements is not None else []
        mesh = mesh_elements(read_nodes(spec.nodes, "model.nodes"), [(n, i, j, "") for n, i, j in elems],
                             field="model.elements", nodes_field="model.nodes")
        return dof_model(mats.mass, mats.stiffness, list(mats.dofs), mesh, kind="ansys", title=spec.title,
                         matrix_rtol=FLOAT64_RTOL, field="model.full", source=spec.full.name,
                         supported=bool(getattr(mats, "constrained", ())))
    labels = [f"{node}.{dof}" for node, dof in mats.dofs]
    return build_lumped(mats.mass, mats.stiffness, None, labels, title=spec.title, kind="ansys",
                        field="model", matrix_rtol=FLOAT64_RTOL)          # binary float64, computed by ANSYS


def dof_model(M, K, pairs, mesh, *, sections=None, kind: str, title: str = "", matrix_rtol: float = 0.0,
              field: str = "model", source: str = "", supported: bool = False) -> FEModel:
    """M, K over the DOFs ``pairs`` ((node id, dof) each; dof one of ux .. rz or ``"s"`` for a scalar
    point) on the nodes of ``mesh``: node DOFs absent from ``pairs`` are fixed, scalar points follow
    the node DOFs of the full vector.

    Raises
    ------
    InputError
        A DOF of a node the mesh does not have (naming ``field``), matrices that fail the checks.
    """
    known = set(mesh.node_labels)
    unknown = [p for p in pairs if p[1] != SCALAR and p[0] not in known]
    if unknown:
        raise InputError(field, f"{source or 'the matrices'}: DOF {unknown[0][0]}.{unknown[0][1]} belongs to node "
                                f"{unknown[0][0]}, which the bulk data does not define")
    return node_dof_model(M, K, pairs, mesh, DOF_NAMES, kind=kind, title=title, matrix_rtol=matrix_rtol, field=field,
                          supported=supported, rigid_body_limit=6, sections=sections)
