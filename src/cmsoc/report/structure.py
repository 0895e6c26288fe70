"""Pictures of the structure: where the candidate actuators are, where the chosen ones go,
and what the controlled modes look like.  2D for frame2d (and any 2D mesh), 3D for frame3d
(``mpl_toolkits.mplot3d``).  Figures are made without pyplot (:func:`cmsoc.report.plots.subplots`,
``Figure.add_subplot``): no global state, no backend switch.

Also the geometry of actuators for reports and JSON: the coordinates of the two ends of a
``between`` actuator (a member or node pair) and its length.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

AXES = ("x", "y", "z")


# -- geometry ------------------------------------------------------------------
def actuator_geometry(actuators, model) -> dict:
    """name -> {"locations": [[x, y(, z)], [x, y(, z)]], "length": m} for actuators between two nodes
    of a model with a mesh; {} otherwise (lumped, matrices without nodes, ss_beam, point forces)."""
    mesh = getattr(model, "mesh", None)
    if mesh is None:
        return {}
    out = {}
    for a in actuators:
        if getattr(a, "kind", None) == "between" and len(a.nodes) == 2:
            xa, xb = (mesh.coords[n - 1] for n in a.nodes)
            out[a.name] = {"locations": [[float(v) for v in xa], [float(v) for v in xb]],
                           "length": float(np.linalg.norm(xb - xa)), "nodes": [int(n) for n in a.nodes]}
    return out


def format_location(geo: dict | None, digits: int = 3) -> str:
    """'(0, 0.2)–(0.1, 0.3)' for one actuator's geometry entry; '–' when there is none."""
    if not geo:
        return "–"
    fmt = lambda p: "(" + ", ".join(f"{v:.{digits}g}" if abs(v) > 1e-12 else "0" for v in p) + ")"
    return "–".join(fmt(p) for p in geo["locations"])


# -- what a drawing costs ------------------------------------------------------
FIGURE_MAX_SEGMENTS = 200_000      # lines (elements, candidates, actuators) one structure picture draws at most
FIGURE_MIN_RESOLUTION = 1e-9       # the structure's extent relative to its largest coordinate, at least


def drawing_work(coords, n_segments: int, field: str = "model") -> int:
    """The work of one structure or mode-shape picture, estimated before anything is drawn: the
    segments it draws.  Refused (:class:`~cmsoc.errors.InputError` naming ``field``, with the number)
    when there are more than :data:`FIGURE_MAX_SEGMENTS`, when a coordinate is not finite, or when
    the structure's extent is below :data:`FIGURE_MIN_RESOLUTION` of its largest coordinate (its
    nodes 1e150 from the origin: the axes would be laid out over numbers that floating point cannot
    tell apart, and the drawing's tick and clip loops run for minutes)."""
    from ..errors import InputError

    x = np.asarray(coords, float)
    if n_segments > FIGURE_MAX_SEGMENTS:
        raise InputError(field, f"a picture of the structure would draw {n_segments:,} lines, more than the "
                                f"{FIGURE_MAX_SEGMENTS:,} a figure is drawn with: leave out --plots, or draw "
                                "fewer candidates")
    if not x.size:
        return n_segments
    if not np.all(np.isfinite(x)):
        raise InputError(field, "a node coordinate is not finite: the structure cannot be drawn")
    size = float(np.max(np.abs(x)))
    extent = float(np.max(x.max(axis=0) - x.min(axis=0)))
    if size > 0 and extent < FIGURE_MIN_RESOLUTION * size:
        raise InputError(field, f"the structure spans {extent:.3g} m at coordinates up to {size:.3g} m (a ratio "
                                f"{extent / size:.3g}, below the {FIGURE_MIN_RESOLUTION:g} a picture resolves): "
                                "its figures are not drawn; move the origin near the structure, or leave out "
                                "--plots")
    return n_segments


# -- drawing -------------------------------------------------------------------
FIXED_3D = (0.0, 0.12, 0.6, 0.78)  # a 3-D picture's axes in figure fractions (legend to the right, title above)


