"""Units of the quantities cmsoc prints, in one place.

B̂ = ΦᵀB of mass-normalised modes (φᵀMφ = 1, so φ is in kg^-½ for displacements in m and forces in
N) is in kg^-½ per actuator column, and κ = 1/|det B̂[first n_a rows]| of an n_a × n_a minor is in
kg^(n_a/2); λ (a ratio of two such minors) is dimensionless.  The cost J = ½∫(ηᵀQdη + η̇ᵀQvη̇ + UᵀRU) dt
(3.7) with the energy-form weights is an energy integrated over time, in J·s.
"""

from __future__ import annotations

__all__ = ["COST_UNIT", "kappa_unit"]

COST_UNIT = "J·s"


def kappa_unit(n_a: int) -> str:
    """The unit of κ for n_a actuators, kg^(n_a/2): '√kg', 'kg', 'kg^1.5', 'kg^2', ... ('' for n_a = 0)."""
    if n_a <= 0:
        return ""
    if n_a == 1:
        return "√kg"
    if n_a == 2:
        return "kg"
    return f"kg^{n_a / 2:g}"
