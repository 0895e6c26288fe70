"""Reference values printed in the thesis, in one place, for the tests and the studies.

What it holds
-------------
Every number of the reference thesis that a test or a study compares against:

* §3.2.2: the closed forms of λ and κ for one actuator on a simply supported
  beam (:func:`beam_rate_parameter`, :func:`beam_effort_parameter`);
* Chapter 4, the gantry crane: case A (4.18), (4.19), (4.21) and §4.2's peak
  force and swing; case B (4.23)–(4.26), (4.28), (4.30); case C (4.31), (4.32);
  case D (4.37) and §4.5;
* Chapter 5 and Appendix A, the plane frame: frequencies and mode shapes
  (Appendix A (2.1), (2.4)), the initial displacements (5.2), B̂, B̂⁻¹, Ā, B̄a of
  case 1 ((2.5), (2.6), (5.4), (5.5)), Table 5-1, Table 5-2, the case-1 roots
  (3.24) and modal gains (3.76);
* Appendix C: the sampled actuator force of Figure C-3, the residual frequency
  of Figures 5-11 / C-6 and the claim of C.6;
* Chapter 6, the mast: the frequencies of §6.1, the initial tip displacement
  after (6.1), Tables 6-1, 6-2 and 6-3, and the geometry of §6.1.

Each value is a :class:`Value`: the number as printed, where it is printed
(equation, table, figure or section), the number of significant digits
printed, the corrected number where the thesis is wrong (with the reason in
``note``) and the tolerance to which it can be checked.  ``expected`` is the
corrected number if there is one, else the printed one.  Tables are mappings
(read-only) from case names — as in ``configs/*.toml`` — to frozen rows.

Tolerance rule
--------------
A value printed with d significant digits is known to half a unit of its d-th
digit: ``tolerance = 0.5·10^(floor(log10|x|) − d + 1)`` (absolute; relative to
|x| it is ``rel_tolerance``).  Digits are counted from the printed text, so
trailing zeros count ("0.0630" has three); a corrected value is checked to the
same number of significant digits.  A value checks with a looser
tolerance only where its ``note`` says why (model-to-model agreement with
ANSYS, numbers read off a plot, a quantity very sensitive to a small
participation, a model that differs from the thesis' …); such a value carries
``rel_tol`` or ``abs_tol``.  Values printed as absent terms (a zero
coefficient) carry an explicit ``abs_tol``.

References
----------
.. [thesis] *Analysis and Simulation of Active Vibration Dampening Using
   Constrained Modal Space Optimal Control Approach.*  M.Sc. thesis (the
   degree as the file paths of its Appendix A name it, ``...\\MSc\\thesis\\``).
   The text available to this project (``shared/reference/thesis-cmsoc.txt``)
   starts at the title and the abstract: its title page is missing, so the
   author's name, the institution and the year of submission are not given
   in it and are not stated here.  The experiments it builds on are its
   refs. [1] (the active truss at the Free University of Brussels, Chapter 6)
   and [3] (the gantry crane control of Chapter 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

import numpy as np


# -- values ---------------------------------------------------------------------------
def _digits(text: str) -> int:
    """Significant digits of a printed number ("0.0630" → 3, "45.0e3" → 3, "393" → 3, "70" → 2)."""
    mant = text.strip().lstrip("+-").lower().split("e")[0]
    digits = mant.replace(".", "").lstrip("0")
    return max(len(digits), 1)


@dataclass(frozen=True)
class Value:
    """A printed number of the thesis, its source, its tolerance and its correction if any."""

    printed: float
    source: str
    digits: int | None = None          # significant digits printed (None: exact or absent term)
    corrected: float | None = None     # the right value where the printed one is wrong
    note: str = ""                     # why corrected, or why the tolerance is looser
    rel_tol: float | None = None       # looser tolerance, relative to |expected| (justified in note)
    abs_tol: float | None = None       # looser (or explicit) absolute tolerance

    @classmethod
    def of(cls, text: str, source: str, **kw) -> "Value":
        """From the printed text, so that the digits (trailing zeros too) are counted."""
        return cls(float(text), source, _digits(text), **kw)

    @property
    def expected(self) -> float:
        return self.printed if self.corrected is None else self.corrected

    def _half_unit(self, x: float) -> float:
        if self.digits is None or x == 0 or not math.isfinite(x):
            return 0.0
        return 0.5 * 10.0 ** (math.floor(math.log10(abs(x))) - self.digits + 1)

    @property
    def print_tolerance(self) -> float:
        """Half a unit of the last printed digit of the printed value."""
        return self._half_unit(self.printed)

    @property
    def tolerance(self) -> float:
        """Absolute tolerance about :attr:`expected`: ``abs_tol``, else ``rel_tol``·|expected|, else half a
        unit of the d-th significant digit of the expected value (d = the digits printed)."""
        if self.abs_tol is not None:
            return self.abs_tol
        if self.rel_tol is not None:
            return self.rel_tol * abs(self.expected)
        return self._half_unit(self.expected)

    @property
    def rel_tolerance(self) -> float:
        return self.tolerance / abs(self.expected) if self.expected else math.inf

    def agrees(self, x) -> bool:
        """|x − expected| ≤ tolerance (up to rounding of the tolerance itself)."""
        if x is None:
            return False
        x = float(x)
        if not math.isfinite(self.expected):
            return x == self.expected
        return abs(x - self.expected) <= self.tolerance * (1 + 1e-12) + 1e-300

    def check(self, x, what: str = "") -> None:
        """Assert :meth:`agrees` with a readable message (for tests)."""
        assert self.agrees(x), (f"{what or self.source}: got {x!r}, expected {self.expected!r} ± {self.tolerance:.3g}"
                                f" ({self.source}{'; ' + self.note if self.note else ''})")

    def comparison_note(self, extra: str = "") -> str:
        """A note for a study's side-by-side table: source, correction, reason."""
        parts = [self.source]
        if self.corrected is not None:
            c = self.corrected
            parts.append("corrected to " + (("−" if c < 0 else "") + "∞" if math.isinf(c) else f"{c:.6g}"))
        if self.note:
            parts.append(self.note)
        if extra:
            parts.append(extra)
        return "; ".join(parts)


