"""Plausibility of a model's materials and sections: warnings with the likely unit mistake, never errors.

cmsoc computes in SI units (m, kg, s, N, Pa) and cannot know the unit a number was meant in.  A value
that no real material or member has is most often a unit mistake — E of steel given in MPa
(210000), an area taken from a steel table in cm² (33), a density in g/cm³ (7.85) — and the model
then runs without complaint: E in MPa makes every natural frequency √1e6 = 1000 × too low (a first
mode of 0.0055 Hz instead of 5.5 Hz).  This module compares the typed spec of a frame
(:class:`~cmsoc.model.spec.FrameSpec`) or a Nastran deck's MAT1 and line properties with the ranges
of real engineering materials and with the model's own lengths, and returns one
:class:`Implausible` finding per suspicious field, naming the field and, where one unit explains the
value, that unit and the value in SI.  Nothing is refused: the run goes on with the values as given.

Ranges (SI) and their sources
-----------------------------
==================  ====================  ==========================================================
quantity            plausible             the extremes
==================  ====================  ==========================================================
E                   1e6 – 1.2e12 Pa       soft elastomers (natural rubber 1–10 MPa) to diamond
                                          (1.05–1.2 TPa) [Ashby], [Klein]
G                   3e5 – 5.5e11 Pa       rubber (≈ E/3) to diamond (≈ 0.53 TPa) [Ashby]
density             10 – 22,600 kg/m³     polymer foams and aerogels (10–100) to osmium (22,590)
                                          [Ashby], [CRC]
yield_stress        1e5 – 1e11 Pa         foams to the ideal strength of the stiffest solids
                                          (≈ E/10 of diamond) [Ashby]
√(E/ρ)              10 – 25,000 m/s       the bar wave speed: soft rubber ~30, steel 5,100, beryllium
                                          12,900, diamond 18,500 [Ashby]: E and ρ each plausible but
                                          in inconsistent units leave this range
section width       ≤ ½ the reference     √A (the side of a square of that area), (12 I)^¼ (of a square
                    length                of that second moment), a solid circle's diameter: a member
                                          wider than half its length is a block, not a bar or a beam
                                          (beam and rod theory need length ≫ width).  The reference length is the section's
                                          longest member, but at least a quarter of the model's size
                                          (the diagonal of its bounding box), so that finely divided
                                          members are not compared element by element
I/A², J/A²          ≤ 1e5                 a dimensionless shape factor: a solid square 0.083, a circle
                                          0.080, rolled I-sections 1–4, a thin tube with D/t = 1000 ~40
                                          (the shipped frame's "rigid" top member: 796).  Only too large
                                          is a signal: deliberately tiny I (pin-jointed members) is common
==================  ====================  ==========================================================

The likely unit is the one candidate that brings the value into the range — for E (MPa, kN/cm², GPa)
and the density (g/cm³, t/mm³, lbf·s²/in⁴) jointly, the pair whose wave speed is closest to that of
the common structural materials (:data:`TYPICAL_WAVE_SPEED`); for a section the one that gives the
member the aspect of a typical member (:data:`TYPICAL_ASPECT`).  When none does, the finding says
what is implausible without a unit.  The natural frequencies are the second signal: they scale with
√(E/ρ), so a finding on E or the density says by how much they are off; they are not checked on their
own (a slender member or a heavy point mass makes any low frequency real).  Point masses and matrix
models have no range to compare with and are not checked.

References
----------
.. [Ashby] M. F. Ashby, *Materials Selection in Mechanical Design*, 4th ed., Butterworth-Heinemann,
   2011, ch. 4 (the property charts: modulus–density, strength–density).
.. [Klein] C. A. Klein, G. F. Cardinale, "Young's modulus and Poisson's ratio of CVD diamond",
   *Diamond and Related Materials* 2 (1993) 918–923.
.. [CRC] *CRC Handbook of Chemistry and Physics*, 97th ed., 2016: osmium 22.59 g/cm³.

Where the findings go: :func:`cmsoc.model.build.build_model` and the Nastran builder
:func:`report` them; inside :func:`collected` (the configuration reader, which adds the file) they are
gathered, elsewhere each becomes an :class:`ImplausibleInputWarning` (Python's ``warnings``, shown once
per text); the command line prints each once as ``warning: <file>: <field>: ...`` on stderr
(:func:`printed`).  :func:`check_model` gives the findings of a built model on request (a model made in
Python with :func:`cmsoc.frame_from_arrays`, say).

This module is of the numerical layer: it reads specs and decks, never the configuration.
"""