def _axes(dim: int, figsize=(7, 5.5)):
    """A figure and its axes.  3-D axes get a fixed place (:data:`FIXED_3D`) and the figure is marked
    ``_cmsoc_fixed``: no tight layout and no tight crop, whose bounding boxes of 3-D axes are what
    made a report slow (each measures every tick label of the three axes, several times)."""
    fig = Figure(figsize=figsize)
    if dim == 3:
        import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3d projection)
        fig.set_size_inches(figsize[0] * 1.25, figsize[1])
        ax = fig.add_axes(FIXED_3D, projection="3d")
        fig._cmsoc_fixed = True
    else:
        ax = fig.add_subplot()
    return fig, ax


def _finish(fig, ax, dim: int) -> None:
    """The legend and the layout of a mode shape: 3-D beside the fixed axes; 2-D beside the axes with a
    tight layout."""
    if dim == 3:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), borderaxespad=0.0)
    else:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
        fig.set_layout_engine("tight")      # laid out when drawn: unused figures cost nothing


def _label_axes(ax, dim: int) -> None:
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if dim == 3:
        ax.set_zlabel("z [m]")
    else:
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.25)


def _segments(coords: np.ndarray, pairs) -> np.ndarray:
    pairs = np.asarray(pairs, int).reshape(-1, 2)
    return np.stack([coords[pairs[:, 0] - 1], coords[pairs[:, 1] - 1]], axis=1)


def _draw_segments(ax, segs: np.ndarray, dim: int, **kw):
    if not len(segs):
        return None
    if dim == 3:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection
        col = Line3DCollection(segs, **kw)
        ax.add_collection3d(col)
    else:
        from matplotlib.collections import LineCollection
        col = LineCollection(segs, **kw)
        ax.add_collection(col)
    return col


def _fit(ax, coords: np.ndarray, dim: int) -> None:
    lo, hi = coords.min(axis=0), coords.max(axis=0)
    span = float(np.max(hi - lo)) or 1.0
    pad = 0.06 * span
    if dim == 3:
        mid = (lo + hi) / 2
        for set_lim, m, s in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid, hi - lo):
            set_lim(m - s / 2 - pad, m + s / 2 + pad)
        ext = hi - lo
        box = np.maximum(ext, 0.3 * span)
        ax.set_box_aspect(tuple(box))
        for axis in ("x", "y", "z"):
            ax.locator_params(axis=axis, nbins=4)
        return bool(np.any(box > ext * 1.01 + 1e-12 * span) and np.any(ext < 0.3 * span))
    else:
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
    return False


SUPPORT_STYLE = {           # kind -> marker, face colour, legend text
    "fixed": ("s", "k", "fixed (every DOF)"),
    "pin": ("^", "none", "pin (translations fixed, rotations free)"),
    "roller": ("o", "none", "roller ({dofs} fixed)"),
    "partial": ("D", "0.5", "partly fixed ({dofs})"),
}


def support_kinds(model) -> dict[str, dict[str, list[int]]]:
    """The supported nodes by kind: {"fixed" | "pin" | "roller" | "partial": {fixed DOFs ("ux uy"): [node
    indices, 0-based]}}.  A DOF is fixed when no independent DOF moves it (its row of the transform
    q_full = T q is zero).  fixed: every DOF of the node; pin: every translation, not every rotation;
    roller: some translations (not all), no rotation; partial: anything else (rotations only, or some
    translations with some rotations).  {} for models without a DOF map (lumped, matrices, ss_beam)."""
    mesh = getattr(model, "mesh", None)
    try:
        free = np.asarray(abs(model.transform).sum(axis=1)).ravel() > 0     # full DOFs that can move
        names = tuple(model.node_dofs)
    except (AttributeError, TypeError, ValueError):    # models without a DOF map: no supports
        return {}
    if mesh is None or not names:
        return {}
    per = len(names)
    trans = np.array([d.startswith("u") for d in names])
    fixed = ~free[:mesh.n_nodes * per].reshape(mesh.n_nodes, per)
    out: dict[str, dict[str, list[int]]] = {}
    for n in np.flatnonzero(fixed.any(axis=1)):
        f = fixed[n]
        if f.all():
            kind = "fixed"
        elif f[trans].all():
            kind = "pin"
        elif not f[~trans].any():
            kind = "roller"
        else:
            kind = "partial"
        dofs = " ".join(d for d, x in zip(names, f) if x)
        out.setdefault(kind, {}).setdefault(dofs, []).append(int(n))
    return out


