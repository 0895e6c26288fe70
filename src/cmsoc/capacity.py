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
.. [EN1993] EN 1993-1-1:2005, Eurocode 3: Design of steel structures, §6.2.3 (tension
   N_t,Rd = A f_y / γ_M0), §6.2.4 (compression N_c,Rd = A f_y / γ_M0) and §6.3.1 (flexural
   buckling: N_b,Rd = χ A f_y / γ_M1, eqs. (6.47), (6.49), (6.50); Table 6.1 for the imperfection
   factor α of the buckling curves a0 … d).
.. [AISC360] ANSI/AISC 360-16, Specification for Structural Steel Buildings, §D2 (tensile
   yielding, φ_t = 0.90) and §E3 (flexural buckling, eqs. E3-1 … E3-4, φ_c = 0.90).

Design codes (``[search] capacity_code``)
-----------------------------------------
``euler`` (the default) is the figure above, the same in tension and compression.
``en1993`` and ``aisc360`` give a *design resistance* for each sign of the force:

* EN 1993-1-1: N_cr = π² E I_min / (K L)², λ̄ = √(A f_y / N_cr),
  Φ = ½[1 + α(λ̄ − 0.2) + λ̄²], χ = min(1, 1 / (Φ + √(Φ² − λ̄²))) (χ = 1 for λ̄ ≤ 0.2);
  compression min(A f_y / γ_M0, χ A f_y / γ_M1), tension A f_y / γ_M0.
* AISC 360-16: r = √(I_min / A), F_e = π² E / (K L / r)²; F_cr = 0.658^(F_y/F_e) F_y when
  K L / r ≤ 4.71 √(E / F_y), else 0.877 F_e; compression φ_c F_cr A, tension φ_t F_y A.

A member actuator's force F_a > 0 pushes its end nodes apart (:func:`cmsoc.actuators.between`): the
member is in compression.  The peak compressive force max_t F_a(t) is checked against the compression
resistance (buckling), the peak tensile force max_t −F_a(t) against the tension resistance (yield).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .errors import InputError


ALPHA = {"a0": 0.13, "a": 0.21, "b": 0.34, "c": 0.49, "d": 0.76}   # EN 1993-1-1 Table 6.1
PHI_C = 0.9                 # AISC 360-16 §E1: resistance factor in compression
PHI_T = 0.9                 # AISC 360-16 §D2(a): tensile yielding on the gross section
CODE_WORDS = {"euler": "min(σ_y·A, π²EI/(KL)²)", "en1993": "EN 1993-1-1 §6.3.1",
              "aisc360": "AISC 360-16 §E3"}


def en1993(A: float, I: float, E: float, fy: float, Lcr: float, curve: str,
           gamma_m: tuple[float, float] = (1.0, 1.0)) -> dict:
    """EN 1993-1-1 axial resistances of a member (§6.2.3, §6.2.4, §6.3.1.2).

    Returns {N_cr, lambda_bar, alpha, Phi, chi, N_c_Rd, N_b_Rd, N_t_Rd, compression, tension} [N] with
    compression = min(N_c,Rd, N_b,Rd) and tension = N_t,Rd."""
    g0, g1 = gamma_m
    alpha = ALPHA[curve]
    N_cr = float(np.pi**2 * E * I / Lcr**2)
    lam = math.sqrt(A * fy / N_cr)
    Phi = 0.5 * (1.0 + alpha * (lam - 0.2) + lam**2)
    chi = 1.0 if lam <= 0.2 else min(1.0, 1.0 / (Phi + math.sqrt(Phi**2 - lam**2)))
    N_c, N_b, N_t = A * fy / g0, chi * A * fy / g1, A * fy / g0
    return {"N_cr": N_cr, "lambda_bar": lam, "alpha": alpha, "Phi": Phi, "chi": chi, "N_c_Rd": N_c,
            "N_b_Rd": N_b, "N_t_Rd": N_t, "gamma_m0": g0, "gamma_m1": g1, "compression": min(N_c, N_b),
            "tension": N_t}