from __future__ import annotations

import math
import sys
import warnings
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, replace
from typing import Callable, Iterable, Mapping

import numpy as np

from .spec import FrameSpec, NastranSpec

# -- ranges of real materials (SI; the module docstring gives the sources) ----------------------------
E_MIN, E_MAX = 1e6, 1.2e12                    # [Pa] soft elastomers .. diamond
G_MIN, G_MAX = 3e5, 5.5e11                    # [Pa] rubber .. diamond
DENSITY_MIN, DENSITY_MAX = 10.0, 22_600.0     # [kg/m³] foams, aerogels .. osmium
YIELD_MIN, YIELD_MAX = 1e5, 1e11              # [Pa] foams .. ideal strength (≈ E/10 of diamond)
WAVE_SPEED_MIN, WAVE_SPEED_MAX = 10.0, 25_000.0   # [m/s] √(E/ρ): soft rubber ~30 .. diamond 18,500
E_GUESS_MIN = 1e8           # [Pa] a unit guess must bring E at least here (timber across the grain, polymers)
DENSITY_GUESS_MIN = 100.0   # [kg/m³] ... and the density here (structural foams, balsa)
TYPICAL_WAVE_SPEED = 5_000.0                  # [m/s] steel, aluminium, titanium, glass, timber along the grain
TYPICAL_YIELD_STRAIN = 1 / 500                # σ_y/E of structural metals (S355 1.7e-3, 6061-T6 3.4e-3)
POISSON_G = 1 / 2.6                           # G/E at ν = 0.3: the guess of G's unit aims here
# -- sections against the model's lengths -------------------------------------------------------------
MAX_ASPECT = 0.5           # a section wider than this × the reference length is implausible
STRAIGHT_RTOL = 1e-6       # two elements meeting at a node with |cos| ≥ 1 − this are one member
MODEL_FRACTION = 0.25      # the reference length is at least this × the model's size (bounding-box diagonal)
TYPICAL_ASPECT = 0.03      # width / length of a typical member (a beam's depth ~1/20 of its span, a truss
                           # member's ~1/50): a unit guess aims here ...
PLAUSIBLE_ASPECT = 0.25    # ... and must bring the width to at most this × the reference length
SHAPE_MAX = 1e5            # I/A² (J/A²) above this: no real section (a thin tube of D/t = 1000: ~40)
SHAPE_TYPICAL = 0.3        # a unit guess of I aims here (rolled sections 0.08–4) ...
SHAPE_PLAUSIBLE = (1e-3, 1e3)   # ... and must bring I/A² into this range

# Candidate units: (name, factor to SI).
E_UNITS = (("MPa (N/mm²)", 1e6), ("kN/cm²", 1e7), ("GPa", 1e9), ("ksi", 6.894757e6), ("kPa", 1e3),
           ("psi", 6894.757))
E_SYSTEM_UNITS = (("psi", 6894.757), ("kPa", 1e3))     # an E in range re-read with a density out of range
DENSITY_UNITS = (("g/cm³ (t/m³)", 1e3), ("t/mm³", 1e12), ("kg/mm³", 1e9), ("lbf·s²/in⁴", 1.0687e7),
                 ("lb/in³", 27_679.9))
# Consistent non-SI systems (E's unit, the density's): a finding names the system once.
UNIT_SYSTEMS = {("MPa (N/mm²)", "t/mm³"): ("N–mm–t", ""), ("psi", "lbf·s²/in⁴"): ("in–lbf–s", ""),
                ("kPa", "kg/mm³"): ("mm–kg–s", ""),
                ("psi", "lb/in³"): ("in–lb", ": a weight density, Nastran's WTMASS = 1/386.1 missing?")}