def _supports(ax, model, dim: int) -> None:
    """Supported nodes, one marker per kind (:func:`support_kinds`): filled black squares fixed, hollow
    triangles pins, hollow circles rollers (labelled with the DOFs they fix), grey diamonds the rest."""
    for kind, groups in support_kinds(model).items():
        marker, face, text = SUPPORT_STYLE[kind]
        for dofs, nodes in groups.items():
            x = model.mesh.coords[nodes]
            ax.scatter(*x.T, marker=marker, s=60, facecolors=face, edgecolors="k", linewidths=1.2,
                       label=text.format(dofs=dofs) + f": {len(nodes)} node{'s' if len(nodes) > 1 else ''}",
                       zorder=5)


def structure_figure(model, candidates=None, chosen=(), title: str = "", geometry: dict | None = None):
    """The structure (its elements, thin grey), every candidate actuator (faint) and the chosen
    actuators (thick, one colour each, labelled with name and length).

    ``chosen``: actuator names (or Actuator objects) to highlight.  ``candidates``: a
    :class:`~cmsoc.placement.candidates.Candidates` or a sequence of actuators.

    What does not change from one chosen set to the next (the elements, the candidates, the
    supports, the axes with their ticks) is drawn once per structure and resolution and reused as an
    image under the chosen set (:class:`_Base`): a report with a picture per group draws the axes
    once.  The layout is fixed (:func:`_place`): no tight layout, no crop to measure."""
    mesh = model.mesh
    if mesh is None:
        raise ValueError("the model has no mesh: nothing to draw")
    dim = mesh.dim
    acts = list(getattr(candidates, "actuators", candidates) or [])
    pairs = [a.nodes for a in acts if a.kind == "between" and len(a.nodes) == 2]
    drawing_work(mesh.coords, len(mesh.elements) + len(pairs) + len(chosen))
    geo = geometry if geometry is not None else actuator_geometry(acts, model)
    fig, ax = _axes(dim)
    stretched = _fit(ax, mesh.coords, dim)
    _label_axes(ax, dim)
    _place(fig, ax, dim)
    ax.set_axis_off()                              # the axes are in the base image
    ax.patch.set_visible(False)
    fig.add_artist(_Base(lambda: _base_figure(model, pairs, dim), _base_key(mesh, pairs)))
    proxies = _base_handles(model, mesh, pairs, dim)
    _supports(ax, model, dim)                      # on the picture itself: each kind is a legend entry
    for k, a in enumerate(chosen):
        name = a if isinstance(a, str) else a.name
        g = geo.get(name)
        if g is None:
            continue
        p = np.asarray(g["locations"], float)
        ax.plot(*p.T, "-", lw=3.2, c=f"C{(k + 1) % 10}", solid_capstyle="round", zorder=6,
                label=f"{name}: {g['length']:.3g} m")
        ax.scatter(*p.T, s=18, c=f"C{(k + 1) % 10}", zorder=7)
        mid = p.mean(axis=0)
        ax.text(*mid, f" {name}", fontsize=9, fontweight="bold", color=f"C{(k + 1) % 10}", zorder=8)
    ax.set_title((title or "structure and actuators") + ("\n(horizontal axes stretched)" if stretched else ""), y=1.0,
                 loc="center" if dim == 3 else "left")      # 2-D: from the axes' left edge, room to the right
    handles, labels = ax.get_legend_handles_labels()
    ax.legend(proxies + handles, [h.get_label() for h in proxies] + labels, fontsize=7, loc="upper left",
              bbox_to_anchor=(1.0 if dim == 3 else 1.03, 1.0), borderaxespad=0.0)
    return fig