V = Value.of


def _freeze(d: dict) -> Mapping:
    return MappingProxyType(d)


def _row(texts: str, source: str, **kw) -> tuple[Value, ...]:
    return tuple(V(t, source, **kw) for t in texts.split())


# -- §3.2.2: the simply supported beam ------------------------------------------------
BEAM_SOURCE = "§3.2.2 (with B̂ = [sin(πx/L) sin(πy/L); sin(2πx/L) sin(2πy/L)], Figure 3-3)"


def beam_rate_parameter(x_over_L):
    """§3.2.2: λ = 1/(2 cos(πx/L)) (as |det Ā_r|, so the absolute value)."""
    return 1.0 / np.abs(2.0 * np.cos(np.pi * np.asarray(x_over_L, float)))


def beam_effort_parameter(x_over_L):
    """§3.2.2: κ = 1/sin(πx/L), for the unnormalised shapes sin(iπx/L)."""
    return 1.0 / np.sin(np.pi * np.asarray(x_over_L, float))


BEAM_LAMBDA_ONE_AT = (1 / 3, 2 / 3)      # §3.2.2: λ = 1 at the third points; the best positions


# -- Chapter 4: the gantry crane ------------------------------------------------------
@dataclass(frozen=True)
class Poles:
    """α_i, β_i of a case in mode order (printed labels; see each value's note)."""

    alpha: tuple[Value, ...]
    beta: tuple[Value, ...]


GANTRY_ETA1_0 = Value(-5 * math.sqrt(2), "(4.11): η1(0) = a√(M+m) for a = −5 m, M = m = 1 kg", None)

# Case A, (4.17) basis: 1, t, t², t³, sin(ω2 t), cos(ω2 t), t sin(ω2 t), t cos(ω2 t).
_A_NOTE = "checked to 2 significant digits (the acceptance criterion); all but one agree to 3"
_ZERO = "absent from the printed expression"


