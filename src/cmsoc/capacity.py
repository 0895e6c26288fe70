"""What a member can take: the axial capacity of an actuator that replaces a member.

An axial actuator that takes the place of a member (a ``members`` candidate, or
``between`` the two end nodes of a line) carries the member's force, in
tension and in compression.  Its capacity is the smaller of

* the squash (yield) load  N_y = σ_y · A, and
* the Euler load of the member's weaker bending axis,
  N_cr = π² E I_min / (K L)²,

with σ_y the yield stress of the section's material (``[materials.<m>]
yield_stress``), A the area, I_min = min(I_z, I_y) (frame2d: I_z, the only
in-plane axis), L the length of the member (its line, end node to end node,
however finely it is meshed) and K the effective-length factor
(``[sections.<s>] buckling_length_factor``, default 1: pin-ended, the
member of a truss).

Neither the actuator's own hardware limit nor the joint is modelled: the
figure says what the *member* takes, which is what the actuator must not
exceed if it is to replace it.  A member of a material without a yield
stress, a vector or point actuator and an actuator between nodes that are not
a member's ends have no capacity (``None``).

References
----------
.. [Euler] L. Euler (1744), the elastic critical load of a pin-ended column,
   e.g. S. P. Timoshenko, J. M. Gere, *Theory of Elastic Stability*, 2nd ed.
   (1961), §2.1, eq. (2-3): P_cr = π² EI / L², and §2.3 for the effective length K L.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MemberCapacity:
    """The axial capacity of the member an actuator replaces."""

    member: str                 # the member's (line's) name
    section: str
    length: float               # L [m], end node to end node
    yield_force: float          # σ_y A [N]
    buckling_force: float | None    # π² E I_min / (K L)² [N]; None: the section has no bending inertia (a
                                    # Nastran PROD/CONROD rod), buckling is not checked

    @property
    def capacity(self) -> float:
        """min(σ_y A, π² E I_min / (K L)²) [N]."""
        return self.yield_force if self.buckling_force is None else min(self.yield_force, self.buckling_force)

    @property
    def governs(self) -> str:
        """``"buckling"`` or ``"yield"``: which of the two sets the capacity."""
        return "buckling" if self.buckling_force is not None and self.buckling_force < self.yield_force else "yield"

    def to_dict(self) -> dict:
        return {"member": self.member, "section": self.section, "length": self.length,
                "yield_force": self.yield_force, "buckling_force": self.buckling_force,
                "capacity": self.capacity, "governs": self.governs}


def euler_load(E: float, I: float, length: float, k: float = 1.0) -> float:
    """π² E I / (k L)²: the elastic critical load of a column of effective length k L [N]."""
    return float(np.pi**2 * E * I / (k * length) ** 2)


def member_of(model, actuator):
    """The mesh line (member) whose two end nodes the axial ``actuator`` joins, else None."""
    mesh = getattr(model, "mesh", None)
    if mesh is None or getattr(actuator, "kind", None) != "between" or len(actuator.nodes) != 2:
        return None
    ends = frozenset(actuator.nodes)
    for line in mesh.lines:
        if frozenset((line.nodes[0], line.nodes[-1])) == ends:
            return line
    return None


def member_capacity(model, actuator) -> MemberCapacity | None:
    """The capacity of the member ``actuator`` replaces (see the module docstring), or None.

    Parameters
    ----------
    model : FEModel
        A frame model that keeps its sections (``model.sections``).
    actuator : Actuator
        A resolved actuator (:mod:`cmsoc.actuators`).

    Returns
    -------
    MemberCapacity or None
        None where the actuator replaces no member, or the member's material has no yield stress.
    """
    line = member_of(model, actuator)
    sections = getattr(model, "sections", None)
    if line is None or not sections or line.section not in sections:
        return None
    sec = sections[line.section]
    sigma_y = getattr(sec, "yield_stress", None)
    if sigma_y is None:
        return None
    x = model.mesh.coords
    length = float(np.linalg.norm(x[line.nodes[-1] - 1] - x[line.nodes[0] - 1]))
    bending = [i for i in ((sec.Iz, sec.Iy) if model.mesh.dim == 3 else (sec.Iz,)) if i and i > 0]
    k = getattr(sec, "buckling_length_factor", 1.0) or 1.0
    return MemberCapacity(member=line.label, section=line.section, length=length,
                          yield_force=float(sigma_y * sec.area),
                          buckling_force=euler_load(sec.E, min(bending), length, k) if bending else None)