def _place(fig, ax, dim: int) -> None:
    """A structure picture's fixed layout: 3-D as :func:`_axes` made it; 2-D the axes as wide as the
    structure's aspect asks (2 to 7 in at 4.4 in high), the legend beside them."""
    if dim == 3:
        return
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    width = float(np.clip(4.4 * (x1 - x0) / ((y1 - y0) or 1.0), 2.0, 7.0))
    total = 0.85 + width + 3.3
    fig.set_size_inches(total, 5.5)
    ax.set_position((0.85 / total, 0.1, width / total, 0.8))
    fig._cmsoc_fixed = True


def _draw_base(ax, model, pairs, dim: int) -> None:
    """What every picture of one structure shares: its elements and the candidates."""
    mesh = model.mesh
    _draw_segments(ax, _segments(mesh.coords, mesh.elements), dim, colors="0.35", linewidths=0.9,
                   label=f"structure ({len(mesh.elements)} elements)")
    if pairs:
        _draw_segments(ax, _segments(mesh.coords, pairs), dim, colors="C0", linewidths=0.6,
                       alpha=0.12 if len(pairs) > 60 else 0.3, label=f"candidates ({len(pairs)})")


def _base_figure(model, pairs, dim: int):
    """The base of a 3-D structure picture: the same axes, limits and labels as the picture, no title,
    no legend (the picture's legend names these artists through proxies)."""
    fig, ax = _axes(dim)
    _draw_base(ax, model, pairs, dim)
    _fit(ax, model.mesh.coords, dim)
    _label_axes(ax, dim)
    _place(fig, ax, dim)
    return fig


def _base_handles(model, mesh, pairs, dim: int) -> list:
    """Legend entries for the base image's artists (drawn nowhere)."""
    from matplotlib.lines import Line2D

    out = [Line2D([], [], color="0.35", lw=0.9, label=f"structure ({len(mesh.elements)} elements)")]
    if pairs:
        out.append(Line2D([], [], color="C0", lw=0.8, alpha=0.5,
                          label=f"candidates ({len(pairs)})"))
    return out


def _base_key(mesh, pairs) -> str:
    import hashlib

    h = hashlib.sha1(np.ascontiguousarray(mesh.coords, float).tobytes())
    h.update(np.ascontiguousarray(mesh.elements, np.int64).tobytes())
    h.update(np.asarray(pairs, np.int64).tobytes())
    h.update(str(mesh.dim).encode())
    return h.hexdigest()


_BASES: dict = {}              # (structure key, dpi, width, height) -> RGBA image of the base; a few kept
BASES_KEPT = 4

from matplotlib.artist import Artist  # noqa: E402


class _Base(Artist):
    """The unchanging part of a 3-D structure picture as an image, drawn once per structure,
    resolution and size (at the resolution the picture is saved at) and placed under it."""

    zorder = -1

    def __init__(self, build, key: str):
        super().__init__()
        self._build, self._key = build, key

    def draw(self, renderer):
        if not self.get_visible():
            return
        fig = self.get_figure(root=True) if hasattr(self, "get_figure") else self.figure
        dpi = float(fig.dpi)
        w, h = (int(round(v)) for v in fig.bbox.size)
        key = (self._key, dpi, w, h)
        img = _BASES.get(key)
        if img is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            base = self._build()
            base.set_dpi(dpi)
            canvas = FigureCanvasAgg(base)
            canvas.draw()
            img = np.asarray(canvas.buffer_rgba()).copy()
            base.clear()
            if len(_BASES) >= BASES_KEPT:
                _BASES.pop(next(iter(_BASES)))
            _BASES[key] = img
        gc = renderer.new_gc()
        renderer.draw_image(gc, 0, 0, img[::-1])
        gc.restore()


def _node_displacements(model, shape: np.ndarray) -> np.ndarray:
    """(n_nodes, dim) translations of each node from a vector over the independent DOFs."""
    mesh = model.mesh
    full = np.asarray(model.to_full(shape)).ravel()
    per = len(model.node_dofs)
    u = np.zeros((mesh.n_nodes, mesh.dim))
    for j, t in enumerate(AXES[:mesh.dim]):
        if t and f"u{t}" in model.node_dofs:
            k = model.node_dofs.index(f"u{t}")
            u[:, j] = full[k::per][:mesh.n_nodes]
    return u


