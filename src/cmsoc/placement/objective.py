"""The objectives of the placement search as values: what a set's value is, how a best value and a
bound compare, what "within ε" means, and the words for them — decided here, once.

Both objectives are minimised (notation of :mod:`cmsoc.placement.scoring`):

* ``kappa`` — the effort parameter κ = 1/|m_0| (thesis §3.2), a volume's reciprocal: values
  compare by ratio.  The gap of a best κ to a bound κ_lb is κ/κ_lb − 1 (relative), ln(κ/κ_lb) =
  ln(1 + gap) nats; a set is within ε of the optimum when κ ≤ (1 + ε)κ*.  The search's internal
  value is ln κ, the tree's "val" −ln κ = ln |m_0| (:mod:`cmsoc.engine.volume`).
* ``score`` — |ln λ| + ln κ, a sum of logarithms: values compare by difference (already nats);
  within ε means score ≤ score* + ε.  Internal value and reported value coincide.  With one
  window (n_a = n_m, λ ≡ 1) the score is ln κ.

The string names stay the TOML keys and JSON values (``[search] objective``); code asks
:func:`objective` for the value object and never compares the names.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["KAPPA", "OBJECTIVES", "SCORE", "Objective", "objective"]


@dataclass(frozen=True)
class Objective:
    """One objective of the search (module docstring).

    ``name``: the key (``kappa``, ``score``); ``symbol``: how values are named (κ, score);
    ``title``: the objective written out; ``ratio``: values compare by ratio (κ) rather than by
    difference (score).
    """

    name: str
    symbol: str
    title: str
    ratio: bool

    def __str__(self) -> str:
        return self.name

    # -- values ---------------------------------------------------------------------------------------
    def values(self, s) -> np.ndarray:
        """The reported value of scored sets (a :class:`~cmsoc.placement.scoring.Scores`): κ, ∞ where
        degenerate or not finite; or the score, ∞ where not finite."""
        if self.ratio:
            return np.where(s.degenerate | ~np.isfinite(s.kappa), np.inf, s.kappa)
        return np.where(np.isfinite(s.score), s.score, np.inf)

    def per_model(self, s) -> np.ndarray:
        """The value of scored sets in one model, for the worst case over models: κ (∞ where not
        finite; a set degenerate in λ keeps its κ), or the score."""
        return np.where(np.isfinite(s.kappa), s.kappa, np.inf) if self.ratio else s.score

    def of(self, row) -> float:
        """The value of one row (anything with ``kappa`` and ``score``, e.g. a SetRow)."""
        return row.kappa if self.ratio else row.score

    def internal(self, s) -> np.ndarray:
        """The search's internal value of scored sets: ln κ (∞ where unusable), or the score."""
        if not self.ratio:
            return s.score
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.log(s.kappa)
        return np.where(s.degenerate | ~np.isfinite(f), np.inf, f)

    def reported(self, f: float) -> float:
        """The reported value of an internal value ``f``: κ = e^f (∞ / 0 at the ends), or f."""
        if not self.ratio:
            return f
        return float(np.exp(f)) if np.isfinite(f) else (np.inf if f > 0 else 0.0)

    def best_rows(self, tally):
        """The tally's rows ranked by this objective: its best-κ list, or its top list (by score)."""
        return tally.best_kappa if self.ratio else tally.top

    def volume(self, value: float) -> float:
        """The window volume |m_0| a value stands for when one window decides it: 1/κ, or e^(−score)
        (the score with one window is ln κ)."""
        return 1.0 / value if self.ratio else float(np.exp(-value))

    def windows(self, n_m: int, n_a: int) -> int:
        """The window minors that bound this objective (:mod:`cmsoc.engine.volume`): κ the top window
        only; the score both, the top and the bottom, unless n_m = n_a (one window, score = ln κ)."""
        return 1 if self.ratio or n_m == n_a else 2

    @property
    def has_relaxation_bound(self) -> bool:
        """The log-det relaxation (:mod:`cmsoc.engine.relaxation`) bounds this objective (κ only)."""
        return self.ratio

    # -- comparing a best value and a bound -----------------------------------------------------------
    def gap(self, best: float, bound: float) -> float:
        """κ/κ_lb − 1, or score − score_lb; ∞ when either is unusable."""
        if self.ratio:
            return best / bound - 1.0 if np.isfinite(best) and bound > 0 else np.inf
        return best - bound if np.isfinite(best) else np.inf

    def gap_nats(self, gap: float) -> float:
        """The gap in nats: ln(1 + gap) for κ, the gap itself for the score."""
        if not self.ratio:
            return float(gap)
        return float(np.log1p(gap)) if np.isfinite(gap) else float("inf")

    def band(self, best: float, within: float) -> float:
        """The largest value within ``within`` of ``best``: (1 + ε)·best, or best + ε."""
        return best * (1.0 + within) if self.ratio else best + within

    def cost(self, value: float, reference: float) -> float:
        """What ``value`` costs against ``reference``: the relative excess (κ) or the difference."""
        return value / reference - 1.0 if self.ratio else value - reference

    # -- words ----------------------------------------------------------------------------------------
    def band_words(self, within: float) -> str:
        return f"κ ≤ (1 + {within:g})·κ*" if self.ratio else f"score ≤ score* + {within:g}"

    def unit(self, n_a: int) -> str:
        """The unit of values (κ's depends on n_a, :func:`cmsoc.units.kappa_unit`), '' for the score."""
        from ..units import kappa_unit

        return kappa_unit(n_a) if self.ratio else ""

    def gap_short(self, gap: float | None, nats: float | None = None) -> str:
        """'gap 1.2% in κ (0.0119 nats)' or 'gap 0.3 in the score' ('gap unbounded' without one)."""
        if gap is None or not np.isfinite(gap):
            return "gap unbounded"
        if self.ratio:
            return f"gap {gap:.2%} in κ ({self.gap_nats(gap) if nats is None else nats:.3g} nats)"
        return f"gap {gap:.3g} in the score"

    def progress_gap(self, best: float, bound: float) -> str:
        """The running gap of a progress line: ', gap 1.23%' or ', gap 0.0123'."""
        if self.ratio and bound > 0:
            return f", gap {best / bound - 1:.2%}"
        return f", gap {best - bound:.3g}"


KAPPA = Objective("kappa", "κ", "κ", True)
SCORE = Objective("score", "score", "score |ln λ| + ln κ", False)
OBJECTIVES = {o.name: o for o in (KAPPA, SCORE)}


def objective(name) -> Objective:
    """The objective of a name (``kappa``, ``score``) or an Objective itself (ValueError otherwise)."""
    if isinstance(name, Objective):
        return name
    try:
        return OBJECTIVES[name]
    except (KeyError, TypeError):
        raise ValueError(f"objective must be 'kappa' or 'score', got {name!r}") from None