def _coefs(texts: str, source: str, zero_tol: float) -> tuple[Value, ...]:
    out = []
    for t in texts.split():
        if float(t) == 0:
            out.append(Value(0.0, source, None, note=_ZERO, abs_tol=zero_tol))
        else:
            v = V(t, source)
            half2 = 0.5 * 10.0 ** (math.floor(math.log10(abs(v.printed))) - 1)
            out.append(Value(v.printed, source, v.digits, note=_A_NOTE, abs_tol=half2))
    return tuple(out)


GANTRY_A_BASIS = ("1", "t", "t^2", "t^3", "sin(4.427t)", "cos(4.427t)", "t·sin(4.427t)", "t·cos(4.427t)")
GANTRY_A = _freeze({
    "eta1": _coefs("-7.09 -0.104 1.41 -0.235 0.0235 0.0151 0 0", "(4.18)", 1e-9),
    "eta2_x100": _coefs("14.4 -7.19 0 0 0.451 -14.4 -3.33 5.20", "(4.19) (printed as 100 η2)", 1e-7),
    "u1": _coefs("2.82 -1.41 0 0 -0.460 -0.295 0 0", "(4.21)", 1e-9),
})
GANTRY_A_PEAK_FORCE = Value(3.6, "§4.2 “approximately 3.6N”", 2)              # N, t_f = 4 s
GANTRY_A_SWING = Value(0.28, "§4.2 “approximately 0.28rad (16°)”", 2)         # rad
GANTRY_A_SIX_SECONDS_FORCE = Value(
    1.6, "§4.2, t_f = 6 s: “approximately 1.6N”", 2, rel_tol=0.15,
    note="the t_f⁻² scaling of the 4 s value (3.6·(4/6)² = 1.6), not a solution: the exact maneuver needs 1.82 N "
         "(local exponent −1.7 between 4 and 6 s), so ±15 %")
GANTRY_A_SIX_SECONDS_SWING_DEG = Value(
    7.0, "§4.2, t_f = 6 s: “a maximum swing of about 7°”", 1, rel_tol=0.2,
    note="16°·(4/6)² = 7.1°, the same scaling; the exact maneuver swings 8.3°, so ±20 %")
GANTRY_A_SWEEP_SLOPE = Value(-2.0, "§4.2: peak force “by approximately t_f⁻²”", None, abs_tol=0.1,
                             note="“approximately”: ±0.1 in the log–log slope")

# Case B
GANTRY_B = Poles(alpha=_row("0.853 0.513", "(4.23)"), beta=_row("0.856 4.46", "(4.23)"))
GANTRY_B_GAINS = _row("3.00 0.732 3.66 -0.924", "(4.30): G_d11, G_d12, G_v11, G_v12")
GANTRY_B_REF3_GAINS = _row("3.00 0.710 3.69 -0.870", "(4.28): the gains of ref. [3]",
                           note="[3]'s gains; the weights of §4.3 reproduce them only approximately (see (4.30))")
GANTRY_B_PEAK_FORCE = Value(15.0, "§4.4 “case B (15N)”", 2)
# (4.24)–(4.26): per row, for k = 1, 2, the coefficients (sin(β_k t), cos(β_k t)) of e^{−α_k t}
_SIGN = ("(4.24) prints −0.564/100; the initial condition η1(0) = a√(M+m) = −7.071 (4.11) needs +0.564/100 "
         "(−7.077 + 0.00564 = −7.071): a sign misprint")
GANTRY_B_SOLUTION = _freeze({
    "eta1": ((V("-7.70", "(4.24)"), V("-7.08", "(4.24)")),
             (V("12.6e-2", "(4.24) (printed 12.6/100)"),
              V("-0.564e-2", "(4.24) (printed −0.564/100)", corrected=+0.564e-2, note=_SIGN))),
    "eta2": ((V("-0.565", "(4.25)"), V("0.534", "(4.25)")), (V("0.149", "(4.25)"), V("-0.534", "(4.25)"))),
    "u1": ((V("-10.3", "(4.26)"), V("11.3", "(4.26)")), (V("-2.44", "(4.26)"), V("-0.686", "(4.26)"))),
})

