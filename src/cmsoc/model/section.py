"""Cross-section and material of a frame member."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Section:
    """Material and section of a beam element: E [Pa], density [kg/m³], area [m²],
    Iz, Iy [m⁴] (bending about the local z and y axes), J [m⁴] (torsion), G [Pa],
    the orientation vector of the local y axis (frame3d), the yield stress [Pa] of the
    material (None: not given), the buckling length factor (effective length / length) and the
    EN 1993-1-1 buckling curve (a0 | a | b | c | d, Table 6.2; None: not given)."""

    E: float
    density: float
    area: float
    Iz: float
    Iy: float = 0.0
    J: float = 0.0
    G: float = 0.0
    orientation: tuple[float, float, float] | None = None
    yield_stress: float | None = None
    buckling_length_factor: float = 1.0
    buckling_curve: str | None = None
