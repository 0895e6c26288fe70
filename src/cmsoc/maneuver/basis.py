"""The exact maneuver in the closed-form basis (4.17) of the roots of (3.17) (§4.2).

The roots r are the Hamiltonian's eigenvalues, clustered; a root of multiplicity m
contributes t^j e^{rt}, j < m, in real form (e^{at} t^j cos bt and e^{at} t^j sin bt for a
pair a ± ib).  The coefficients of rows·x(t) and of F_a(t) in this basis are fitted by
least squares to the exact solution and checked by the relative residual of the fit
(:func:`closed_form_basis`).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as la

from ..errors import SolverError

from ..control.problem import ModalProblem, hamiltonian
from .solution import ManeuverSolution


def closed_form_basis(sol: ManeuverSolution, problem: ModalProblem, rows: np.ndarray, tol: float = 1e-6):
    """Coefficients of rows·x(t) (and of F_a) in the basis t^j e^{rt} of the roots of (3.17).

    Roots are the Hamiltonian's eigenvalues, clustered within ``tol`` (relative);
    a cluster of multiplicity m contributes t^j e^{rt}, j < m, in real form
    (e^{at}t^j cos bt and sin bt for a pair a ± ib).  Returns (labels, coefficients
    (rows, n_basis), relative fit residual).  For the gantry of §4.2 the basis is
    1, t, t², t³, sin ω2t, cos ω2t, t sin ω2t, t cos ω2t — (4.17).
    """
    ev = la.eigvals(hamiltonian(problem))
    scale = max(np.abs(ev).max(), 1.0)
    clusters: list[list[complex]] = []
    for r in sorted(ev, key=lambda z: (round(z.real, 6), round(abs(z.imag), 6), z.imag)):
        for c in clusters:
            if abs(r - c[0]) <= tol * scale:
                c.append(r)
                break
        else:
            clusters.append([r])
    funcs, labels = [], []
    for c in clusters:
        r = complex(np.mean(c))
        r = complex(0.0 if abs(r.real) <= tol * scale else r.real, 0.0 if abs(r.imag) <= tol * scale else r.imag)
        if r.imag < 0:
            continue
        for j in range(len(c)):
            if r.imag == 0:
                funcs.append(lambda t, j=j, a=r.real: t**j * np.exp(a * t))
                labels.append(_label(j, r.real, 0.0, ""))
            else:
                funcs.append(lambda t, j=j, a=r.real, b=r.imag: t**j * np.exp(a * t) * np.sin(b * t))
                labels.append(_label(j, r.real, r.imag, "sin"))
                funcs.append(lambda t, j=j, a=r.real, b=r.imag: t**j * np.exp(a * t) * np.cos(b * t))
                labels.append(_label(j, r.real, r.imag, "cos"))
    t = np.linspace(0, sol.horizon, 1201)
    x, f = sol.evaluate(t)
    Y = np.hstack([x @ rows.T, f])
    with np.errstate(over="ignore", invalid="ignore"):
        Phi = np.stack([fn(t) for fn in funcs], axis=1)
    if not (np.all(np.isfinite(Phi)) and np.all(np.isfinite(Y))):
        raise SolverError(f"the closed-form basis overflows over t_f = {sol.horizon:g} s (e^(|Re r|·t_f) of its "
                          "fastest root exceeds the float range): no coefficients")
    coef, *_ = la.lstsq(Phi, Y)
    resid = float(np.abs(Phi @ coef - Y).max() / max(np.abs(Y).max(), 1e-300))
    return labels, coef.T, resid


def _label(j, a, b, trig):
    parts = [f"t^{j}" if j > 1 else ("t" if j == 1 else "")]
    if a:
        parts.append(f"exp({a:.4g}t)")
    if trig:
        parts.append(f"{trig}({b:.4g}t)")
    return "·".join(p for p in parts if p) or "1"