# Case C
_C_NOTE = ("(4.31) is inconsistent with (4.32): the printed gains (4.32), which the weights of §4.4 reproduce, "
           "substituted into (3.23) give these closed-loop poles (to ±0.02, from the gains' 3 digits)")
GANTRY_C_GAINS = _row("3.46 9.10 5.43 1.79", "(4.32): G_d11, G_d12, G_v11, G_v12")
GANTRY_C = Poles(
    alpha=(V("1.63", "(4.31) α1", corrected=1.18, note=_C_NOTE, abs_tol=0.02),
           V("1.31", "(4.31) α2", corrected=2.43, note=_C_NOTE, abs_tol=0.02)),
    beta=(V("0.661", "(4.31) β1", corrected=0.641, note=_C_NOTE, abs_tol=0.02),
          V("1.65", "(4.31) β2", corrected=3.61, note=_C_NOTE, abs_tol=0.02)))
GANTRY_C_PEAK_FORCE = V("17.3", "§4.4")
GANTRY_C_T_EF = Value(3.5, "§4.4 “t_f^3% = 3.5s”", 2,
                      note="read off the trolley trajectory (x within 3 % of its peak): 3.51 s here; the slowest "
                           "pole's 3.5/α_min is 2.98 s — the thesis uses the trajectory")

# Case D: (4.37) labels the pendulum's roots α1, β1 and the trolley's α2, β2.  Mode order here.
_D_NOTE = ("(4.37) numbers the roots the other way round: E_1 = r⁴ − 4r² + 6 (the rigid trolley mode, (4.35)) "
           "has the roots 1.49 ± 0.474i and E_2 (the pendulum, (4.36)) 3.62 ± 2.78i")
GANTRY_D = Poles(
    alpha=(V("3.62", "(4.37) α1", corrected=1.49, note=_D_NOTE), V("1.49", "(4.37) α2", corrected=3.62, note=_D_NOTE)),
    beta=(V("2.78", "(4.37) β1", corrected=0.474, note=_D_NOTE), V("0.474", "(4.37) β2", corrected=2.78, note=_D_NOTE)))
_D_SWAP = ("follows exactly from (4.37)'s swapped pole labels: giving the trolley mode η1 the poles 3.62 ± 2.78i, "
           "F_a(0) = 20.83 × 7.071/√2 = 104.16 N and x reaches 3 % at 0.781 s")
GANTRY_D_T_EF = Value(0.78, "§4.5 “t_f^3% = 0.78s”", 2, corrected=3.1,
                      note=f"{_D_SWAP}; on the thesis' own convention (the trolley trajectory, as §4.4) the correct "
                           "poles give ≈ 3.1 s (3.5/α_min = 2.35 s)")
GANTRY_D_PEAK_FORCE = Value(104.0, "§4.5 “a peak force of 104N”", 3, corrected=12.2,
                            note=f"{_D_SWAP}; with the correct labels the same x(0) as cases B and C gives 12.2 N "
                                 "on each actuator (identical forces, as stated)")
GANTRY_D_SWAPPED_PEAK = Value(104.0, "§4.5 “a peak force of 104N” (with the swapped labels)", 3, note=_D_SWAP)
GANTRY_D_SWAPPED_T_EF = Value(0.78, "§4.5 “t_f^3% = 0.78s” (with the swapped labels)", 2, note=_D_SWAP)


# -- Chapter 5 and Appendix A: the plane frame ----------------------------------------
_ANSYS = "model against the ANSYS model: within 0.05 % (not print precision)"
FRAME_OMEGA = tuple(V(t, "Appendix A (2.1), ANSYS [rad/s]", rel_tol=5e-4, note=_ANSYS)
                    for t in ("27.565", "112.306", "219.968"))
FRAME_F4_HZ = V("73.4", "§5.3: mode 4 at 73.4 Hz (≈ 461 rad/s)")

# Appendix A (2.4): mass-normalised ux components of modes 1-3, imported from ANSYS as float[4]
_F4 = ("float[4] shapes from ANSYS: checked to 3 significant digits (the agreement of two FE models), "
       "and in Appendix A's signs")


