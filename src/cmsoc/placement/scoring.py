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

Prefix cofactors (:meth:`Scorer.prefix_minors`, used by the exhaustive
enumeration).  Expanding m_k along the last column l of the set,

    m_k(p, l) = Σ_r C_k(p)_r · b_l[k + r],

where the cofactors C_k(p)_r = (−1)^{r+n_a−1} det B̂_p[W_k ∖ {k+r}] depend only on
the (n_a−1)-prefix p.  They are built by the same Laplace recursion column by
column (minors of the first t prefix columns over the row subsets the windows
need), so a block of prefixes × all later candidates costs one stacked matrix
product (prefixes × n_a)·(n_a × candidates) per window.  These minors agree with
:meth:`Scorer.window_minors` to rounding (|Δm| ≤ :func:`rounding_bound` · Π‖b_c‖),
not bit for bit: the enumeration uses them only to *filter*, and rescores
every set that it reports, or whose classification is within the rounding bound
of a threshold, with :meth:`Scorer.__call__`.
"""

from __future__ import annotations

from dataclasses import dataclass

from functools import cached_property
from math import factorial

import numpy as np

from ..structural import RTOL


def rounding_bound(n_a: int) -> float:
    """Generous bound on |m_fast − m_exact| / Π‖b_c‖ between two ways of computing an
    n_a × n_a window minor (Laplace cofactors vs LU/closed forms): 8 n_a (√n_a! + n_a²) eps.
    (The Laplace recursion's error is ≲ n_a √n_a! eps Π‖b_c‖ by Hadamard's inequality at
    every level, LU's ≲ n_a³ eps; measured differences are 1–2 eps Π‖b_c‖.)

    Parameters
    ----------
    n_a : int
        Size of the minor (actuators per set).

    Returns
    -------
    float
        The bound on |Δm| / Π‖b_c‖ (dimensionless).
    """
    return 8.0 * n_a * (np.sqrt(factorial(n_a)) + n_a ** 2) * np.finfo(float).eps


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
    """Scores sets of ``n_a`` candidates over ``n_m`` modes; ``b`` is (n_cand, n_m).

    For a set S the window minors m_k = det B̂_S[k : k+n_a] give κ = 1/|m_0|
    (3.5b) and λ = |m_0| / |m_{n_c}| (3.5a, telescoped), as
    :func:`cmsoc.structural.structural_stage` does for one set; the ranking
    score is |ln λ| + ln κ.

    Parameters
    ----------
    b : (n_cand, n_m) array
        Modal participation rows of the candidates (candidate c's column of B̂ = ΦᵀB).
    n_a : int
        Actuators per set.
    rtol : float
        Relative tolerance on |m_k| / Π‖b_c‖ below which a set is degenerate.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.2.2, eqs. (3.5a), (3.5b)
    """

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

    @cached_property
    def _plan(self):
        """Index plan of the Laplace recursion: per level t = 1..n_a−1 the row subsets it
        needs and, for each, (child subset index, removed row, sign) per position; and the
        cofactor indices/signs of every window."""
        n_a, n_c = self.n_a, self.n_c
        windows = [tuple(range(k, k + n_a)) for k in range(n_c + 1)]
        need = {n_a - 1: sorted({tuple(x for x in w if x != r) for w in windows for r in w})}
        for t in range(n_a - 1, 0, -1):
            need[t - 1] = sorted({tuple(x for x in S if x != y) for S in need[t] for y in S})
        index = {t: {S: i for i, S in enumerate(need[t])} for t in need}
        levels = []
        for t in range(1, n_a):
            S = need[t]
            child = np.array([[index[t - 1][tuple(x for x in s if x != y)] for y in s] for s in S]).T
            row = np.array([list(s) for s in S]).T
            sign = np.array([[(-1.0) ** (pos + t - 1) for pos in range(t)] for _ in S]).T
            levels.append((child, row, sign))             # each (t, |need_t|)
        top = index[n_a - 1]
        cof = np.array([[top[tuple(x for x in w if x != w[r])] for r in range(n_a)] for w in windows])
        csign = np.array([[(-1.0) ** (r + n_a - 1) for r in range(n_a)] for _ in windows])
        bt = np.ascontiguousarray(np.stack([self.b[:, k:k + n_a].T for k in range(n_c + 1)]))  # (W, n_a, n_cand)
        return levels, cof, csign, bt

    def prefix_minors(self, prefix: np.ndarray, start: int = 0) -> np.ndarray:
        """(n_c + 1, n_rows, n_cand − start): m_k of each (n_a−1)-prefix row completed by each
        candidate l ≥ start as last column (the caller masks l ≤ prefix[-1]); equal to
        :meth:`window_minors` up to :func:`rounding_bound`."""
        levels, cof, csign, bt = self._plan
        prefix = np.asarray(prefix, dtype=np.int64)
        if prefix.ndim != 2:
            prefix = prefix.reshape(-1, self.n_a - 1) if self.n_a > 1 else np.zeros((1, 0), np.int64)
        D = np.ones((len(prefix), 1))
        for t, (child, row, sign) in enumerate(levels):
            bc = self.b[prefix[:, t]]                        # (R, n_m)
            nxt = sign[0] * D[:, child[0]] * bc[:, row[0]]
            for pos in range(1, t + 1):
                nxt += sign[pos] * D[:, child[pos]] * bc[:, row[pos]]
            D = nxt
        C = D[:, cof] * csign                                # (R, W, n_a)
        return np.matmul(np.swapaxes(C, 0, 1), bt[:, :, start:])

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