AREA_UNITS = (("cm²", 1e-4), ("mm²", 1e-6))
MOMENT_UNITS = (("cm⁴", 1e-8), ("mm⁴", 1e-12))
LENGTH_UNITS = (("mm", 1e-3), ("cm", 1e-2))


@dataclass(frozen=True)
class Implausible:
    """One implausible value: the ``field`` as the user spells it (``materials.steel.E``; a deck's
    ``model.bdf``), what is implausible and the likely unit (``message``), the ``file`` once known."""

    field: str
    message: str
    file: str | None = None

    def with_file(self, file: str) -> "Implausible":
        """The same finding, naming ``file`` unless it already names one."""
        return self if self.file else replace(self, file=file)

    def __str__(self) -> str:
        return ": ".join(p for p in (self.file, self.field, self.message) if p)


class ImplausibleInputWarning(UserWarning):
    """An :class:`Implausible` finding as a Python warning (its ``finding`` attribute)."""

    def __init__(self, finding: Implausible):
        super().__init__(str(finding))
        self.finding = finding


# -- the channel ---------------------------------------------------------------------------------------
_SINK: ContextVar[list | None] = ContextVar("cmsoc_plausibility_sink", default=None)


def report(findings: Iterable[Implausible]) -> None:
    """Hand ``findings`` on: to the innermost :func:`collected` block, or as Python warnings."""
    findings = tuple(findings)
    sink = _SINK.get()
    if sink is not None:
        sink.extend(findings)
        return
    for f in findings:
        warnings.warn(ImplausibleInputWarning(f), stacklevel=3)


@contextmanager
def collected():
    """Gather the findings :func:`report` gets inside the block into the list it yields (not warned)."""
    sink: list[Implausible] = []
    token = _SINK.set(sink)
    try:
        yield sink
    finally:
        _SINK.reset(token)


@contextmanager
def printed(stream=None):
    """The command line's channel: the findings of the block, each printed once as
    ``warning: <file>: <field>: ...`` on ``stream`` (stderr) when the block succeeds."""
    with collected() as found:
        yield found
    out = stream if stream is not None else sys.stderr
    seen: set[str] = set()
    for f in found:
        line = f"warning: {f}"
        if line not in seen:
            seen.add(line)
            out.write(line + "\n")


# -- public checks ------------------------------------------------------------------------------------
def check_model(model) -> tuple[Implausible, ...]:
    """The findings of a built model: a frame from its spec and mesh, a Nastran model from its deck
    (read again); () for models without materials (matrices, lumped, ANSYS, the analytic beam)."""
    spec = getattr(model, "spec", None)
    if isinstance(spec, FrameSpec) and getattr(model, "mesh", None) is not None:
        return check_frame(spec, model.mesh)
    if isinstance(spec, NastranSpec):
        from .nastran import read_deck
        return check_deck(read_deck(spec.bdf, field="model.bdf"))
    return ()


def check_frame(spec: FrameSpec, mesh) -> tuple[Implausible, ...]:
    """The findings of a frame's materials and sections (``mesh``: the built model's, for the members'
    lengths).  Each material once, each section once per property."""
    out: list[Implausible] = []
    for name, m in spec.materials.items():
        at = lambda key, name=name: (f"materials.{name}.{key}", key)
        out += check_material(m.E, m.density, m.G, m.yield_stress, at)
    longest, size = _mesh_lengths(mesh)
    kind = spec.kind
    keys = ("area", "Iz") if kind == "frame2d" else ("area", "Iz", "Iy", "J")
    for name, sec in spec.sections.items():
        at = lambda key, name=name: (f"sections.{name}.{key}", key)
        props = sec.properties(kind)
        given = {k: getattr(sec, k) for k in keys if getattr(sec, k) is not None}
        out += check_section(props, given, sec.diameter, longest.get(name, 0.0), size, at)
    return tuple(out)