def aisc360(A: float, I: float, E: float, Fy: float, KL: float) -> dict:
    """AISC 360-16 axial design strengths of a member (§D2(a), §E3).

    Returns {r, slenderness (KL/r), slenderness_limit (4.71√(E/F_y)), F_e, F_cr, compression (φ_c F_cr A),
    tension (φ_t F_y A)} [N, Pa, m]."""
    r = math.sqrt(I / A)
    slender = KL / r
    limit = 4.71 * math.sqrt(E / Fy)
    Fe = float(np.pi**2 * E / slender**2)
    Fcr = 0.658 ** (Fy / Fe) * Fy if slender <= limit else 0.877 * Fe
    return {"r": r, "slenderness": slender, "slenderness_limit": limit, "F_e": Fe, "F_cr": Fcr,
            "phi_c": PHI_C, "phi_t": PHI_T, "compression": PHI_C * Fcr * A, "tension": PHI_T * Fy * A}


@dataclass(frozen=True)
class MemberCapacity:
    """The axial capacity of the member an actuator replaces."""

    member: str                 # the member's (line's) name
    section: str
    length: float               # L [m], end node to end node
    yield_force: float          # σ_y A [N]
    buckling_force: float | None    # π² E I_min / (K L)² [N]; None: the section has no bending inertia (a
                                    # Nastran PROD/CONROD rod), buckling is not checked
    code: str = "euler"         # euler | en1993 | aisc360
    compression_force: float | None = None   # N: the code's design resistance in compression (None: euler)
    tension_force: float | None = None       # N: in tension (None: euler)
    figures: Mapping = field(default_factory=dict)    # the code's intermediate figures (χ, Φ, λ̄; F_e, F_cr)

    @property
    def capacity(self) -> float:
        """euler: min(σ_y A, π² E I_min / (K L)²); a code: the smaller of its two resistances [N]."""
        if self.code != "euler":
            return min(self.compression_force, self.tension_force)
        return self.yield_force if self.buckling_force is None else min(self.yield_force, self.buckling_force)

    @property
    def compression(self) -> float:
        """The resistance a compressive peak is checked against [N] (euler: :attr:`capacity`)."""
        return self.capacity if self.code == "euler" else self.compression_force

    @property
    def tension(self) -> float:
        """The resistance a tensile peak is checked against [N] (euler: :attr:`capacity`, as before)."""
        return self.capacity if self.code == "euler" else self.tension_force

    @property
    def compression_governs(self) -> str:
        """``"buckling"`` or ``"yield"``: which sets the compression resistance."""
        if self.code == "en1993":
            return "buckling" if self.figures["N_b_Rd"] < self.figures["N_c_Rd"] else "yield"
        if self.code == "aisc360":
            return "buckling" if self.compression_force < self.tension_force else "yield"   # F_cr < F_y
        return self.governs

    @property
    def tension_governs(self) -> str:
        return "yield" if self.code != "euler" else self.governs

    @property
    def governs(self) -> str:
        """``"buckling"`` or ``"yield"``: which of the two sets the capacity."""
        if self.code != "euler":
            return self.compression_governs if self.compression_force <= self.tension_force else "yield"
        return "buckling" if self.buckling_force is not None and self.buckling_force < self.yield_force else "yield"

    def to_dict(self) -> dict:
        out = {"member": self.member, "section": self.section, "length": self.length,
               "yield_force": self.yield_force, "buckling_force": self.buckling_force,
               "capacity": self.capacity, "governs": self.governs}
        if self.code != "euler":
            out.update(code=self.code, compression=self.compression, tension=self.tension,
                       figures=dict(self.figures))
        return out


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


