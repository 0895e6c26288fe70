"""Log det and entropy as :class:`~.rules.RuleObjective`: their values and separable node bounds.

Both are "val" objectives (larger is better) for :func:`~.rules.search_rules`; the bounds are the
certificates of :mod:`.dopt` and :mod:`.bounds` with the sum of the r largest weights replaced by
the rules' largest admissible sum ``top`` (:mod:`.rules`, "Bounds").

* :class:`LogDet` — f(S) = log det(W_SᵀW_S) on the whitened basis (:mod:`.dopt`).  At the node
  (F, A, r) the vertex-exchange relaxation gives X = M_F + Σ_A z_i w_i w_iᵀ and, by the tangent of
  log det at X, every leaf F ∪ R has f ≤ base + Σ_{i∈R} ℓ_i, ℓ_i = w_iᵀX⁻¹w_i, base = log det X −
  n + Σ_F ℓ_i: the bound is base + top(ℓ).  Any X is valid; the row relaxation (groups relaxed)
  only chooses a good one.
* :class:`Entropy` — f(S) = log det C[S, S].  Conditioned on F (Schur complement C' of the free
  rows, constant log det C[F, F]), DDFact's certificate at the relaxation's best iterate x bounds
  every completion by Γ_r(X) + r log(Σ_{i∈R} g_i / r) (:mod:`.bounds`, dual certificate), hence by
  Γ_r(X) + r log(top(g) / r); linx's by base + top(g) with base = φ(x) − gᵀx.  The least is taken.
"""

from __future__ import annotations

import math

import numpy as np

from .bounds import DDFact, Linx, ascend
from .dopt import _bound, _feasible, _relax, _whiten, logdet_sets

__all__ = ["Entropy", "LogDet"]

NODE_ITERS = 40           # supergradient steps of a node's DDFact relaxation
SINGULAR_RTOL = 1e-12     # a principal submatrix with an eigenvalue below this × λ_max(C) is singular


class LogDet:
    """log det(B_SᵀB_S) over the rows ``allowed`` (whitened: one constant ``offset`` apart)."""

    def __init__(self, B: np.ndarray, allowed: np.ndarray, field: str = "basis"):
        self.W, self.offset = _whiten(np.asarray(B, float), np.asarray(allowed, dtype=np.int64), field)

    def values(self, sets: np.ndarray) -> np.ndarray:
        return logdet_sets(self.W, sets)

    def bound(self, fixed: np.ndarray, free: np.ndarray, r: int, top, need: float = -math.inf, units: int = 0):
        WF, WA = self.W[fixed], self.W[free]
        if len(fixed) + len(free) < self.W.shape[1] or r > len(free):
            return -math.inf, None
        z = _feasible(np.full(len(free), r / len(free)), r)
        z, _, base, lev = _relax(WF, WA, r, z, None)
        if base is None:
            ub, base, lev = _bound(WF, WA, r, z)
            if base is None:
                return ub, None
        return base + top(lev), lev


class Entropy:
    """log det C[S, S] of a covariance C (symmetric positive semi-definite)."""

    def __init__(self, C: np.ndarray):
        self.C = np.asarray(C, float)
        self.lmax = float(np.linalg.eigvalsh(self.C)[-1]) if len(self.C) else 0.0
        self.shift = 8 * np.finfo(float).eps * max(self.lmax, 1e-300)

    def values(self, sets: np.ndarray) -> np.ndarray:
        sets = np.asarray(sets, dtype=np.int64)
        if not sets.shape[1]:
            return np.zeros(len(sets))
        sub = self.C[sets[:, :, None], sets[:, None, :]]
        w = np.linalg.eigvalsh(sub)
        ok = w[:, 0] > SINGULAR_RTOL * self.lmax
        return np.where(ok, np.log(np.where(ok[:, None], w, 1.0)).sum(axis=1), -np.inf)

    def bound(self, fixed: np.ndarray, free: np.ndarray, r: int, top, need: float = -math.inf, units: int = 0):
        C = self.C
        const = 0.0
        Cp = C[np.ix_(free, free)]
        if len(fixed):
            CFF = C[np.ix_(fixed, fixed)]
            if np.linalg.eigvalsh(CFF)[0] <= SINGULAR_RTOL * self.lmax:
                return -math.inf, None
            L = np.linalg.cholesky(CFF)
            Y = np.linalg.solve(L, C[np.ix_(fixed, free)])
            Cp = Cp - Y.T @ Y
            const = 2.0 * float(np.log(np.diag(L)).sum())
        Cp = 0.5 * (Cp + Cp.T)
        if r >= len(free):
            v = float(self.values(np.sort(np.concatenate([fixed, free]))[None, :])[0]) if r == len(free) else -math.inf
            return v, None
        dd = DDFact(Cp, r, self.shift)
        x0 = np.full(len(free), r / len(free))
        _, x, _, _, _, _ = ascend(dd, x0, iters=NODE_ITERS)
        val, g, _, _, _ = dd.evaluate(x)
        t = top(g)
        ub = val + r * math.log(t / r) if t > 0 else -math.inf
        lx = Linx(Cp, r, self.shift, 1.0 / max(float(np.max(np.diag(Cp))), 1e-300))
        try:
            lval, lg, *_ = lx.evaluate(x)
            ub = min(ub, lval - float(lg @ x) + top(lg))
        except np.linalg.LinAlgError:
            pass
        return const + ub, g
