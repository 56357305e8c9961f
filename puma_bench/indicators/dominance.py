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


# rows of A a sample first tries one by one in the parallel test, before the bitsets: most samples the report
# tests that some row dominates are dominated by one of A's first rows in its first objective (measured on
# study archives: 1.2x faster on the pooled scale with 16 than with none, where nearly every sample is dominated)
_SCAN = 16
# rows of A per block of bitsets: (k - 1) x (rows + 1) x rows / 64 words, 10.5 MB at 4,096 rows in six objectives
_BLOCK = 4096


@njit(cache=True)
def _prefix_bits(order, words):  # pragma: no cover - compiled
    """``bits[j, p]``: the bitset (over A's rows, in A's order) of the ``p`` rows smallest in objective ``j + 1``,
    for ``order[j]`` the rows sorted by that objective."""
    m, n = order.shape
    bits = np.zeros((m, n + 1, words), np.uint64)
    one = np.uint64(1)
    for j in range(m):
        for p in range(n):
            bits[j, p + 1] = bits[j, p]
            r = order[j, p]
            bits[j, p + 1, r >> 6] |= one << np.uint64(r & 63)
    return bits


@njit(cache=True, parallel=True)
def _any_parallel(A, vals, bits, B, out):  # pragma: no cover - compiled
    """``out[i] |= some row of A weakly dominates B[i]``, A sorted by its first objective, ``vals[j]`` objective
    ``j + 1`` of A sorted, ``bits`` from :func:`_prefix_bits`. The rows that can dominate b are those at most b
    in every objective: in the first, a prefix of A (bisection); in objective j + 1, the ``p_j`` smallest
    (bisection in ``vals[j]``), a stored bitset. b is dominated when the prefix and the bitsets intersect, found
    64 rows per word instead of row by row."""
    m = vals.shape[0]
    one = np.uint64(1)
    for i in numba.prange(B.shape[0]):
        if out[i]:
            continue
        p0 = np.searchsorted(A[:, 0], B[i, 0], side="right")
        hit = False
        for a in range(min(p0, _SCAN)):
            hit = True
            for k in range(1, A.shape[1]):
                if A[a, k] > B[i, k]:
                    hit = False
                    break
            if hit:
                break
        if hit or p0 <= _SCAN:
            out[i] = hit
            continue
        ps = np.empty(m, np.int64)
        for j in range(m):
            ps[j] = np.searchsorted(vals[j], B[i, j + 1], side="right")
            if ps[j] == 0:
                p0 = 0   # below every row in objective j + 1: no row dominates b
                break
        words = (p0 + 63) >> 6
        for w in range(words):
            x = ~np.uint64(0)
            if w == words - 1 and (p0 & 63):
                x = (one << np.uint64(p0 & 63)) - one
            for j in range(m):
                x &= bits[j, ps[j], w]
                if x == 0:
                    break
            if x != 0:
                out[i] = True
                break
    return out


def _any_blocks(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """:func:`_any_parallel` over blocks of :data:`_BLOCK` rows of A (sorted by its first objective)."""
    for s in range(0, len(A), _BLOCK):
        Ab = np.ascontiguousarray(A[s:s + _BLOCK])
        order = np.ascontiguousarray(np.argsort(Ab[:, 1:], axis=0, kind="stable").T)
        vals = np.ascontiguousarray(np.take_along_axis(Ab[:, 1:], order.T, axis=0).T)
        _any_parallel(Ab, vals, _prefix_bits(order, (len(Ab) + 63) // 64), B, out)


def weakly_dominated(A: np.ndarray, B: np.ndarray, parallel: bool = False) -> np.ndarray:
    """(len(B),) bool: some row a of A has a <= b in every objective (dominates b or equals it); the same
    answer as ``first_dominators(A, B) >= 0`` (tested), which needs the first row and so scans A in order.

    Any row will do here, so A is sorted by its first objective once and each b scans only the rows that
    can dominate it, after a check against A's ideal point: the Monte Carlo hypervolumes (the run's
    incremental one, thousands of open samples per generation; the report's, 2^16 samples per run and
    scale) test mostly samples no row dominates, which a plain scan pays for with all of A (measured:
    5.9x on 20 study archives). ``parallel``: over every core, with bitsets of A's rows (:func:`_any_parallel`:
    the report's samples against archives of hundreds to thousands of rows; measured on study archives, 2.3x
    the row scan on the log scale, 1.2x on the pooled one); False: the row scan on the calling thread (inside
    a run, where A is one generation's newcomers)."""
    out = np.zeros(len(B), dtype=bool)
    if len(A) and len(B):
        A = np.asarray(A, dtype=float)
        A = np.ascontiguousarray(A[np.argsort(A[:, 0], kind="stable")])
        B = np.ascontiguousarray(B, dtype=float)
        if not parallel:
            _any_serial(A, A.min(0), B, out)
        elif A.shape[1] == 1:   # one objective: the least row decides
            out[:] = B[:, 0] >= A[0, 0]
        else:
            _any_blocks(A, B, out)
    return out