def _shape(texts: str) -> tuple[Value, ...]:
    out = []
    for t in texts.split():
        v = V(t, "Appendix A (2.4)")
        out.append(Value(v.printed, v.source, v.digits, note=_F4,
                         abs_tol=0.5 * 10.0 ** (math.floor(math.log10(abs(v.printed))) - 2)))
    return tuple(out)


FRAME_MODE_SHAPES_UX = _freeze({
    "2.ux": _shape("0.256029993 0.937929988 0.938799977"),
    "7.ux": _shape("0.592750013 0.664830029 -1.02020001"),
    "27.ux": _shape("0.780439973 -0.430579990 0.253479987"),
})

FRAME_ETA0 = (0.05, 0.005, 0.0045, 0.004)           # (5.1a): η(0) of the frame cases
FRAME_INITIAL_MM = _freeze({
    dof: V(t, "(5.2) [mm]", rel_tol=1e-3,
           note="four digits printed, but model against ANSYS model: d_y^24 is dominated by mode 4, whose frequency "
                "and shape agree with ANSYS' to about 0.05 % (ours −5.738 mm), so 0.1 %")
    for dof, t in (("27.ux", "38.01"), ("7.ux", "28.38"), ("24.uy", "-5.740"))})

# Case 1 in detail (Appendix A).  MAPLE prints 10 digits of float[4] shapes: 1e-3 relative.
_MAPLE = "10 digits printed from single-precision (float[4]) shapes: 1e-3 relative"
FRAME_CASE1_B_HAT = tuple(V(t, "Appendix A (2.5), column F1", rel_tol=1e-3, note=_MAPLE)
                          for t in ("-0.1317912124", "0.7714011153", "-0.8977846283"))
_INV = ("the 3 digits (5.3) shows of MAPLE's 10-digit (2.6), computed from float[4] shapes; entries that are "
        "differences of nearly equal products only to 5e-4: tolerance 2e-3·|x| + 5e-4")
FRAME_CASE1_B_HAT_INV = tuple(
    tuple(Value(float(t), "Appendix A (2.6) / (5.3): B̂⁻¹ with F2, F3 as dummies", _digits(t), note=_INV,
                abs_tol=2e-3 * abs(float(t)) + 5e-4)
          for t in row.split())
    for row in ("-1.340734809 0.6895179818 -0.3245856352",
                "-1.871339370 0.1264563160 0.3833599025",
                "-2.096995486 -0.6687747870 -0.2667989978"))
FRAME_CASE1_A_BAR = _freeze({(0, 1): V("0.171", "(5.4)"), (1, 2): V("0.859", "(5.4)")})
FRAME_CASE1_B_A_BAR = V("-7.59", "(5.5)")
# B̂ of case 1 with the dummies, column 3 = F3: λ of case 3 (F3 alone) is |b̂_1|/|b̂_3| of it
FRAME_B_HAT_F3 = (-0.1807661798, -0.6637973877, -0.6634327037)        # Appendix A (2.5), third column

_CASE3_LAM = ("with one actuator λ = |b̂_1|/|b̂_3|; the thesis' own B̂ (Appendix A (2.5), third column, F3 as a "
              "dummy) gives 0.1807662/0.6634327 = 0.27247, which rounds to 0.272: the printed 0.273 is off by one in "
              "the last digit.  Checked to ±1e-4, the agreement of our mode shapes with ANSYS'")


@dataclass(frozen=True)
class StructuralRow:
    """λ (None: fully actuated) and κ of a case."""

    lam: Value | None
    kappa: Value


