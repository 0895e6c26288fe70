"""The analytic simply supported Euler–Bernoulli beam of §3.2.2.

Modes φ_i(x) = s·sin(iπx/L) with s = sqrt(2/(ρA·L)) for mass normalisation
(∫ρA φ_i² dx = 1), ω_i = (iπ/L)²·sqrt(EI/ρA).  The thesis uses the
unnormalised sin(iπx/L): B̂ differs by the factor s, so λ (a ratio of
n_a × n_a minors) is unchanged and κ = 1/|det B̂[:n_a]| is divided by s^n_a.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class SimplySupportedBeam:
    length: float = 1.0
    EI: float = 1.0
    mass_per_length: float = 1.0
    title: str = ""
    kind: str = "ss_beam"

    def __post_init__(self):
        for name in ("length", "EI", "mass_per_length"):
            if not getattr(self, name) > 0:
                raise InputError(f"model.{name}", f"must be positive, got {getattr(self, name)}")

    @property
    def normalisation(self) -> float:
        return float(np.sqrt(2.0 / (self.mass_per_length * self.length)))

    def omega(self, count: int) -> np.ndarray:
        i = np.arange(1, count + 1)
        return (i * np.pi / self.length) ** 2 * np.sqrt(self.EI / self.mass_per_length)

    # -- the model protocol (cmsoc.model.base.StructureModel) ----------------
    has_dofs = False            # no DOF space: no outputs, sensors or DOF-space gains
    mesh = None
    damping = None
    n_dof = None
    max_modes = None            # as many modes as asked for

    def full_dof(self, ref, field: str) -> int:
        raise InputError(field, f"an {self.kind} model has no DOFs (refer to positions x along the beam)")

    def modal_input_matrix(self, modes, actuators, n_modes: int | None = None) -> np.ndarray:
        """B̂[i, j] = φ_i(x_j): a point force at x_j (2.9b)."""
        n_modes = modes.count if n_modes is None else n_modes
        return self.shapes([a.position for a in actuators], n_modes).T

    def shapes(self, x, count: int) -> np.ndarray:
        """Mass-normalised φ_i(x): array (len(x), count)."""
        x = np.atleast_1d(np.asarray(x, float))
        i = np.arange(1, count + 1)
        return self.normalisation * np.sin(np.outer(x, i) * np.pi / self.length)
