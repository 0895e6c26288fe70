"""Keypoints + lines + divisions -> nodes and two-node elements.

Numbering follows ANSYS ``lmesh`` (and the interface spec): lines are meshed
in the order given; for each line its start keypoint gets the next node id if
it has none yet, then its end keypoint, then the interior nodes from start to
end.  Ids start at 1.  Keypoints on no line get the ids after that.  For the thesis frame (Appendix C.7) this puts node 7
at (0, 2), 13 at (1, 1) and 27 at (0, 3).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import InputError
from ..tolerances import MAX_LINE_DIVISIONS
from .spec import LineSpec  # noqa: F401  (a line to mesh: keypoints, section, divisions)


@dataclass(frozen=True)
class Line:
    """A meshed line (a structural *member*)."""

    index: int
    start: str
    end: str
    section: str
    nodes: tuple[int, ...]      # node ids from start to end
    elements: tuple[int, ...]   # element indices (0-based) from start to end
    name: str = ""              # candidate name; default "<start>-<end>"

    @property
    def label(self) -> str:
        """The member's name in candidate lists and reports."""
        return self.name or f"{self.start}-{self.end}"


@dataclass(frozen=True, eq=False)
class Mesh:
    coords: np.ndarray                  # (n_nodes, dim); node id k is row k-1
    elements: np.ndarray                # (n_elements, 2) node ids
    element_section: tuple[str, ...]    # section name per element
    keypoint_nodes: dict[str, int]
    lines: tuple[Line, ...]
    node_labels: tuple[str, ...] | None = None   # the user's node ids (explicit nodes, imports); None: 1..n

    def label(self, n: int) -> str:
        """The user's id of mesh node ``n`` (1-based)."""
        return self.node_labels[n - 1] if self.node_labels is not None else str(n)

    @cached_property
    def _label_index(self) -> dict[str, int]:
        return {lab: k + 1 for k, lab in enumerate(self.node_labels or ())}

    @property
    def n_nodes(self) -> int:
        return self.coords.shape[0]

    @property
    def dim(self) -> int:
        return self.coords.shape[1]

    @property
    def size(self) -> float:
        """Largest extent of the model, the scale for coordinate look-ups."""
        extent = self.coords.max(axis=0) - self.coords.min(axis=0)
        return float(max(extent.max(), 1.0e-300))

    def node_at(self, xyz, field: str) -> int:
        """Id of the node at ``xyz`` (nearest within 1e-9 of the model size)."""
        p = np.asarray(xyz, dtype=float)
        if p.shape != (self.dim,):
            raise InputError(field, f"coordinates must have {self.dim} components, got {list(np.atleast_1d(p))}")
        d = np.linalg.norm(self.coords - p, axis=1)
        k = int(np.argmin(d))
        if d[k] > 1e-9 * self.size:
            raise InputError(field, f"no node at {p.tolist()} (nearest is node {k + 1} at {self.coords[k].tolist()})")
        return k + 1

    def node_id(self, ref, field: str) -> int:
        """Resolve a node reference: id (27 or "27"), keypoint name, coordinates.

        With explicit node ids (``node_labels``) an id refers to the user's id,
        not to the row of ``coords``.
        """
        if isinstance(ref, bool):
            raise InputError(field, f"not a node reference: {ref!r}")
        if self.node_labels is not None and isinstance(ref, (int, np.integer, str)):
            key = str(int(ref)) if isinstance(ref, (int, np.integer)) else ref
            if key in self._label_index:
                return self._label_index[key]
            shown = ", ".join(self.node_labels[:8]) + (", ..." if self.n_nodes > 8 else "")
            raise InputError(field, f"unknown node {ref!r} (nodes: {shown})")
        if isinstance(ref, (int, np.integer)):
            if not 1 <= int(ref) <= self.n_nodes:
                raise InputError(field, f"unknown node {ref} (nodes are 1..{self.n_nodes})")
            return int(ref)
        if isinstance(ref, str):
            if ref in self.keypoint_nodes:
                return self.keypoint_nodes[ref]
            if ref.isdigit():
                return self.node_id(int(ref), field)
            raise InputError(field, f"unknown node or keypoint {ref!r}")
        if isinstance(ref, (list, tuple)) and ref and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in ref):
            return self.node_at(ref, field)
        raise InputError(field, f"not a node reference: {ref!r} (use an id, a keypoint name or coordinates)")

    def line_between(self, a: int, b: int) -> Line | None:
        """The line whose end nodes are ``a`` and ``b`` (either order)."""
        for line in self.lines:
            if {line.nodes[0], line.nodes[-1]} == {a, b}:
                return line
        return None