TABLE_5_1 = _freeze({
    "case1": StructuralRow(V("0.147", "Table 5-1"), V("7.59", "Table 5-1")),
    "case2": StructuralRow(V("0.171", "Table 5-1"), V("4.21", "Table 5-1")),
    "case3": StructuralRow(V("0.273", "Table 5-1", corrected=0.1807661798 / 0.6634327037, abs_tol=1e-4,
                             note=_CASE3_LAM),
                           V("5.53", "Table 5-1")),
    "case4": StructuralRow(V("393", "Table 5-1", rel_tol=0.03,
                             note="very sensitive to mode 4, which F2 barely sees: within 3 %"),
                           V("4.21", "Table 5-1")),
    "case5": StructuralRow(V("0.163", "Table 5-1", note="actuator F4 is shown only in the missing Figure 5-2"),
                           V("5.50", "Table 5-1", note="actuator F4 is shown only in the missing Figure 5-2")),
    "case6": StructuralRow(V("0.347", "Table 5-1"),
                           V("74.5e6", "Table 5-1 (printed 74,500,000)", corrected=math.inf,
                             note="F5 (2–18) mirrors F2 (7–13); modes 1–3 are antisymmetric, so the two columns of B̂ "
                                  "are exactly opposite: dependent actuators, κ = ∞.  The printed value is "
                                  "single-precision noise in the thesis' mode shapes")),
    "case7": StructuralRow(V("0.242", "Table 5-1"), V("5.20", "Table 5-1")),
})


@dataclass(frozen=True)
class ControlRow:
    """α_i, β_i (mode order), t_ef and the peak forces of the case's actuators."""

    alpha: tuple[Value, ...]
    beta: tuple[Value, ...]
    t_ef: Value
    peak_forces: tuple[Value, ...]


_T52 = "Table 5-2"
_CASE3_ALPHA = ("the printed α2 = 46.1, α3 = 45.6 are transposed: paired with β = 114, 217 the roots are "
                "−45.6 ± 114i and −46.1 ± 217i (both routes)")
_CASE4 = ("the poorly controlled fourth mode, as sensitive as λ (Table 5-1, 393 vs our 384): within 3 %")
TABLE_5_2 = _freeze({
    "case1": ControlRow(_row("7.31 50.4 62.2", _T52), _row("27.7 117 214", _T52), V("0.479", _T52),
                        (V("131", _T52 + " F1 [N]"),)),
    "case2": ControlRow(_row("12.9 9.26 88.7", _T52), _row("27.5 113 219", _T52), V("0.378", _T52),
                        (V("121", _T52 + " F2 [N]"),)),
    "case3": ControlRow((V("10.7", _T52),
                         V("46.1", _T52 + " α2", corrected=45.6, note=_CASE3_ALPHA),
                         V("45.6", _T52 + " α3", corrected=46.1, note=_CASE3_ALPHA)),
                        _row("27.7 114 217", _T52), V("0.326", _T52), (V("131", _T52 + " F3 [N]"),)),
    "case4": ControlRow(_row("12.9 9.26 88.7", _T52) + (V("0.0366", _T52, rel_tol=0.03, note=_CASE4),),
                        _row("27.5 113 219 461", _T52),
                        V("95.6", _T52, rel_tol=0.03, note="3.5/α4: as sensitive as α4 (ours 93.5 s)"),
                        (V("330", _T52 + " F2 [N]", rel_tol=0.03, note="set by mode 4's weak control (ours 339 N)"),)),
    "case5": ControlRow(_row("12.4 7.48 79.0 87.8", _T52), _row("27.5 113 222 458", _T52), V("0.468", _T52),
                        (V("240", _T52 + " F4 [N]"),)),
    "case6": ControlRow(_row("18.2 26.1 133", _T52), _row("27.1 115 214", _T52), V("0.193", _T52),
                        (V("2e9", _T52 + " F2 [N], printed 2(10^9)"), V("2e9", _T52 + " F5 [N], printed 2(10^9)"))),
    "case7": ControlRow(_row("16.8 45.3 115", _T52), _row("27.3 116 213", _T52), V("0.209", _T52),
                        (V("70", _T52 + " F2 [N]", rel_tol=0.03,
                           note="printed to 2 digits; ours 70.9 N, located by a refined search: within 3 %"),
                         V("76", _T52 + " F3 [N]"))),
})
FRAME_CASES_NOT_REPRODUCED = _freeze({
    "case5": "actuator F4 sits where the missing Figure 5-2 shows",
    "case6": "F2 and F5 are dependent on modes 1-3 (κ = ∞): no solution",
})