def check_deck(deck) -> tuple[Implausible, ...]:
    """The findings of a Nastran deck (:class:`cmsoc.model.nastran.NastranDeck`): each MAT1 used by a
    line element (RHO × WTMASS, the mass density the model gets) and each rod or beam property."""
    where = deck.path.name
    out: list[Implausible] = []
    index = {int(g): k for k, g in enumerate(deck.grid_ids)}
    xyz = np.asarray(deck.xyz, float)
    size = float(np.linalg.norm(np.ptp(xyz, axis=0))) if len(xyz) else 0.0
    segments = [(-el.eid if el.type == "CONROD" else el.pid, int(el.nodes[0]), int(el.nodes[1]))
                for el in deck.elements if all(int(n) in index for n in el.nodes)]
    longest = member_lengths(segments, lambda g: xyz[index[g]])
    used = sorted({deck.properties[k].mid for k in longest if k in deck.properties})
    names = {"E": "E", "G": "G", "density": "RHO" if deck.wtmass == 1.0 else "RHO × WTMASS", "yield_stress": "ST"}
    found: dict[tuple[str, str], list[int]] = {}       # (card, message) -> ids: one finding for equal cards
    for mid in used:
        m = deck.materials.get(mid)
        if m is None:
            continue
        derived = m.G > 0 and abs(m.G - m.E / (2 * (1 + m.nu))) <= 1e-6 * m.G      # blank G: from E and NU
        for f in check_material(m.E, m.rho * deck.wtmass, None if derived else m.G or None, m.yield_stress,
                                lambda key: ("model.bdf", names[key])):
            found.setdefault(("MAT1", f.message), []).append(mid)
    for key in sorted(longest, key=lambda k: (k < 0, abs(k))):
        p = deck.properties.get(key)
        if p is None:
            continue
        card, number = ("CONROD", -key) if key < 0 else (p.type, p.pid)
        derived = " (from OD and T)" if p.type == "PTUBE" else ""
        labels = {"area": "A" + derived, "Iz": "I1", "Iy": "I2", "J": "J" + derived}
        values = {"area": p.A, "Iz": p.I1, "Iy": p.I2, "J": p.J}
        given = {k: v for k, v in values.items() if v and v > 0 and not (derived and k == "J")}   # OD once
        for f in check_section(given, given, None, longest[key], size, lambda k, labels=labels: ("model.bdf", labels[k])):
            found.setdefault((card, f.message), []).append(number)
    out = []
    for (card, message), ids in found.items():
        shown = ", ".join(map(str, ids[:6])) + (f" and {len(ids) - 6} more" if len(ids) > 6 else "")
        out.append(Implausible("model.bdf", f"{where}: {card} {shown}: {message}"))
    return tuple(out)


# -- materials ----------------------------------------------------------------------------------------
Where = Callable[[str], "tuple[str, str]"]     # key -> (field, how the message names the value)


def _fmt(x: float) -> str:
    """4 significant digits; a number between 1e-3 and 1e7 without an exponent (E = 210000, not 2.1e+05)."""
    text = f"{x:.4g}"
    return np.format_float_positional(float(text), trim="-") if 1e-3 <= abs(x) < 1e7 else text


def _units(value: float, units, lo: float, hi: float) -> list[tuple[str, float]]:
    """The candidate units that bring ``value`` into [lo, hi]."""
    return [(u, f) for u, f in units if lo <= value * f <= hi]


def _log_distance(x: float, target: float) -> float:
    return abs(math.log(x / target)) if x > 0 and target > 0 else math.inf


