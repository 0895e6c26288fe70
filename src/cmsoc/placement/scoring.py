"""λ and κ of many actuator sets at once.

For a set S of n_a candidates with modal participation rows b_c ∈ R^{n_m}
(column c of B̂), the structural stage needs only the minors of consecutive
rows ("windows") m_k(S) = det B̂_S[k : k+n_a], k = 0..n_c:

    κ = 1/|m_0|,   λ = |m_0| / |m_{n_c}|     (see :mod:`cmsoc.structural`)

and Ā is normalisable iff m_1..m_{n_c} ≠ 0.  A set is *degenerate* when any
window's relative minor |m_k| / Π_{c∈S} ‖b_c‖ is at most ``rtol`` — the same
test as :func:`cmsoc.structural.structural_stage`, so bulk and single-set
results agree.  n_a = 1, 2, 3 use closed forms (for n_a = 3 with 2×2 minors
of candidate pairs precomputed), larger n_a batched LAPACK determinants; all
are vectorised over the sets.

Scalar ranking score (documented in docs/search.md): s = |ln λ| + ln κ, small is
good; λ = 1 and small κ are the ideals of §3.2.2.  A change of force units adds
the same constant to every ln κ, so the order does not depend on units.
Fully actuated sets (n_m = n_a, λ undefined) count |ln λ| = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..structural import RTOL


@dataclass(frozen=True, eq=False)
class Scores:
    """Scores of a batch of sets (arrays of length n_sets)."""

    sets: np.ndarray          # (n_sets, n_a) candidate indices
    lam: np.ndarray           # λ (nan where undefined)
    kappa: np.ndarray         # κ (nan where undefined; may exist when λ does not, e.g. λ → ∞)
    degenerate: np.ndarray    # bool: λ or κ undefined — never ranked

    @property
    def score(self) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.abs(np.log(self.lam)) + np.log(self.kappa)
        return np.where(self.degenerate, np.inf, s)


class Scorer:
    """Scores sets of ``n_a`` candidates over ``n_m`` modes; ``b`` is (n_cand, n_m)."""

    def __init__(self, b: np.ndarray, n_a: int, rtol: float = RTOL):
        self.b = np.asarray(b, float)
        self.n_cand, self.n_m = self.b.shape
        self.n_a = n_a
        self.n_c = self.n_m - n_a
        self.rtol = rtol
        self.norm = np.linalg.norm(self.b, axis=1)
        # a candidate whose participation is negligible against the best candidate's sees none of
        # the modes (e.g. a pair of mirror nodes under antisymmetric modes): every set with it is
        # degenerate, as in structural_stage
        self.idle = self.norm <= rtol * (self.norm.max() if self.n_cand else 0.0)
        if n_a == 3:
            # P[k][x, y] = 2×2 minor of candidates x, y over modes k+1, k+2
            self.pairs = [np.outer(self.b[:, k + 1], self.b[:, k + 2]) - np.outer(self.b[:, k + 2], self.b[:, k + 1])
                          for k in range(self.n_c + 1)]

    def window_minors(self, sets: np.ndarray) -> np.ndarray:
        """(n_sets, n_c + 1): m_k = det B̂_S[k : k+n_a]."""
        b, n_a = self.b, self.n_a
        ks = range(self.n_c + 1)
        if n_a == 1:
            return b[sets[:, 0]]
        if n_a == 2:
            x, y = b[sets[:, 0]], b[sets[:, 1]]
            return np.stack([x[:, k] * y[:, k + 1] - y[:, k] * x[:, k + 1] for k in ks], axis=1)
        if n_a == 3:
            i, j, l = sets[:, 0], sets[:, 1], sets[:, 2]
            out = np.empty((len(sets), self.n_c + 1))
            for k in ks:
                P = self.pairs[k]
                out[:, k] = b[i, k] * P[j, l] - b[j, k] * P[i, l] + b[l, k] * P[i, j]
            return out
        cols = b[sets]                                     # (n_sets, n_a, n_m)
        return np.stack([np.linalg.det(np.swapaxes(cols[:, :, k:k + n_a], 1, 2)) for k in ks], axis=1)

    def __call__(self, sets: np.ndarray) -> Scores:
        sets = np.asarray(sets, dtype=np.int64).reshape(-1, self.n_a)
        if self.n_c < 0:
            nan = np.full(len(sets), np.nan)
            return Scores(sets, nan, nan, np.ones(len(sets), bool))
        m = self.window_minors(sets)
        scale = np.prod(self.norm[sets], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.abs(m) / scale[:, None]
        valid = (scale > 0) & ~_duplicates(sets) & ~np.any(self.idle[sets], axis=1)
        kappa_ok = valid & (rel[:, 0] > self.rtol)               # κ needs the leading minor only
        deg = ~(valid & np.all(rel > self.rtol, axis=1))         # λ (and Ā) need every window
        top, bottom = np.abs(m[:, 0]), np.abs(m[:, -1])
        with np.errstate(divide="ignore", invalid="ignore"):
            kappa = np.where(kappa_ok, 1.0 / top, np.nan)
            lam = np.where(deg, np.nan, top / bottom) if self.n_c > 0 else np.where(deg, np.nan, 1.0)
        return Scores(sets, lam, kappa, deg)


def _duplicates(sets: np.ndarray) -> np.ndarray:
    if sets.shape[1] < 2:
        return np.zeros(len(sets), bool)
    s = np.sort(sets, axis=1)
    return np.any(s[:, 1:] == s[:, :-1], axis=1)
