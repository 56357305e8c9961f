"""The package's one dominance kernel: for each row of a set B, the first row of a set A that weakly
dominates it (``A[a] <= B[i]`` in every objective, minimisation), compiled by numba.

Used by the run's archive (:class:`puma_bench.indicators.metrics.Archive`: which newcomers an archived
row dominates, which archived rows a newcomer evicts and by which evaluation) and by the Monte Carlo
hypervolume estimators (:mod:`puma_bench.indicators.hypervolume`: which samples a set dominates and,
for the report's anytime curves, the first archive row in ``found_at`` order that does).

Kept rather than moocore (which the package uses for dominance within one set:
:mod:`puma_bench.indicators.pareto`): moocore has no dominance *between* two sets ("is b weakly
dominated by some row of A"): ``is_nondominated`` / ``filter_dominated`` work within one set, so they
would re-sort the union (archive and Monte Carlo points) every generation, and none of them gives the
*first* dominating row. The loop exits at the first dominating row.

One test, two loops over B: :func:`_first_row` is the dominance test; ``_serial`` runs it on the
calling thread (the archive, inside a run: numba's threading layer must not start there, the app's
launcher forks only while it is not running), ``_parallel`` over every core (the report's 2^17 samples).
"""

from __future__ import annotations

import numba
import numpy as np

from puma_bench.core.numba_cache import njit  # numba.njit, one cache folder per CPU target


@njit(cache=True)
def _first_row(A, b):  # pragma: no cover - compiled
    """The index of the first row of A with A[a] <= b in every objective, -1 if none."""
    for a in range(A.shape[0]):
        for k in range(A.shape[1]):
            if A[a, k] > b[k]:
                break
        else:
            return a
    return -1


@njit(cache=True)
def _serial(A, B, out):  # pragma: no cover - compiled
    for i in range(B.shape[0]):
        out[i] = _first_row(A, B[i])
    return out


@njit(cache=True, parallel=True)
def _parallel(A, B, out):  # pragma: no cover - compiled
    for i in numba.prange(B.shape[0]):
        out[i] = _first_row(A, B[i])
    return out


def first_dominators(A: np.ndarray, B: np.ndarray, parallel: bool = False) -> np.ndarray:
    """(len(B),) int64: for each row b of B, the index of the first row a of A with a <= b in every
    objective (a dominates b or equals it), -1 if none.

    ``parallel``: over every core (numba's threading layer); False runs on the calling thread."""
    out = np.full(len(B), -1, dtype=np.int64)
    if len(A) and len(B):
        kernel = _parallel if parallel else _serial
        kernel(np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(B, dtype=float), out)
    return out


@njit(cache=True)
def _any_row(A, lo, b):  # pragma: no cover - compiled
    """True if some row of A (sorted by its first column) has A[a] <= b in every objective. Only rows with
    A[a, 0] <= b[0] can (a prefix, found by bisection), and none can if b lies below A's ideal ``lo``
    anywhere."""
    for k in range(A.shape[1]):
        if b[k] < lo[k]:
            return False
    hi = np.searchsorted(A[:, 0], b[0], side="right")
    for a in range(hi):
        for k in range(1, A.shape[1]):
            if A[a, k] > b[k]:
                break
        else:
            return True
    return False


@njit(cache=True)
def _any_serial(A, lo, B, out):  # pragma: no cover - compiled
    for i in range(B.shape[0]):
        out[i] = _any_row(A, lo, B[i])
    return out


@njit(cache=True, parallel=True)
def _any_parallel(A, lo, B, out):  # pragma: no cover - compiled
    for i in numba.prange(B.shape[0]):
        out[i] = _any_row(A, lo, B[i])
    return out


def weakly_dominated(A: np.ndarray, B: np.ndarray, parallel: bool = False) -> np.ndarray:
    """(len(B),) bool: some row a of A has a <= b in every objective (dominates b or equals it); the same
    answer as ``first_dominators(A, B) >= 0`` (tested), which needs the first row and so scans A in order.

    Any row will do here, so A is sorted by its first objective once and each b scans only the rows that
    can dominate it, after a check against A's ideal point: the Monte Carlo hypervolumes (the run's
    incremental one, thousands of open samples per generation; the report's, 2^16 samples per run and
    scale) test mostly samples no row dominates, which a plain scan pays for with all of A (measured:
    5.9x on 20 study archives). ``parallel``: over every core (the report); False on the calling thread
    (inside a run)."""
    out = np.zeros(len(B), dtype=bool)
    if len(A) and len(B):
        A = np.asarray(A, dtype=float)
        A = np.ascontiguousarray(A[np.argsort(A[:, 0], kind="stable")])
        kernel = _any_parallel if parallel else _any_serial
        kernel(A, A.min(0), np.ascontiguousarray(B, dtype=float), out)
    return out