def check_material(E: float, density: float, G: float | None, yield_stress: float | None,
                   at: Where) -> list[Implausible]:
    """Findings on one material: E, the density, G and the yield stress against the ranges of real
    materials, E and the density jointly against the wave speed (module docstring).  ``at(key)`` gives
    the field and the value's name for key ``E``, ``density``, ``G``, ``yield_stress``."""
    out: list[Implausible] = []
    massless = not density > 0
    e_ok = E_MIN <= E <= E_MAX
    d_ok = massless or DENSITY_MIN <= density <= DENSITY_MAX
    e_unit, e_f, d_unit, d_f = _likely_units(E, density, e_ok, d_ok, massless)
    (e_field, e_label), (d_field, d_label) = at("E"), at("density")
    system = UNIT_SYSTEMS.get((e_unit, d_unit))
    if system is not None:                         # a consistent non-SI system: one finding, both values
        name, note = system
        out.append(Implausible(e_field, f"{e_label} = {_fmt(E)} and {d_label} = {_fmt(density)} look like the "
                                        f"{name} system ({e_unit}, {d_unit}{note}); cmsoc computes in SI: Pa "
                                        f"({_fmt(E * e_f)}), kg/m³ ({_fmt(density * d_f)}) and lengths in m"))
    elif e_unit and massless:                      # the masses are point masses: their unit is not known
        out.append(Implausible(e_field, f"{e_label} = {_fmt(E)} looks like {e_unit}; cmsoc expects Pa: "
                                        f"{_fmt(E * e_f)} — unless the whole model (lengths, point masses) is in "
                                        "another consistent system, as kip and inch"))
    elif e_unit:
        out.append(Implausible(e_field, f"{e_label} = {_fmt(E)} looks like {e_unit}; cmsoc expects Pa: "
                                        f"{_fmt(E * e_f)} (as given, this alone makes every natural frequency "
                                        f"{_fmt(math.sqrt(e_f))} × too low)"))
    elif not e_ok:
        out.append(Implausible(e_field, f"{e_label} = {_fmt(E)} Pa is softer than any structural material (soft "
                                        f"elastomers: {E_MIN:.0e} Pa): check its unit (cmsoc expects Pa)"
                               if E < E_MIN else
                               f"{e_label} = {_fmt(E)} Pa is stiffer than any real material (diamond: {E_MAX:.2g} "
                               "Pa): check its unit (cmsoc expects Pa); a rigid link is better a rigid body"))
    if system is None and d_unit:
        out.append(Implausible(d_field, f"{d_label} = {_fmt(density)} looks like {d_unit}; cmsoc expects kg/m³: "
                                        f"{_fmt(density * d_f)} (as given, this alone makes every natural frequency "
                                        f"{_fmt(math.sqrt(d_f))} × too high)"))
    elif not d_ok and not d_unit:
        out.append(Implausible(d_field, f"{d_label} = {_fmt(density)} kg/m³ is lighter than any structural material "
                                        f"(foams: {DENSITY_MIN:g} kg/m³): check its unit (cmsoc expects kg/m³; 0 "
                                        "makes the members massless)" if density < DENSITY_MIN else
                               f"{d_label} = {_fmt(density)} kg/m³ is denser than any material (osmium: "
                               f"{DENSITY_MAX:,.0f} kg/m³): check its unit (cmsoc expects kg/m³); non-structural "
                               "mass is better given as point masses"))
    if e_ok and d_ok and not massless:
        c = math.sqrt(E / density)
        if not WAVE_SPEED_MIN <= c <= WAVE_SPEED_MAX:
            out.append(Implausible(e_field, f"{e_label} = {_fmt(E)} with {d_label} = {_fmt(density)} gives a wave "
                                            f"speed √(E/ρ) = {_fmt(c)} m/s, outside that of every solid "
                                            f"({WAVE_SPEED_MIN:g} to {WAVE_SPEED_MAX:,.0f} m/s): one of them is in "
                                            "another unit (cmsoc expects Pa and kg/m³)"))
    E_si = E * e_f
    if G is not None and G > 0 and not G_MIN <= G <= G_MAX:
        out.append(_guessed(G, E_si * POISSON_G, E_UNITS, (G_MIN, G_MAX), "Pa", at("G"),
                            f"outside the shear moduli of real materials ({G_MIN:.0e} to {G_MAX:.2g} Pa)"))
    if yield_stress is not None and yield_stress > 0 and not YIELD_MIN <= yield_stress <= YIELD_MAX:
        out.append(_guessed(yield_stress, E_si * TYPICAL_YIELD_STRAIN, E_UNITS, (YIELD_MIN, YIELD_MAX), "Pa",
                            at("yield_stress"),
                            f"outside the strengths of real materials ({YIELD_MIN:.0e} to {YIELD_MAX:.0e} Pa)"))
    return out