def mode_shape_figures(model, modes, count: int | None = None, actuators=(), scale: float = 0.12,
                       title: str = "") -> dict:
    """Deformed shape of each mode over the undeformed structure, one figure per mode
    (name ``mode_<i>``), with the actuators (``actuators``: Actuator objects) drawn on it.

    Mass-normalised shapes have no physical size: each is drawn scaled so that its largest
    nodal translation is ``scale`` × the structure's size (the factor is in the title).
    Models without a mesh: an ss_beam draws sin(iπx/L); lumped and matrices models give {}."""
    count = modes.count if count is None else min(count, modes.count)
    mesh = getattr(model, "mesh", None)
    figs = {}
    if mesh is None:
        if hasattr(model, "shapes") and hasattr(model, "length"):
            L = model.length
            x = np.linspace(0.0, L, 301)
            for i in range(count):
                fig, ax = Figure(figsize=(7, 2.8)), None
                ax = fig.add_subplot()
                ax.plot(x, 0 * x, c="0.6", lw=0.8, label="undeformed")
                ax.plot(x, np.sin((i + 1) * np.pi * x / L), lw=1.6, label=f"mode {i + 1}")
                for a in actuators:
                    if getattr(a, "position", None) is not None:
                        ax.axvline(a.position, c="C3", ls="--", lw=0.8)
                ax.set_xlabel("x [m]")
                ax.set_ylabel("deflection (normalised) [–]")
                ax.set_title(f"mode {i + 1}: ω = {modes.omega[i]:.4g} rad/s ({modes.omega[i] / 2 / np.pi:.4g} Hz)")
                ax.legend(fontsize=7)
                fig.set_layout_engine("tight")      # laid out when drawn: unused figures cost nothing
                figs[f"mode_{i + 1}"] = fig
        return figs
    if modes.shapes is None:
        return figs
    dim = mesh.dim
    size = mesh.size
    pairs = [a.nodes for a in actuators if getattr(a, "kind", None) == "between" and len(a.nodes) == 2]
    drawing_work(mesh.coords, 2 * len(mesh.elements) + len(pairs))
    segs0 = _segments(mesh.coords, mesh.elements)
    for i in range(count):
        u = _node_displacements(model, modes.shapes[:, i])
        umax = float(np.max(np.linalg.norm(u, axis=1)))
        factor = scale * size / umax if umax > 0 else 0.0
        if not np.isfinite(factor):            # a shape too small to scale up to the picture: drawn undeformed
            factor = 0.0
        xd = mesh.coords + factor * u
        fig, ax = _axes(dim, figsize=(6.5, 5.5))
        _draw_segments(ax, segs0, dim, colors="0.7", linewidths=0.8, linestyles="--", label="undeformed")
        _draw_segments(ax, _segments(xd, mesh.elements), dim, colors="C0", linewidths=1.5,
                       label=f"mode {i + 1} (× {factor:.3g} m·√kg)")
        if pairs:
            _draw_segments(ax, _segments(xd, pairs), dim, colors="C3", linewidths=2.5, label="actuators")
            for a in actuators:
                if a.kind == "between" and len(a.nodes) == 2:
                    ax.text(*xd[[n - 1 for n in a.nodes]].mean(axis=0), f" {a.name}", color="C3", fontsize=8)
        _supports(ax, model, dim)
        stretched = _fit(ax, np.vstack([mesh.coords, xd]), dim)
        _label_axes(ax, dim)
        w = modes.omega[i]
        ax.set_title((f"{title}: " if title else "") + f"mode {i + 1}, ω = {w:.4g} rad/s ({w / 2 / np.pi:.4g} Hz)"
                     + ("\n(horizontal axes stretched)" if stretched else ""))
        if dim == 3:
            _finish(fig, ax, dim)
        else:
            ax.legend(fontsize=7, loc="upper left")
            fig.set_layout_engine("tight")      # laid out when drawn: unused figures cost nothing
        figs[f"mode_{i + 1}"] = fig
    return figs
