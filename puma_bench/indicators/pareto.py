"""Pareto dominance on objective vectors (minimisation), from moocore (installed with pymoo).

moocore's ``pareto_rank`` gives the same ranks as pymoo's ``NonDominatedSorting`` (checked on
random and tied integer sets, ``tests/indicators/test_metrics.py``) and is faster (200 x 6: 2.3 vs 3.1 ms
measured); ``is_nondominated(keep_weakly=True)`` keeps duplicates, as rank 0 does.
"""

from __future__ import annotations

import moocore
import numpy as np


def nondominated_ranks(F: np.ndarray) -> np.ndarray:
    """Non-dominated rank of each row (0 = first front; equal rows share a rank)."""
    F = np.asarray(F, dtype=float)
    if len(F) == 0:
        return np.zeros(0, dtype=np.int64)
    return np.asarray(moocore.pareto_rank(F), dtype=np.int64)


def nondominated_mask(F: np.ndarray) -> np.ndarray:
    """(N,) bool: rows not dominated by any other row (duplicates all kept)."""
    F = np.asarray(F, dtype=float)
    if len(F) == 0:
        return np.zeros(0, dtype=bool)
    return np.asarray(moocore.is_nondominated(F, keep_weakly=True), dtype=bool)