def _likely_units(E: float, density: float, e_ok: bool, d_ok: bool, massless: bool):
    """(E's unit, factor, the density's unit, factor) that best explain E and the density: "" and 1 for a
    value taken as given.  A value out of range takes a candidate unit that brings it among the structural
    materials (E ≥ E_GUESS_MIN, density ≥ DENSITY_GUESS_MIN; no guess otherwise); of the
    pairs, the one whose wave speed is closest to TYPICAL_WAVE_SPEED.  An E in range is re-read only
    together with a density out of range, and only as a unit of a consistent system (psi with
    lbf·s²/in⁴, kPa with kg/mm³)."""
    e_opts = [("", 1.0)] if e_ok else _units(E, E_UNITS, E_GUESS_MIN, E_MAX)
    d_opts = [("", 1.0)] if d_ok else _units(density, DENSITY_UNITS, DENSITY_GUESS_MIN, DENSITY_MAX)
    if e_ok and not d_ok:
        e_opts += _units(E, E_SYSTEM_UNITS, E_GUESS_MIN, E_MAX)
    pairs = [(e, d) for e in e_opts for d in d_opts
             if (e[0], d[0]) in UNIT_SYSTEMS or not (e_ok and e[0])]
    if not massless:
        pairs.sort(key=lambda p: _log_distance(math.sqrt(E * p[0][1] / (density * p[1][1])), TYPICAL_WAVE_SPEED))
    if pairs:
        (e_unit, e_f), (d_unit, d_f) = pairs[0]
    else:
        e_unit, e_f = e_opts[0] if e_opts and not (e_ok and len(e_opts) > 1 and not d_opts) else ("", 1.0)
        d_unit, d_f = d_opts[0] if d_opts else ("", 1.0)
    return e_unit, e_f, d_unit, d_f


def _guessed(value: float, target: float, units, bounds, si: str, where: tuple[str, str], what: str) -> Implausible:
    """A finding on ``value`` (outside ``bounds``) naming the candidate unit closest to ``target``."""
    field, label = where
    opts = sorted(_units(value, units, *bounds), key=lambda u: _log_distance(value * u[1], target))
    if opts:
        unit, f = opts[0]
        return Implausible(field, f"{label} = {_fmt(value)} looks like {unit}; cmsoc expects {si}: {_fmt(value * f)}")
    return Implausible(field, f"{label} = {_fmt(value)} {si} is {what}: check its unit (cmsoc expects {si})")


# -- sections -----------------------------------------------------------------------------------------
def _mesh_lengths(mesh) -> tuple[dict[str, float], float]:
    """The longest member of each section (:func:`member_lengths`) and the model's size (bounding-box
    diagonal) of a mesh."""
    coords = np.asarray(mesh.coords, float)
    size = float(np.linalg.norm(np.ptp(coords, axis=0))) if len(coords) else 0.0
    segments = [(ln.section, ln.nodes[0], ln.nodes[-1]) for ln in mesh.lines]
    return member_lengths(segments, lambda n: coords[n - 1]), size