def member_capacity(model, actuator, code: str = "euler",
                    gamma_m: tuple[float, float] = (1.0, 1.0)) -> MemberCapacity | None:
    """The capacity of the member ``actuator`` replaces (see the module docstring), or None.

    Parameters
    ----------
    model : FEModel
        A frame model that keeps its sections (``model.sections``).
    actuator : Actuator
        A resolved actuator (:mod:`cmsoc.actuators`).
    code : str
        ``euler`` | ``en1993`` | ``aisc360`` (``[search] capacity_code``).
    gamma_m : (float, float)
        γ_M0, γ_M1 (en1993).

    Returns
    -------
    MemberCapacity or None
        None where the actuator replaces no member, or the member's material has no yield stress.

    Raises
    ------
    InputError
        A code on a section without bending inertia (no radius of gyration), or en1993 on a section
        without ``buckling_curve``, naming the section.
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
    base = dict(member=line.label, section=line.section, length=length, yield_force=float(sigma_y * sec.area),
                buckling_force=euler_load(sec.E, min(bending), length, k) if bending else None)
    if code == "euler":
        return MemberCapacity(**base)
    if not bending:
        raise InputError(f"sections.{line.section}", f"capacity_code = {code!r} needs the radius of gyration "
                                                     "√(I/A), but the section has no bending inertia (a rod "
                                                     f"without I; member {line.label}): give Iz (and Iy), or "
                                                     'capacity_code = "euler"')
    I = min(bending)
    if code == "en1993":
        curve = getattr(sec, "buckling_curve", None)
        if curve is None:
            raise InputError(f"sections.{line.section}.buckling_curve",
                             f'capacity_code = "en1993" needs the section\'s buckling curve (member '
                             f'{line.label} is a candidate): give buckling_curve = "a0" | "a" | "b" | "c" | "d" '
                             "(EN 1993-1-1 Table 6.2; hot-finished CHS: a)")
        f = en1993(float(sec.area), I, sec.E, float(sigma_y), k * length, curve, tuple(gamma_m))
        f["curve"] = curve
    elif code == "aisc360":
        f = aisc360(float(sec.area), I, sec.E, float(sigma_y), k * length)
    else:
        raise InputError("search.capacity_code", f"unknown capacity code {code!r} (euler, en1993, aisc360)")
    return MemberCapacity(**base, code=code, compression_force=f["compression"], tension_force=f["tension"],
                          figures=f)


# -- the axial check of one actuator in a checked set --------------------------------------------
@dataclass(frozen=True)
class AxialCheck:
    """One actuator's peak compressive and tensile forces, each against its own limit: the member's
    resistance in that sense and the actuator type's rating (push and pull), the smaller governs."""

    actuator: str
    compression_peak: float            # N: max_t F_a(t), ≥ 0 (F_a > 0 pushes the ends apart)
    tension_peak: float                # N: max_t −F_a(t), ≥ 0
    member: MemberCapacity | None = None
    member_limit: bool = True          # the member's resistance is a limit (force_limit = "capacity")
    rating: float | None = None        # N: the actuator type's force (None: no type)
    actuator_type: str | None = None
    force_limit: float | None = None   # N: a numeric search.force_limit (both senses)
    code: str = "euler"

    def limit(self, sense: str) -> tuple[float | None, str | None]:
        """(the limit [N], what sets it: "buckling" | "yield" | "actuator" | "force_limit") in ``sense``
        ("compression" | "tension"): the least of the member's resistance in that sense (where it is a
        limit), the actuator's rating and the force limit; (None, None) where none applies."""
        options = []
        if self.member is not None and self.member_limit:
            options.append((getattr(self.member, sense), getattr(self.member, f"{sense}_governs")))
        if self.rating is not None:
            options.append((self.rating, "actuator"))
        if self.force_limit is not None:
            options.append((self.force_limit, "force_limit"))
        return min(options, key=lambda o: o[0]) if options else (None, None)

    def member_utilisation(self) -> float | None:
        """The larger of peak / member resistance over the two senses (reported even where not a limit)."""
        if self.member is None:
            return None
        return max(self.compression_peak / self.member.compression, self.tension_peak / self.member.tension)

    def utilisation_of(self, sense: str) -> float | None:
        lim, _ = self.limit(sense)
        peak = self.compression_peak if sense == "compression" else self.tension_peak
        return None if not lim else peak / lim

    @property
    def governing(self) -> str | None:
        """The sense with the larger utilisation (compression on a tie)."""
        uc, ut = self.utilisation_of("compression"), self.utilisation_of("tension")
        if uc is None and ut is None:
            return None
        return "compression" if (ut is None or (uc is not None and uc >= ut)) else "tension"

    @property
    def utilisation(self) -> float | None:
        g = self.governing
        return None if g is None else self.utilisation_of(g)

    @property
    def governs(self) -> str | None:
        g = self.governing
        return None if g is None else self.limit(g)[1]

    def to_dict(self) -> dict:
        def sense(name):
            lim, why = self.limit(name)
            peak = self.compression_peak if name == "compression" else self.tension_peak
            member = None if self.member is None else getattr(self.member, name)
            return {"peak": peak, "resistance": lim, "member_resistance": member, "rating": self.rating,
                    "utilisation": self.utilisation_of(name), "governs": why}
        out = {"code": self.code, "compression": sense("compression"), "tension": sense("tension"),
               "governs": self.governs, "governing_sense": self.governing, "utilisation": self.utilisation,
               "actuator_type": self.actuator_type}
        if self.member is not None:
            out.update(member=self.member.member, section=self.member.section, length=self.member.length)
            if self.member.code != "euler":
                out["figures"] = dict(self.member.figures)
        return out


