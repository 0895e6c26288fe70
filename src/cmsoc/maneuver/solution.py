"""A maneuver's solution, its peaks, and how another method's solution is compared with the exact one.

A :class:`ManeuverSolution` holds the modal state x = (η, η̇) and the actuator forces
F_a sampled on [0, t_f] and the cost ½∫₀^{t_f}(ηᵀQdη + η̇ᵀQvη̇ + UᵀRU) dt; an exact
solution can also be evaluated anywhere.  Its peaks max_t |y_j(t)| are taken on a
uniform grid and refined between grid points by a bounded scalar search
(:func:`peak_abs_exact`).  Another method's solution (F̂, Ĵ) is compared with the exact
one (F, J) by

    peak_force_rel = max_a |F̂_a − F_a| / F_a,   cost_rel = |Ĵ − J| / |J|

over the actuators' peak forces (:func:`agreement`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class ManeuverSolution:
    """A maneuver sampled on a grid; exact solutions can also be evaluated anywhere."""

    method: str
    horizon: float
    times: np.ndarray
    states: np.ndarray          # (n_t, 2n_m) x = (η, η̇)
    forces: np.ndarray          # (n_t, n_a)
    cost: float
    status: str = "optimal"
    info: dict = field(default_factory=dict)
    evaluate: object = None     # exact: t -> (states, forces)

    @property
    def peak_forces(self) -> np.ndarray:
        return np.abs(self.forces).max(axis=0)


def peak_abs_exact(sol: ManeuverSolution, rows: np.ndarray | None = None, n_grid: int = 4001):
    """Peak |F_a| (or |rows·x|) of an exact maneuver, refined between grid points.

    max_t |y_j(t)| on a uniform grid of ``n_grid`` points (one vectorised evaluation),
    then a bounded scalar search on the two grid intervals around each maximum.

    Parameters
    ----------
    sol : ManeuverSolution
        An exact solution (with ``evaluate``).
    rows : (k, 2n_m) array, optional
        Output rows; default the actuator forces.
    n_grid : int
        Points of the search grid.

    Returns
    -------
    (k,) or (n_a,) array
        The peaks.
    """
    from scipy.optimize import minimize_scalar

    t = np.linspace(0, sol.horizon, n_grid)
    x, f = sol.evaluate(t)
    y = np.abs(f if rows is None else x @ rows.T)
    out = np.empty(y.shape[1])
    for j in range(y.shape[1]):
        i = int(np.argmax(y[:, j]))
        lo, hi = t[max(i - 1, 0)], t[min(i + 1, len(t) - 1)]

        def g(tt, j=j):
            xx, ff = sol.evaluate([tt])
            return -abs(float((ff if rows is None else xx @ rows.T)[0, j]))
        r = minimize_scalar(g, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10 * sol.horizon})
        out[j] = max(y[i, j], -r.fun)
    return out


def agreement(exact: ManeuverSolution, other: ManeuverSolution, peak: np.ndarray | None = None) -> dict:
    """Relative differences of another method's solution from the exact one.

    peak_force_rel = max_a |F̂_a − F_a| / F_a over the actuators' peak forces,
    cost_rel = |Ĵ − J| / |J| (None if J = 0).

    Parameters
    ----------
    exact, other : ManeuverSolution
        The exact solution and the one checked.
    peak : array, optional
        The exact peak forces if already known (:func:`peak_abs_exact`).

    Returns
    -------
    dict
        ``peak_force_rel``, ``cost_rel``, ``intervals`` (of ``other``), ``method`` (of ``other``).
    """
    pk = peak_abs_exact(exact) if peak is None else peak
    return {"peak_force_rel": float(np.max(np.abs(other.peak_forces - pk) / pk)),
            "cost_rel": float(abs(other.cost - exact.cost) / abs(exact.cost)) if exact.cost else None,
            "intervals": other.info.get("intervals"), "method": other.method}