def member_lengths(segments, xyz) -> dict:
    """The longest member through each section: ``segments`` (section, node, node) — lines or elements —
    joined into one member where exactly two meet at a node in a straight line (a member divided into
    elements, as a deck or explicit [[elements]] give it, stepped or not); ``xyz(node)`` the coordinates."""
    parent = list(range(len(segments)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    at: dict = {}
    for k, (_, a, b) in enumerate(segments):
        at.setdefault(a, []).append(k)
        at.setdefault(b, []).append(k)
    vec = [np.asarray(xyz(b), float) - np.asarray(xyz(a), float) for _, a, b in segments]
    length = [float(np.linalg.norm(v)) for v in vec]
    for ks in at.values():
        if len(ks) == 2 and length[ks[0]] > 0 and length[ks[1]] > 0:
            cos = abs(float(vec[ks[0]] @ vec[ks[1]])) / (length[ks[0]] * length[ks[1]])
            if cos >= 1 - STRAIGHT_RTOL:
                parent[root(ks[0])] = root(ks[1])
    total: dict[int, float] = {}
    for k in range(len(segments)):
        total[root(k)] = total.get(root(k), 0.0) + length[k]
    longest: dict = {}
    for k, (section, _, _) in enumerate(segments):
        longest[section] = max(longest.get(section, 0.0), total[root(k)])
    return longest


_WIDTH = {"area": lambda A: math.sqrt(A), "Iz": lambda I: (12 * I) ** 0.25, "Iy": lambda I: (12 * I) ** 0.25,
          "J": lambda J: (12 * J) ** 0.25, "diameter": lambda d: d}
_UNITS = {"area": (AREA_UNITS, "m²"), "Iz": (MOMENT_UNITS, "m⁴"), "Iy": (MOMENT_UNITS, "m⁴"),
          "J": (MOMENT_UNITS, "m⁴"), "diameter": (LENGTH_UNITS, "m")}
_WIDTH_WORDS = {"area": "√A", "Iz": "(12 Iz)^¼, a square's", "Iy": "(12 Iy)^¼, a square's",
                "J": "(12 J)^¼, a square's", "diameter": "its diameter"}


def _likely(value: float, opts, si: str) -> str:
    """': it looks like cm² (cmsoc expects m²: 0.0033) or mm² (3.3e-05)', the likeliest unit first."""
    if not opts:
        return f": check its unit (cmsoc expects {si})"
    (unit, f), *rest = opts
    return (f": it looks like {unit} (cmsoc expects {si}: {_fmt(value * f)})"
            + "".join(f" or {u} ({_fmt(value * g)})" for u, g in rest))


def check_section(props: Mapping[str, float], given: Mapping[str, float], diameter: float | None,
                  longest: float, size: float, at: Where) -> list[Implausible]:
    """Findings on one section: the width its ``diameter`` and each ``given`` property (area, Iz, Iy, J)
    implies against MAX_ASPECT × the reference length (the section's ``longest`` member, at least
    MODEL_FRACTION × the model's ``size``), and I/A², J/A² of the effective ``props`` against SHAPE_MAX."""
    ref = max(longest, MODEL_FRACTION * size)
    out: list[Implausible] = []
    if not ref > 0:
        return out
    reference = (f"on members at most {_fmt(longest)} m long" if longest >= MODEL_FRACTION * size else
                 f"in a model {_fmt(size)} m across")
    flagged = set()
    checks = ([("diameter", diameter)] if diameter is not None else []) + list(given.items())
    for key, value in checks:
        if not value > 0:
            continue
        width = _WIDTH[key](value)
        if width <= MAX_ASPECT * ref:
            continue
        flagged.add(key)
        units, si = _UNITS[key]
        opts = [(u, f) for u, f in units if _WIDTH[key](value * f) <= PLAUSIBLE_ASPECT * ref]
        opts.sort(key=lambda u: _log_distance(_WIDTH[key](value * u[1]), TYPICAL_ASPECT * ref))
        field, label = at(key)
        text = f"{label} = {_fmt(value)} makes a section {_fmt(width)} m wide ({_WIDTH_WORDS[key]}) {reference}"
        out.append(Implausible(field, text + _likely(value, opts, si)))
    area = props.get("area")
    if area and area > 0 and "area" not in flagged and not ("diameter" in flagged and "area" not in given):
        for key in ("Iz", "Iy", "J"):
            value = props.get(key)
            if key not in given or key in flagged or not value or not value > 0:
                continue
            shape = value / area**2
            if shape <= SHAPE_MAX:
                continue
            units, si = _UNITS[key]
            lo, hi = SHAPE_PLAUSIBLE
            opts = sorted(((u, f) for u, f in units if lo <= shape * f <= hi),
                          key=lambda u: _log_distance(shape * u[1], SHAPE_TYPICAL))
            field, label = at(key)
            _, a_label = at("area")
            text = (f"{label} = {_fmt(value)} with {a_label} = {_fmt(area)}: {key}/A² = {_fmt(shape)}, above any real "
                    f"section (a solid square 0.083, I-sections 1–4, a thin tube with D/t = 1000 ~40)")
            out.append(Implausible(field, text + _likely(value, opts, si)))
    return out
