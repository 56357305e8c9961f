"""Indicators of a run on objective vectors: the best compromise and the all-time archive.

Hypervolume: :mod:`puma_bench.indicators.hypervolume` (the archive's Monte Carlo estimate is its
:class:`~puma_bench.indicators.hypervolume.MonteCarloHV`). Dominance and non-dominated ranks within one
set: :mod:`puma_bench.indicators.pareto` (moocore); between two sets: the dominance kernel,
:mod:`puma_bench.indicators.dominance`.
"""

from __future__ import annotations

import numpy as np

from .dominance import first_dominators
from .hypervolume import MonteCarloHV
from .pareto import nondominated_mask


def best_compromise(F: np.ndarray, tol: float = 1e-12) -> int:
    """Index of the best-compromise row: the non-dominated row closest (Euclidean) to the ideal point
    after normalising each objective to [0, 1] over the non-dominated rows (objectives whose range
    there is below ``tol`` are ignored). Ties go to the lowest index."""
    F = np.asarray(F, dtype=float)
    nd = np.flatnonzero(nondominated_mask(F))
    G = F[nd]
    lo, hi = G.min(0), G.max(0)
    keep = (hi - lo) > tol
    if not keep.any():
        return int(nd[0])
    Z = (G[:, keep] - lo[keep]) / (hi[keep] - lo[keep])
    return int(nd[np.argmin(np.linalg.norm(Z, axis=1))])


class Archive:
    """All non-dominated solutions ever evaluated (diverged ones excluded), with the evaluation count
    at which each was found, and a Monte Carlo estimate of its hypervolume.

    Rows that a later solution dominates leave the archive but are kept in ``evicted_*`` with the
    evaluation count that dominated them, so that the archive at any earlier budget b can be rebuilt
    exactly (rows found at or before b and not evicted by then).

    The region dominated by the archive is the region dominated by every solution ever evaluated,
    so its HV only grows: a :class:`~puma_bench.indicators.hypervolume.MonteCarloHV` of ``mc_samples``
    points in the box normalised by the reference point (drawn from the generator passed in) marks the
    points each new archive member dominates. ``hv`` is the dominated fraction, ``hv_se`` its binomial
    standard error.
    """

    def __init__(self, n_var: int, n_obj: int, reference: np.ndarray, rng: np.random.Generator,
                 mc_samples: int = 1 << 15):
        self.X = np.empty((0, n_var))
        self.F = np.empty((0, n_obj))
        self.found_at = np.empty(0, dtype=np.int64)
        self.evicted_X = np.empty((0, n_var))
        self.evicted_F = np.empty((0, n_obj))
        self.evicted_found_at = np.empty(0, dtype=np.int64)
        self.evicted_at = np.empty(0, dtype=np.int64)
        self.reference = np.asarray(reference, dtype=float)
        self._mc = MonteCarloHV(n_obj, rng, mc_samples)

    @property
    def hv(self) -> float:
        return self._mc.hv

    @property
    def hv_se(self) -> float:
        return self._mc.hv_se

    def add(self, X: np.ndarray, F: np.ndarray, diverged: np.ndarray, n_evals_before: int) -> None:
        """Merge a batch evaluated after ``n_evals_before`` evaluations (row i is evaluation n_evals_before + i + 1)."""
        X, F = np.asarray(X, dtype=float), np.asarray(F, dtype=float)
        ok = ~np.asarray(diverged, dtype=bool) & np.isfinite(F).all(1)
        idx = np.flatnonzero(ok)
        if len(idx) == 0:
            return
        _, first = np.unique(F[idx], axis=0, return_index=True)      # in-batch duplicates: keep the earliest
        idx = idx[np.sort(first)]
        idx = idx[nondominated_mask(F[idx])]
        Fn = F[idx]
        keep = first_dominators(self.F, Fn) < 0       # neither dominated by nor equal to an archived row
        idx, Fn = idx[keep], Fn[keep]
        if len(idx) == 0:
            return
        # the first kept newcomer dominating each archived row (no archived row equals a kept one: this
        # is dominance), -1 if none; the evaluation that evicts a row is that newcomer's
        by = first_dominators(Fn, self.F)
        gone = by >= 0
        survivors = ~gone
        if gone.any():
            first = by[gone]
            self.evicted_X = np.vstack([self.evicted_X, self.X[gone]])
            self.evicted_F = np.vstack([self.evicted_F, self.F[gone]])
            self.evicted_found_at = np.concatenate([self.evicted_found_at, self.found_at[gone]])
            self.evicted_at = np.concatenate([self.evicted_at, n_evals_before + 1 + idx[first]])
        self.X = np.vstack([self.X[survivors], X[idx]])
        self.F = np.vstack([self.F[survivors], Fn])
        self.found_at = np.concatenate([self.found_at[survivors], n_evals_before + 1 + idx])
        self._mc.add(Fn / self.reference)

    def __len__(self) -> int:
        return len(self.F)
