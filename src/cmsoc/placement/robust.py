"""Robust placement: a set's κ and score in the worst of several models.

A placement optimal for the nominal finite-element model can be poor when the
real structure differs (top mass, member stiffness 15–25 % off).  With the
nominal model's participation B̂⁰ and scenarios B̂¹ … B̂^{K−1} — the same
candidates in the same order, the columns the nominal's modes (matched by MAC
before they get here) — a set S is rated by its worst case

    κ_wc(S) = max_m κ_m(S),        s_wc(S) = max_m s_m(S),

κ_m, s_m = |ln λ_m| + ln κ_m computed by :class:`~cmsoc.placement.scoring.Scorer`
on model m, and S is *degenerate* when it is degenerate in any model (its
worst case has no λ or κ).  :class:`RobustScorer` reports, per set, λ and κ of
the worst model for the chosen objective — the model of the largest κ
(``objective="kappa"``) or of the largest score (``"score"``; the two may
differ, since a model of smaller κ can have a λ farther from 1) — so the
scores it returns are one model's, consistent with each other, and the value
ranked is exactly max_m of the per-model values, bit for bit.

Branch and bound (:mod:`cmsoc.placement.bnb`) bounds the worst case model by
model: with val = −f (f = ln κ or s), val_wc(S) = min_m val_m(S), and if
U_m ≥ val_m(S) for every leaf S of a node then

    min_m U_m ≥ min_m val_m(S) = val_wc(S),

so the least of the per-model bounds (each model's two windows combining as
for one model) bounds the worst case — valid, if no tighter than the bound of
the concave worst-case relaxation.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import InputError
from ..structural import RTOL
from .objective import objective as as_objective
from .scoring import Scorer, Scores

__all__ = ["RobustScorer", "as_models"]


def as_models(P) -> list[np.ndarray]:
    """The participation matrices of ``P``: one (n_cand, n_m) array, or a sequence (or a stack) of
    them — the nominal first — checked to have one shape (InputError naming ``scenarios``)."""
    if isinstance(P, np.ndarray) and P.ndim != 3:
        return [np.asarray(P, float)]
    if isinstance(P, np.ndarray) or (isinstance(P, (list, tuple)) and len(P) and np.ndim(P[0]) == 2):
        models = [np.asarray(p, float) for p in P]
    else:
        return [np.asarray(P, float)]
    for m, p in enumerate(models):
        if p.shape != models[0].shape:
            raise InputError("scenarios", f"model {m} has participation of shape {p.shape}, "
                                          f"the nominal {models[0].shape}: the same candidates and modes are needed")
    return models


class RobustScorer:
    """Scores sets of ``n_a`` candidates in their worst case over several models.

    A drop-in for :class:`~cmsoc.placement.scoring.Scorer` where only ``__call__`` and the
    attributes ``b`` (the nominal's), ``n_cand``, ``n_m``, ``n_a``, ``n_c``, ``rtol`` and
    ``idle`` are used (not :meth:`Scorer.prefix_minors`).

    Parameters
    ----------
    models : sequence of (n_cand, n_m) arrays
        Modal participation of the candidates in each model, the nominal first; columns the
        nominal's modes.
    n_a : int
        Actuators per set.
    objective : {"kappa", "score"}
        Which worst case a set's λ and κ are taken from: the model of the largest κ, or of the
        largest score |ln λ| + ln κ.
    rtol : float
        Relative tolerance of the degeneracy test (as :class:`Scorer`).

    Attributes
    ----------
    scorers : list of Scorer
        One per model.
    idle : ndarray of bool
        Candidates idle in any model (every set holding one is degenerate).
    """

    def __init__(self, models: Sequence[np.ndarray], n_a: int, objective: str = "score", rtol: float = RTOL):
        try:
            self.obj = as_objective(objective)
        except ValueError:
            raise InputError("robust.objective", f"must be 'kappa' or 'score', got {objective!r}") from None
        models = as_models(list(models))
        self.scorers = [Scorer(p, n_a, rtol) for p in models]
        nominal = self.scorers[0]
        self.b, self.n_cand, self.n_m, self.n_a, self.n_c, self.rtol = (nominal.b, nominal.n_cand, nominal.n_m,
                                                                       n_a, nominal.n_c, rtol)
        self.objective = str(objective)
        self.idle = np.any([s.idle for s in self.scorers], axis=0)

    @property
    def n_models(self) -> int:
        return len(self.scorers)

    def per_model(self, sets: np.ndarray) -> list[Scores]:
        """The scores of ``sets`` in each model (nominal first)."""
        return [s(sets) for s in self.scorers]

    def __call__(self, sets: np.ndarray) -> Scores:
        rows = self.per_model(sets)
        deg = np.any([s.degenerate for s in rows], axis=0)
        v = np.stack([self.obj.per_model(s) for s in rows])
        worst = np.argmax(v, axis=0)                 # the first model among equal worst values
        pick = np.arange(len(worst))
        lam = np.stack([s.lam for s in rows])[worst, pick]
        kappa = np.stack([s.kappa for s in rows])[worst, pick]
        return Scores(rows[0].sets, np.where(deg, np.nan, lam), kappa, deg)