# Appendix A, case 1: the roots (3.24) and the modal gains (3.76)
_MAPLE_ROOTS = ("the thesis used ANSYS frequencies to 5–6 digits and float[4] mode shapes: agreement to about 1e-4, "
                "not to the 10 digits MAPLE prints")
FRAME_CASE1_ROOTS = Poles(
    alpha=tuple(V(t, "Appendix A (3.24)", rel_tol=2e-4, note=_MAPLE_ROOTS)
                for t in ("7.307830489", "50.43651831", "62.20241237")),
    beta=tuple(V(t, "Appendix A (3.24)", rel_tol=2e-4, note=_MAPLE_ROOTS)
               for t in ("27.68201977", "116.6371111", "213.7142012")))
FRAME_CASE1_GD = tuple(V(t, "Appendix A (3.76)", rel_tol=1e-3, note=_MAPLE_ROOTS)
                       for t in ("423.8937990", "1348.218826", "-21842.42558"))
FRAME_CASE1_GV = tuple(V(t, "Appendix A (3.76)", rel_tol=1e-3, note=_MAPLE_ROOTS)
                       for t in ("-151.1040783", "151.4094039", "-114.9295123"))


# -- Appendix C: verification -----------------------------------------------------------
APPC_ETA0 = (0.005, 0.002)               # Appendix C's initial state of the verification (F2, two modes)
_C3 = "10 digits printed from single-precision shapes: 1e-4 relative"
APPC_FORCE_SAMPLES = (
    V("8.888535801", "Figure C-3, F_act(0) [N]", corrected=-8.888535801, rel_tol=1e-4,
      note="the printed +8.888535801 has lost its sign: the rest of the column (−8.5146, −8.1413, …) and the ANSYS "
           "input (f,7,fx,…+6.28514394 = F/√2 with F < 0 pulling node 7 towards 13) need −8.8885"),
) + tuple(V(t, f"Figure C-3, F_act({k + 1}e-4 s) [N]", rel_tol=1e-4, note=_C3)
          for k, t in enumerate("-8.514607567 -8.141345091 -7.768800113 -7.397024102 -7.026068243 "
                                "-6.655983439 -6.286820299".split()))
APPC_FORCE_DT = 1e-4                     # s, the sample interval of Figure C-3
APPC_RESIDUAL_HZ = V("35.0", "§5.4 / Figure 5-11, C.5: the residual vibration (mode 3) [Hz]")
APPC_FOUR_MODES_VS_FULL = Value(
    1e-6, "C.6 / Figure C-7: four-mode superposition and the full ANSYS model agree within 1e-6 m at d_x^7", 1,
    note="not so in our model: modes ≥ 5 respond quasi-statically to the concentrated actuator forces; four modes "
         "alone differ from the all-mode solution by 1.8e-5 m, four modes plus the static (mode-acceleration) "
         "correction of the truncated modes agree with it to a few µm")


# -- Chapter 6: the mast ------------------------------------------------------------------
_BRACING = "issue 7: the thesis does not give the bracing, so ours differs"
MAST_OMEGA = (V("55.2", "§6.1 ω1 (xz bending) [rad/s]", rel_tol=0.03, note=_BRACING + ": bending within 3 %"),
              V("66.7", "§6.1 ω2 (yz bending) [rad/s]", rel_tol=0.03, note=_BRACING + ": bending within 3 %"),
              V("426", "§6.1 ω3 (torsion) [rad/s]", rel_tol=0.10, note=_BRACING + ": torsion within 10 %"))
