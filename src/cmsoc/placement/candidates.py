"""Candidate actuators for the placement search.

Kinds (``[search] candidates``): ``members`` (every line as an axial actuator
between its end nodes, optionally only lines of ``sections``),
``node_pairs`` / ``keypoint_pairs`` (every pair of distinct nodes/keypoints,
not both fully fixed, optionally within ``max_length``), ``translations`` (a point
force along every free translation of every node), ``positions``
(``positions = N`` equally spaced interior points of an ss_beam), or a list of
actuator names from ``[actuators]``.  A candidate that coincides with a named
actuator (same nodes, same beam position) takes its name, so reports speak the
user's language (F2 rather than 7-13).

The search needs only each candidate's modal participation b_c = Φᵀ b_c
(a column of B̂), computed for all candidates at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..actuators import Actuator, between, beam_position, modal_input_matrix, point_force
from ..errors import InputError
from ..modal import Modes
from ..structural import unseen_rigid_modes
from ..model.base import FEModel
from ..tolerances import GEOMETRY_RTOL, MAX_CANDIDATES


@dataclass(frozen=True, eq=False)
class Candidates:
    names: tuple[str, ...]
    actuators: tuple[Actuator, ...]
    participation: np.ndarray          # (n_cand, n_modes): row c = B̂[:, c]
    positions: np.ndarray | None = None   # ss_beam: x of each candidate
    mirror: np.ndarray | None = None      # index of each candidate's mirror image (−1: none)
    aliases: dict = None                  # representative name -> names merged into it (merge_equivalent)
    notes: tuple[str, ...] = ()           # what was left out and why (coincident node pairs)
    unseen_rigid: tuple[int, ...] = ()    # rigid-body modes (0-based) no candidate moves: their columns are 0

    def __len__(self) -> int:
        return len(self.names)


@dataclass(frozen=True, kw_only=True)
class CandidateOptions:
    """How candidates are formed (the [search] keys of the same names; SearchSettings has them too)."""

    sections: tuple[str, ...] | None = None   # members: only lines of these sections
    max_length: float | None = None           # node/keypoint pairs: at most this far apart
    positions: int = 99                       # ss_beam: equally spaced interior positions
    symmetry: object | None = None            # mirror plane (attributes axis, at)
    merge_equivalent: bool = False            # keep one of each class of equal (±) participation


def build_candidates(model, modes: Modes, spec, named: dict[str, Actuator], n_modes: int,
                     options: CandidateOptions = CandidateOptions(), field: str = "search.candidates") -> Candidates:
    """The candidates of ``spec`` (a kind or a list of names) and their modal participation.

    ``options`` is a :class:`CandidateOptions` or any object with its attributes (the
    validated :class:`~cmsoc.settings.CandidateRole` of a search).
    """
    sections, max_length, positions = options.sections, options.max_length, options.positions
    notes: list[str] = []
    symmetry, merge_equivalent = options.symmetry, options.merge_equivalent
    if not isinstance(spec, str):
        unknown = [n for n in spec if n not in named]
        if unknown:
            raise InputError(field, f"unknown actuator {unknown[0]!r}")
        acts = [named[n] for n in spec]
    elif spec == "positions":
        if model.has_dofs:
            raise InputError(field, "positions are candidates of an ss_beam model only")
        xs = model.length * np.arange(1, positions + 1) / (positions + 1)
        digits = max(4, len(str(positions + 1)) + 1)        # names stay distinct however fine the grid
        acts = [beam_position(model, f"x={x / model.length:.{digits}g}L", float(x)) for x in xs]
    elif spec in ("members", "node_pairs", "keypoint_pairs"):
        if model.mesh is None:
            raise InputError(field, f"{spec} needs a frame model (frame2d or frame3d)")
        acts, n_coincident = _node_candidates(model, spec, sections, max_length)
        if n_coincident:
            notes.append(f"{n_coincident} pairs of coincident nodes skipped (rigid links, hinges: no length)")
    elif spec == "translations":
        if model.mesh is None:
            raise InputError(field, "translations needs a model with nodes (frame2d, frame3d, nastran, ...)")
        acts = _translation_candidates(model, field)
    else:
        raise InputError(field, f"unknown candidates {spec!r} (members, node_pairs, keypoint_pairs, positions, "
                                "translations, or a list of actuator names)")
    if not acts:
        raise InputError(field, "no candidates (check sections / max_length)")
    acts = [_rename(a, named) for a in acts]
    b = modal_input_matrix(model, modes, acts, n_modes).T
    # rigid-body modes no candidate moves (member actuators do no work in a rigid motion): their participation
    # is rounding only, and a search over it would rank noise (κ ~ 1e16…1e33 on a free frame)
    n_rigid = min(getattr(modes, "n_rigid", 0), n_modes)
    unseen = tuple(unseen_rigid_modes(model, modes, acts, b.T, range(n_rigid))) if n_rigid else ()
    b[:, list(unseen)] = 0.0           # exactly unseen, so every set says it is degenerate
    aliases = {}
    if merge_equivalent:
        keep, aliases = _equivalence_classes(b, [a.name for a in acts], named)
        acts, b = [acts[i] for i in keep], b[keep]
    pos = np.array([a.position for a in acts]) if spec == "positions" else None
    mirror = _mirror(model, acts, symmetry) if symmetry is not None else None
    return Candidates(tuple(a.name for a in acts), tuple(acts), b, pos, mirror, aliases, tuple(notes), unseen)



def _equivalence_classes(b: np.ndarray, names: list[str], named: dict, rtol: float = 1e-9):
    """Candidates whose participation rows are equal up to sign act identically on the retained
    modes (λ, κ, and every control-stage figure but the force's sign): keep one of each class,
    a named actuator where there is one.  Negligible rows are left alone (they are degenerate)."""
    norm = np.linalg.norm(b, axis=1)
    scale = norm.max() if len(norm) else 1.0
    big = np.argmax(np.abs(b), axis=1)
    sign = np.sign(b[np.arange(len(b)), big])
    key = np.round(b * sign[:, None] / scale / rtol) * rtol
    live = norm > 1e-6 * scale
    _, inverse = np.unique(key, axis=0, return_inverse=True)
    classes: dict[int, list[int]] = {}
    for i, k in enumerate(np.ravel(inverse)):
        classes.setdefault(int(k) if live[i] else -1 - i, []).append(i)
    keep, aliases = [], {}
    order = {name: k for k, name in enumerate(named)}         # the user's first-named actuator wins
    for members in classes.values():
        named_members = sorted((i for i in members if names[i] in order), key=lambda i: order[names[i]])
        rep = named_members[0] if named_members else members[0]
        keep.append(rep)
        others = [names[i] for i in members if i != rep]
        if others:
            aliases[names[rep]] = tuple(others)
    return sorted(keep), aliases


def _mirror(model, acts, symmetry) -> np.ndarray:
    """Mirror images under the plane ``axis = at`` (``symmetry = {axis = "x", at = 0.5}``)."""
    at = float(symmetry.at)
    if model.mesh is None:          # an analytic beam: positions
        key = {round(a.position / model.length, 9): i for i, a in enumerate(acts)}
        return np.array([key.get(round((2 * at - a.position) / model.length, 9), -1) for a in acts])
    ax = ("x", "y", "z").index(symmetry.axis)
    mesh = model.mesh
    if ax >= mesh.dim:
        raise InputError("search.symmetry", f"a {model.kind} model has no {symmetry.axis} axis")
    x = mesh.coords.copy()
    x[:, ax] = 2 * at - x[:, ax]
    tol = 1e-9 * mesh.size
    image = {}
    for n in range(mesh.n_nodes):
        d = np.linalg.norm(mesh.coords - x[n], axis=1)
        j = int(np.argmin(d))
        image[n + 1] = j + 1 if d[j] <= tol else None
    index = {frozenset(a.nodes): i for i, a in enumerate(acts)}
    out = []
    for a in acts:
        img = [image[n] for n in a.nodes]
        out.append(index.get(frozenset(img), -1) if None not in img else -1)
    return np.array(out)


def canonical(sets: np.ndarray, mirror: np.ndarray | None) -> np.ndarray:
    """Mask of sets that are not the mirror image of a lexicographically smaller set."""
    if mirror is None:
        return np.ones(len(sets), bool)
    m = mirror[sets]
    has = np.all(m >= 0, axis=1)
    ms = np.sort(m, axis=1)
    ss = np.sort(sets, axis=1)
    diff = ss - ms
    first = np.argmax(diff != 0, axis=1)
    d = diff[np.arange(len(sets)), first]
    return ~has | (d <= 0)


def _node_candidates(model: FEModel, spec, sections, max_length):
    mesh = model.mesh
    if spec == "members":
        lines = [ln for ln in mesh.lines if sections is None or ln.section in sections]
        if sections is not None:
            unknown = set(sections) - {ln.section for ln in mesh.lines}
            if unknown:
                raise InputError("search.sections", f"no line has section {sorted(unknown)[0]!r}")
        if max_length is not None:
            x = mesh.coords
            lines = [ln for ln in lines if np.linalg.norm(x[ln.nodes[-1] - 1] - x[ln.nodes[0] - 1]) <= max_length]
        return [between(model, ln.label, mesh.label(ln.nodes[0]), mesh.label(ln.nodes[-1]), "search.candidates")
                for ln in lines], 0
    if spec == "keypoint_pairs":
        labels = {n: kp for kp, n in mesh.keypoint_nodes.items()}
        nodes = np.array(sorted(labels))
    else:
        labels = {n: mesh.label(n) for n in range(1, mesh.n_nodes + 1)}
        nodes = np.arange(1, mesh.n_nodes + 1)
    free = _free_nodes(model)
    x = mesh.coords[nodes - 1]
    if max_length is not None:
        from scipy.spatial import cKDTree
        ij = cKDTree(x).query_pairs(max_length, output_type="ndarray")
        ij = ij[np.lexsort((ij[:, 1], ij[:, 0]))] if len(ij) else ij.reshape(0, 2)
    else:
        n_pairs = len(nodes) * (len(nodes) - 1) // 2
        if n_pairs > MAX_CANDIDATES:
            raise InputError("search.candidates", f"{n_pairs:,} node pairs exceed the limit of {MAX_CANDIDATES:,} "
                                                  "candidates: give max_length (or candidates = \"members\")")
        ij = np.column_stack(np.triu_indices(len(nodes), 1))
    ij = ij[free[nodes[ij[:, 0]] - 1] | free[nodes[ij[:, 1]] - 1]]          # not both fully fixed
    dist = np.linalg.norm(x[ij[:, 1]] - x[ij[:, 0]], axis=1)
    coincident = dist <= GEOMETRY_RTOL * mesh.size
    ij = ij[~coincident]
    if len(ij) > MAX_CANDIDATES:
        raise InputError("search.max_length", f"{len(ij):,} node pairs exceed the limit of {MAX_CANDIDATES:,} "
                                              "candidates: give a smaller max_length")
    out = [between(model, f"{labels[a]}-{labels[b]}", mesh.label(a), mesh.label(b), "search.candidates")
           for a, b in nodes[ij]]
    return out, int(coincident.sum())


def _translation_candidates(model: FEModel, field: str) -> list[Actuator]:
    """A point force along each translation of every node that is free to move along it, named
    ``<node>.ux`` (``[search] bundles = "node"`` keeps a node's together)."""
    mesh = model.mesh
    moving = np.asarray(abs(model.transform).sum(axis=1)).ravel() > 0
    dofs = [t for t in ("ux", "uy", "uz")[:mesh.dim] if t in model.node_dofs]
    if not dofs:
        raise InputError(field, f"the model has no translational DOFs (node DOFs: {', '.join(model.node_dofs)})")
    pairs = [(n, j) for n in range(1, mesh.n_nodes + 1) for j, t in enumerate(dofs) if moving[model.node_dof(n, t)]]
    if len(pairs) > MAX_CANDIDATES:
        raise InputError(field, f"{len(pairs):,} free translations exceed the limit of {MAX_CANDIDATES:,} candidates")
    eye = np.eye(mesh.dim)
    return [point_force(model, f"{mesh.label(n)}.{dofs[j]}", mesh.label(n), eye[("ux", "uy", "uz").index(dofs[j])],
                        field) for n, j in pairs]


def coordinates(model, c: Candidates, field: str = "search.min_distance") -> np.ndarray:
    """Each candidate's point [m] for spacing: a pair's midpoint, a point force's node, a beam
    position's x (as a 1-D coordinate); InputError naming ``field`` for an explicit DOF vector."""
    if c.positions is not None:
        return np.asarray(c.positions, dtype=float)[:, None]
    out = []
    for a in c.actuators:
        if not a.nodes or model.mesh is None:
            raise InputError(field, f"candidate {a.name!r} has no position (an explicit DOF vector)")
        out.append(model.mesh.coords[np.asarray(a.nodes) - 1].mean(axis=0))
    return np.array(out)


def _free_nodes(model: FEModel) -> np.ndarray:
    """True for nodes with at least one DOF that is not fixed."""
    nd = len(model.node_dofs)
    moving = np.asarray(abs(model.transform).sum(axis=1)).ravel() > 0
    return moving[:model.mesh.n_nodes * nd].reshape(-1, nd).any(axis=1)     # scalar points follow the nodes


def _rename(a: Actuator, named: dict[str, Actuator]) -> Actuator:
    for name, n in named.items():
        if a.kind == "between" and n.kind == "between" and set(n.nodes) == set(a.nodes):
            return Actuator(name, a.kind, a.dofs, a.weights, a.nodes, a.position)
        if a.kind == "position" and n.kind == "position" and abs(n.position - a.position) <= 1e-9:
            return Actuator(name, a.kind, a.dofs, a.weights, a.nodes, a.position)
    return a