def peak_signed(flow, C: np.ndarray, peaks_abs: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(max_t (C x)(t), max_t −(C x)(t)) per row of C over t ≥ 0, each ≥ 0.

    Sampled as :func:`cmsoc.control.peak_abs` does (steps of 0.1 / max|λ|, until the decay envelope
    Σ|a_k| e^{Re λ_k t} falls below both peaks found), then each refined by a bounded scalar search.
    Where ``peaks_abs`` (max_t |C x|, already computed) is given, the sense that attains it takes its
    value exactly, so the larger of the two is the control stage's own peak."""
    from scipy.optimize import minimize_scalar

    from .tolerances import PEAK_SEARCH_SAMPLES

    C = np.atleast_2d(np.asarray(C, float))
    n = C.shape[0]
    lam = flow.lam
    rate = max(np.abs(lam).max(), 1e-12)
    dt = 0.1 / rate
    alpha_min = max(-lam.real.max(), 1e-12)
    t_cap = min(50.0 / alpha_min, dt * PEAK_SEARCH_SAMPLES)
    lin = flow.linear(C)
    best = np.zeros((2, n))
    when = np.zeros((2, n))
    t0, chunk = 0.0, 8192
    while t0 <= t_cap:
        t = t0 + dt * np.arange(chunk)
        y = flow.states(t) @ C.T                                   # (chunk, rows)
        for s, v in enumerate((y, -y)):
            i = np.argmax(v, axis=0)
            val = v[i, np.arange(n)]
            better = val > best[s]
            best[s] = np.where(better, val, best[s])
            when[s] = np.where(better, t[i], when[s])
        t0 = t[-1] + dt
        if lin is not None:
            a, _ = lin
            envelope = (np.abs(a) * np.exp(lam.real * t0)).sum(axis=1)
            floor = 1e-12 * best.max(axis=0)
            if np.all(envelope <= np.maximum(best.min(axis=0), floor)):
                break
    for s, sign in enumerate((1.0, -1.0)):
        for j in range(n):
            if best[s, j] <= 0.0:
                continue
            lo, hi = max(when[s, j] - dt, 0.0), when[s, j] + dt
            f = lambda tt: -sign * float(flow.states([tt])[0] @ C[j])
            r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12 * max(hi, 1.0)})
            if -r.fun > best[s, j]:
                best[s, j] = -r.fun
    if peaks_abs is not None:
        pa = np.asarray(peaks_abs, float)
        top = np.argmax(best, axis=0)
        best[top, np.arange(n)] = pa
        best = np.minimum(best, pa[None, :])
    return best[0], best[1]