def mesh_lines(keypoints: dict[str, np.ndarray], lines: list[LineSpec],
               field: str = "lines") -> Mesh:
    coords: list[np.ndarray] = []
    kp_node: dict[str, int] = {}
    elements: list[tuple[int, int]] = []
    element_section: list[str] = []
    meshed: list[Line] = []

    def new_node(x: np.ndarray) -> int:
        coords.append(np.asarray(x, dtype=float))
        return len(coords)

    for i, spec in enumerate(lines):
        where = f"{field}[{i}]"
        for end in (spec.start, spec.end):
            if end not in keypoints:
                raise InputError(where, f"unknown keypoint {end!r}")
        if spec.divisions < 1:
            raise InputError(f"{where}.divisions", f"must be a positive integer, got {spec.divisions}")
        if spec.divisions > MAX_LINE_DIVISIONS:
            raise InputError(f"{where}.divisions", f"{spec.divisions:,} elements on one line is above the size "
                                                   f"limit of {MAX_LINE_DIVISIONS:,}: element stiffness grows as "
                                                   "divisions³, so floating point no longer resolves the line's "
                                                   "lowest modes (at 8,000 a supported line looks like a "
                                                   "mechanism); use fewer divisions")
        a, b = keypoints[spec.start], keypoints[spec.end]
        length = float(np.linalg.norm(b - a))
        scale = max(float(np.linalg.norm(a)), float(np.linalg.norm(b)), 1.0)
        if spec.start == spec.end or length <= 1e-12 * scale:
            raise InputError(where, f"zero-length line from {spec.start!r} to {spec.end!r}")
        for end in (spec.start, spec.end):
            if end not in kp_node:
                kp_node[end] = new_node(keypoints[end])
        chain = [kp_node[spec.start]]
        for j in range(1, spec.divisions):
            chain.append(new_node(a + (b - a) * (j / spec.divisions)))
        chain.append(kp_node[spec.end])
        first = len(elements)
        for n1, n2 in zip(chain[:-1], chain[1:]):
            elements.append((n1, n2))
            element_section.append(spec.section)
        meshed.append(Line(i, spec.start, spec.end, spec.section, tuple(chain),
                           tuple(range(first, len(elements)))))

    if not elements:
        raise InputError(field, "the model has no lines")
    # Keypoints on no line (a rigid body's master, say) become nodes too,
    # numbered after the meshed ones in the order the keypoints are listed.
    for name, x in keypoints.items():
        if name not in kp_node:
            kp_node[name] = new_node(x)
    return Mesh(np.array(coords), np.array(elements, dtype=np.int64),
                tuple(element_section), kp_node, tuple(meshed))


def mesh_elements(nodes: dict[str, np.ndarray], elements: list[tuple[str, str, str, str]],
                  field: str = "elements", nodes_field: str = "nodes") -> Mesh:
    """Explicit nodes and two-node elements -> a :class:`Mesh`, one line per element.

    Parameters
    ----------
    nodes : dict
        The user's node id (a string: ``"27"`` or a name) -> coordinates, in
        the order given; mesh node ``k`` is the ``k``-th entry.
    elements : list of (name, node_i, node_j, section)
        ``name`` may be empty: the element is then called ``"<i>-<j>"``.
    field, nodes_field : str
        Where the elements and nodes come from, for messages.

    Returns
    -------
    Mesh
        With ``node_labels`` the user's ids, so references keep the user's
        numbering; every element is a :class:`Line` of one element (a member).
    """
    labels = tuple(nodes)
    index = {lab: k + 1 for k, lab in enumerate(labels)}
    coords = np.array([nodes[lab] for lab in labels], dtype=float) if labels else np.zeros((0, 2))
    if len(labels):
        size = max(float(np.ptp(coords, axis=0).max()), 1e-300)
        order = np.lexsort(coords.T[::-1])
        gaps = np.linalg.norm(np.diff(coords[order], axis=0), axis=1)
        for k in np.flatnonzero(gaps <= 1e-9 * size):      # neighbours in lexicographic order
            a, b = sorted((order[k], order[k + 1]))
            raise InputError(f"{nodes_field}.{labels[b]}", f"coincides with node {labels[a]!r}")
    conn, sections, lines, names = [], [], [], {}
    for e, (name, i, j, section) in enumerate(elements):
        where = f"{field}[{e}]"
        for end in (i, j):
            if end not in index:
                raise InputError(f"{where}.nodes", f"unknown node {end!r}")
        if i == j:
            raise InputError(f"{where}.nodes", f"both ends are node {i!r}")
        name = name or f"{i}-{j}"
        if name in names:
            raise InputError(where, f"duplicate element name {name!r} (same as {field}[{names[name]}])")
        names[name] = e
        conn.append((index[i], index[j]))
        sections.append(section)
        lines.append(Line(e, i, j, section, (index[i], index[j]), (e,), name))
    pairs = {}
    for e, (a, b) in enumerate(conn):
        key = frozenset((a, b))
        if key in pairs:
            raise InputError(f"{field}[{e}]", f"duplicate element {labels[a - 1]}–{labels[b - 1]} "
                                              f"(same as {field}[{pairs[key]}])")
        pairs[key] = e
    return Mesh(coords, np.array(conn, dtype=np.int64).reshape(-1, 2), tuple(sections), {}, tuple(lines), labels)
