"""Indicators of a run on objective vectors: hypervolume, best compromise, the all-time archive.

Hypervolume is moocore's exact algorithm (through pymoo's HV indicator). Objectives are first
divided by the reference point, so HV is the dominated fraction of the box [0, ref] (in [0, 1]).
Dominance and non-dominated ranks: :mod:`puma_bench.indicators.pareto` (moocore).
"""

from __future__ import annotations

import numba
import numpy as np
from pymoo.indicators.hv import HV

from .pareto import nondominated_mask, nondominated_ranks  # noqa: F401  (the run's indicators use both)


def hypervolume(F: np.ndarray, reference: np.ndarray, ideal: np.ndarray | None = None) -> float:
    """HV of ``F`` normalised as (F - ideal) / (reference - ideal), reference point 1 in every objective.

    Rows that do not strictly dominate the reference point, or are not finite, contribute nothing.
    ``ideal`` defaults to 0 (IAE >= 0), so HV is the dominated fraction of [0, reference].
    """
    F = np.asarray(F, dtype=float)
    reference = np.asarray(reference, dtype=float)
    ideal = np.zeros_like(reference) if ideal is None else np.asarray(ideal, dtype=float)
    if len(F) == 0:
        return 0.0
    Z = (F - ideal) / (reference - ideal)
    Z = Z[np.isfinite(Z).all(1) & (Z < 1.0).all(1)]
    if len(Z) == 0:
        return 0.0
    Z = Z[nondominated_mask(Z)]
    return float(HV(ref_point=np.ones(Z.shape[1]))(Z))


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


# Kept rather than moocore: moocore has no "is b weakly dominated by some row of A" for two sets
# (is_nondominated / filter_dominated work within one set, so they would re-sort the union, archive
# and Monte Carlo points, every generation); this loop exits at the first dominating row.
@numba.njit(cache=True)
def _weakly_dominated(A, B, out):
    for i in range(B.shape[0]):
        for a in range(A.shape[0]):
            for k in range(B.shape[1]):
                if A[a, k] > B[i, k]:
                    break
            else:
                out[i] = True
                break
    return out


def weakly_dominated(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(len(B),) bool: some row a of A has a <= b in every objective (dominates b or equals it).

    Compiled with early exits: the archive's hot path (thousands of rows against each offspring
    population, and its Monte Carlo points) would otherwise cost more than the evaluation."""
    out = np.zeros(len(B), dtype=bool)
    if len(A) and len(B):
        _weakly_dominated(np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(B, dtype=float), out)
    return out


class Archive:
    """All non-dominated solutions ever evaluated (diverged ones excluded), with the evaluation count
    at which each was found, and a Monte Carlo estimate of its hypervolume.

    Rows that a later solution dominates leave the archive but are kept in ``evicted_*`` with the
    evaluation count that dominated them, so that the archive at any earlier budget b can be rebuilt
    exactly (rows found at or before b and not evicted by then).

    The region dominated by the archive is the region dominated by every solution ever evaluated,
    so its HV only grows: ``mc_samples`` points drawn once, uniformly in the normalised box [0, 1]^n
    (from the generator passed in), are marked as dominated when a new archive member dominates
    them. ``hv`` is the dominated fraction, ``hv_se`` its binomial standard error. Exact HV of an
    archive of thousands of points in six objectives costs seconds to minutes per call (measured:
    1,000 points 2.4 s, 3,000 points 41 s); this costs milliseconds per generation.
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
        self._samples = rng.random((int(mc_samples), n_obj))
        self._open = np.ones(len(self._samples), dtype=bool)   # not yet dominated

    @property
    def hv(self) -> float:
        return float(1.0 - self._open.mean())

    @property
    def hv_se(self) -> float:
        p = self.hv
        return float(np.sqrt(p * (1 - p) / len(self._samples)))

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
        keep = ~weakly_dominated(self.F, Fn)          # neither dominated by nor equal to an archived row
        idx, Fn = idx[keep], Fn[keep]
        if len(idx) == 0:
            return
        survivors = ~weakly_dominated(Fn, self.F)     # no archived row equals a kept one: this is dominance
        gone = ~survivors
        if gone.any():
            # the evaluation that evicts a row is the first kept newcomer dominating it
            first = np.argmax((Fn[None, :, :] <= self.F[gone][:, None, :]).all(2), axis=1)
            self.evicted_X = np.vstack([self.evicted_X, self.X[gone]])
            self.evicted_F = np.vstack([self.evicted_F, self.F[gone]])
            self.evicted_found_at = np.concatenate([self.evicted_found_at, self.found_at[gone]])
            self.evicted_at = np.concatenate([self.evicted_at, n_evals_before + 1 + idx[first]])
        self.X = np.vstack([self.X[survivors], X[idx]])
        self.F = np.vstack([self.F[survivors], Fn])
        self.found_at = np.concatenate([self.found_at[survivors], n_evals_before + 1 + idx])
        Z = Fn / self.reference
        open_idx = np.flatnonzero(self._open)
        hit = weakly_dominated(Z[(Z < 1).all(1)], self._samples[open_idx])
        self._open[open_idx[hit]] = False

    def __len__(self) -> int:
        return len(self.F)