MAST_ETA0 = (0.004, 0.004, 0.001)        # (6.1a)
_TIP = "our mode shapes at p are those of a different bracing: within 10 % (ours 2.20 mm, 2.47 mm, 0.517°)"
MAST_TIP_INITIAL = _freeze({
    "ux_mm": V("2.28", "§6.1 after (6.1): p deflected in x [mm]", rel_tol=0.10, note=_TIP),
    "uy_mm": V("2.58", "§6.1 after (6.1): p deflected in y [mm]", rel_tol=0.10, note=_TIP),
    "rz_deg": V("0.548", "§6.1 after (6.1): p rotated about z [deg]", rel_tol=0.10, note=_TIP),
})
# §6.1 geometry [m]
MAST_LENGTH = V("1.820", "§6.1: “extends into the z-direction 1820mm” [m]")
MAST_BAY = V("0.140", "§6.1: twelve 140mm bays [m]")
MAST_BAYS = 12
MAST_TRIANGLE_BASE = V("0.140", "§6.1: isosceles triangle, base 140mm [m]")
MAST_TRIANGLE_HEIGHT = V("0.100", "§6.1: isosceles triangle, height 100mm [m]")
MAST_PLATE_DIAMETER = V("0.162", "§6.1: 162mm diameter steel plate [m]")
MAST_PLATE_THICKNESS = V("0.015", "§6.1: 15mm thick plate [m]")
MAST_MEMBER_DIAMETER = V("0.004", "§6.1: 4mm diameter steel members [m]")
MAST_E = V("200e9", "§6.1: E = 200GPa [Pa]")
MAST_RHO = V("7800", "§6.1: ρ = 7800kg/m³")

_T61 = "Table 6-1"
TABLE_6_1 = _freeze({
    "case1": StructuralRow(None, V("45.0e3", _T61 + " (printed 45.0(10^3))")),
    "case2": StructuralRow(None, V("783e3", _T61 + " (printed 783(10^3))",
                                   note="the thesis' own Table 6-3 forces (≈ 12× case 1's per actuator) imply ≈ 6e6: "
                                        "probably a misprint of 7.83(10⁶), not corrected here")),
    "case3": StructuralRow(V("0.436", _T61), V("457", _T61)),
    "case4": StructuralRow(V("11.7", _T61, note="B barely sees mode 2: λ large"), V("220", _T61)),
    "case5": StructuralRow(V("0.527", _T61), V("386", _T61)),
    "case6": StructuralRow(V("0.713", _T61), V("45.4e3", _T61 + " (printed 45.4(10^3))",
                                               note="must equal case 1's κ (same actuators, κ depends on the first "
                                                    "n_a modes only): the thesis prints 45.4e3 and 45.0e3")),
    "case7": StructuralRow(V("0.637", _T61), V("457", _T61)),
})
# Table 6-2: % of modal strain energy in members A-E, modes 1-3
TABLE_6_2 = _freeze({m: _row(t, "Table 6-2 [%]") for m, t in (
    ("A", "2.83 10.2 0.125"), ("B", "12.2 0.0630 0.351"), ("C", "3.95 9.75 0.0710"),
    ("D", "0.0260 0.0120 1.02"), ("E", "0.00200 0.102 3.30"))})
_T63 = "Table 6-3"
# Table 6-3, as printed: case: α (per mode) | β | t_ef [s] | peak forces [kN] | of the actuators
_T63_ROWS = ("case1: 12.3 14.8 | 55.2 66.7 | 0.285 | 1.45 1.25 | F_A, F_B;  case2: 12.3 14.8 | 55.2 66.7 | 0.285 | "
             "17.0 14.5 | F_D, F_E;  case3: 3.79 13.2 | 56.0 66.0 | 0.925 | 1.15 | F_A;  case4: 12.2 0.717 | 55.2 66.7 | "
             "4.88 | 1.00 | F_B;  case5: 4.51 12.6 | 56.2 65.7 | 0.775 | 1.58 | F_C;  case6: 12.1 14.5 25.0 | "
             "55.2 66.7 426 | 0.290 | 2.40 2.80 | F_A, F_B;  case7: 3.78 13.1 8.98 | 56.0 66.0 426 | 0.926 | 2.40 | F_A")


def _table_6_3(rows: str) -> dict:
    out = {}
    for item in rows.split(";"):
        case, _, body = item.strip().partition(": ")
        alpha, beta, t_ef, forces, who = (f.strip() for f in body.split("|"))
        out[case] = ControlRow(_row(alpha, _T63), _row(beta, _T63), V(t_ef, _T63),
                               _row(forces, f"{_T63} {who} [kN]"))
    return out


TABLE_6_3 = _freeze(_table_6_3(_T63_ROWS))
