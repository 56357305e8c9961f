"""Quality indicators on a common normalisation: hypervolume (exact or Monte Carlo), IGD+, anytime HV.

Normalisation (per scenario and robot): the *pooled reference front* is the non-dominated set of the
union of every run's archive and final population. Its per-objective minimum and maximum are the ideal
and nadir points; an objective whose range there is degenerate (``range <= max(atol, rtol * scale)``,
scale = max(|ideal|, |nadir|)) is dropped (the front is then recomputed on the kept objectives, until
no more objectives drop). Kept objectives are mapped to ``z = (f - ideal) / (nadir - ideal)`` and the HV
reference point is 1.1 in every kept objective; HV is the volume dominated inside ``[0, 1.1]^k`` (its
maximum is ``1.1^k``).

Bounding the cost of HV in six objectives (exact HV grows steeply with the number of points):

* ``exact``: pymoo's HV (via :func:`puma_bench.indicators.metrics.hypervolume`), used when every non-dominated set
  of the section has at most ``exact_max`` points (default 100: <= 5 ms per HV in 6-D).
* ``mc``: otherwise, a seeded Monte Carlo estimate: ``n_samples`` points drawn uniformly in
  ``[0, 1.1]^k`` (one sample set per section, shared by all runs -- common random numbers, so the
  differences between runs carry much less noise than each estimate), HV = 1.1^k x (fraction
  dominated), standard error 1.1^k sqrt(p (1 - p) / n_samples). For each sample the kernel finds the
  *first* archive row (in ``found_at`` order) dominating it, which gives the archive's HV at every
  evaluation budget from one pass (anytime curves and ECDF targets without recomputation).

The archive at budget b is the archive rows with ``found_at <= b`` (then non-dominated). archive.parquet
keeps every row that ever entered the run's archive (evicted ones with ``dominated_at``), so this is
the archive the run held at b; for files holding only the final archive it is a lower bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from pymoo.indicators.igd_plus import IGDPlus

from puma_bench.core import schema
from puma_bench.indicators.metrics import hypervolume
from puma_bench.indicators.pareto import nondominated_mask

REFERENCE = 1.1


def nondominated_unique(F: np.ndarray) -> np.ndarray:
    """The non-dominated rows of ``F`` with exact duplicates removed (first occurrence order not kept)."""
    F = np.asarray(F, dtype=float)
    if len(F) == 0:
        return F.reshape(0, F.shape[1] if F.ndim == 2 else 0)
    U = np.unique(F, axis=0)
    return U[nondominated_mask(U)]


@dataclass
class Normalisation:
    """The common normalisation of one scenario (+ robot)."""

    objective_names: list[str]
    ideal: np.ndarray            # (n,) over the pooled front (all objectives, degenerate ones too)
    nadir: np.ndarray            # (n,)
    kept: np.ndarray             # (n,) bool, False = degenerate, left out
    front: np.ndarray            # pooled reference front, raw units, kept objectives only
    n_pooled: int                # rows pooled (finite archive + population rows)
    atol: float
    rtol: float
    reference: float = REFERENCE

    @property
    def k(self) -> int:
        return int(self.kept.sum())

    @property
    def degenerate(self) -> list[str]:
        return [n for n, keep in zip(self.objective_names, self.kept) if not keep]

    @property
    def box_volume(self) -> float:
        return self.reference ** self.k

    def transform(self, F: np.ndarray) -> np.ndarray:
        """Raw objectives (all n) -> normalised kept objectives."""
        F = np.asarray(F, dtype=float).reshape(-1, len(self.kept))
        lo, hi = self.ideal[self.kept], self.nadir[self.kept]
        return (F[:, self.kept] - lo) / (hi - lo)

    @property
    def front_normalised(self) -> np.ndarray:
        lo, hi = self.ideal[self.kept], self.nadir[self.kept]
        return (self.front - lo) / (hi - lo)


def degenerate_mask(lo: np.ndarray, hi: np.ndarray, atol: float = 1e-9, rtol: float = 1e-9) -> np.ndarray:
    """True where ``hi - lo`` is at or below ``max(atol, rtol * max(|lo|, |hi|))``."""
    scale = np.maximum(np.abs(lo), np.abs(hi))
    return (hi - lo) <= np.maximum(atol, rtol * scale)


def pooled_normalisation(sets, objective_names=None, atol: float = 1e-9, rtol: float = 1e-9) -> Normalisation:
    """Normalisation from the pooled non-dominated set of ``sets`` (a list of (N_i, n) arrays)."""
    sets = [np.asarray(S, dtype=float) for S in sets if len(S)]
    if not sets:
        raise ValueError("no finite objective vectors to normalise")
    P = np.vstack(sets)
    P = P[np.isfinite(P).all(1)]
    n = P.shape[1]
    names = list(objective_names) if objective_names is not None else schema.objective_names(n)
    kept = np.ones(n, bool)
    for _ in range(n + 1):
        front = nondominated_unique(P[:, kept]) if kept.any() else P[:1, kept]
        full = np.unique(P, axis=0)
        # ideal/nadir of the pooled front for every objective: the front rows' full vectors
        sel = _rows_of(full, kept, front)
        lo, hi = sel.min(0), sel.max(0)
        new = kept & ~degenerate_mask(lo, hi, atol, rtol)
        if (new == kept).all():
            break
        kept = new
    return Normalisation(names, lo, hi, kept, front, len(P), atol, rtol)


def _rows_of(full: np.ndarray, kept: np.ndarray, front: np.ndarray) -> np.ndarray:
    """Rows of ``full`` whose kept objectives are a row of ``front``."""
    if not kept.any():
        return full
    sub = full[:, kept]
    view = np.ascontiguousarray(sub).view([("", sub.dtype)] * sub.shape[1]).ravel()
    fv = np.ascontiguousarray(front).view([("", front.dtype)] * front.shape[1]).ravel()
    return full[np.isin(view, fv)]


# --------------------------------------------------------------------------------------- hypervolume

def exact_hv(Z: np.ndarray, reference: float = REFERENCE) -> float:
    """Exact HV of normalised points ``Z`` w.r.t. the point (reference, ..., reference) (pymoo HV)."""
    Z = np.asarray(Z, dtype=float)
    if len(Z) == 0:
        return 0.0
    k = Z.shape[1]
    return hypervolume(Z, np.full(k, reference)) * reference ** k


@njit(cache=True, parallel=True)
def _first_dominator(S, A):  # pragma: no cover - compiled
    """For each sample row of S, the index of the first row of A (A[a] <= S[i] in every objective), -1 if none."""
    n, k = S.shape
    m = A.shape[0]
    out = np.full(n, -1, np.int64)
    for i in prange(n):
        for a in range(m):
            dom = True
            for j in range(k):
                if A[a, j] > S[i, j]:
                    dom = False
                    break
            if dom:
                out[i] = a
                break
    return out


_NEVER = np.iinfo(np.int64).max


@dataclass
class HVCurve:
    """HV of an archive as a function of the evaluation budget (a non-decreasing step function).

    exact: ``steps`` (budgets, ascending) and ``values`` (HV once the archive rows found by that budget
    are in). mc: ``times`` (sorted found_at of the first dominator of each dominated sample),
    ``n_samples`` and ``volume``.
    """

    method: str
    steps: np.ndarray | None = None
    values: np.ndarray | None = None
    times: np.ndarray | None = None
    n_samples: int = 0
    volume: float = 1.0

    def at(self, budget: float) -> float:
        if self.method == "exact":
            i = np.searchsorted(self.steps, budget, side="right")
            return float(self.values[i - 1]) if i > 0 else 0.0
        return self.volume * np.searchsorted(self.times, budget, side="right") / self.n_samples

    def se_at(self, budget: float) -> float:
        """Monte Carlo standard error (0 for exact)."""
        if self.method == "exact":
            return 0.0
        p = np.searchsorted(self.times, budget, side="right") / self.n_samples
        return float(self.volume * np.sqrt(p * (1 - p) / self.n_samples))

    @property
    def final(self) -> float:
        return self.at(np.inf)

    def evals_to(self, target: float) -> int | None:
        """Smallest budget at which HV >= target (None if never)."""
        if self.method == "exact":
            hit = np.flatnonzero(self.values >= target - 1e-15)
            return int(self.steps[hit[0]]) if len(hit) else None
        need = int(np.ceil(target / self.volume * self.n_samples - 1e-9))
        if need <= 0:
            return 0
        return int(self.times[need - 1]) if need <= len(self.times) else None


class HVEngine:
    """HV of normalised sets for one section, exact or Monte Carlo (see the module docstring)."""

    def __init__(self, k: int, method: str = "exact", n_samples: int = 2 ** 17, seed: int = 0,
                 reference: float = REFERENCE):
        if method not in ("exact", "mc"):
            raise ValueError(f"HV method must be 'exact' or 'mc', got {method!r}")
        self.k, self.method, self.reference = k, method, reference
        self.n_samples, self.seed = int(n_samples), seed
        self.volume = reference ** k
        self.samples = None
        if method == "mc":
            rng = np.random.default_rng(seed)
            self.samples = np.ascontiguousarray(rng.uniform(0.0, reference, size=(self.n_samples, k)))

    def curve(self, Z: np.ndarray, found_at: np.ndarray) -> HVCurve:
        Z = np.asarray(Z, dtype=float)
        found_at = np.asarray(found_at, dtype=np.int64)
        inside = (Z < self.reference).all(1) if len(Z) else np.zeros(0, bool)
        Z, found_at = Z[inside], found_at[inside]
        order = np.argsort(found_at, kind="stable")
        Z, found_at = Z[order], found_at[order]
        if self.method == "exact":
            steps = np.unique(found_at)
            values = np.array([exact_hv(Z[found_at <= b], self.reference) for b in steps])
            values = np.maximum.accumulate(values) if len(values) else values
            return HVCurve("exact", steps=steps, values=values)
        if len(Z):
            idx = _first_dominator(self.samples, np.ascontiguousarray(Z))
            times = np.sort(found_at[idx[idx >= 0]])
        else:
            times = np.zeros(0, np.int64)
        return HVCurve("mc", times=times, n_samples=self.n_samples, volume=self.volume)

    def value(self, Z: np.ndarray) -> tuple[float, float]:
        """(HV, standard error) of one set."""
        c = self.curve(Z, np.zeros(len(Z), np.int64))
        return c.final, c.se_at(np.inf)


def choose_method(set_sizes, requested: str = "auto", exact_max: int = 100) -> str:
    if requested != "auto":
        return requested
    return "exact" if max(set_sizes, default=0) <= exact_max else "mc"


# --------------------------------------------------------------------------------------------- IGD+

def igd_plus(Z: np.ndarray, reference_front: np.ndarray, chunk_elems: int = 4_000_000) -> float:
    """IGD+ of ``Z`` w.r.t. ``reference_front`` (both normalised), pymoo's IGDPlus over reference chunks
    (IGD+ is a mean over the reference points, so the chunk means combine exactly by size)."""
    Z = np.asarray(Z, dtype=float)
    R = np.asarray(reference_front, dtype=float)
    if len(Z) == 0 or len(R) == 0:
        return float("nan")
    step = max(1, chunk_elems // max(1, len(Z) * Z.shape[1]))
    total = 0.0
    for i in range(0, len(R), step):
        part = R[i:i + step]
        total += float(IGDPlus(part).do(Z)) * len(part)
    return total / len(R)


def igd_reference(front_normalised: np.ndarray, max_points: int = 5000, seed: int = 0) -> np.ndarray:
    """The IGD+ reference set: the pooled front, or a seeded uniform subset of ``max_points`` of it
    (an unbiased estimate of the mean over the full front, the same subset for every run)."""
    R = np.asarray(front_normalised, dtype=float)
    if len(R) <= max_points:
        return R
    rng = np.random.default_rng(seed)
    return R[np.sort(rng.choice(len(R), size=max_points, replace=False))]


# ------------------------------------------------------------------------------------ anytime / ECDF

def evals_to_targets(curve: HVCurve, targets) -> list[int | None]:
    return [curve.evals_to(t) for t in targets]


def ecdf(evals_lists, n_targets: int, grid: np.ndarray) -> np.ndarray:
    """COCO-style ECDF: fraction of (run, target) pairs reached within each budget of ``grid``.

    ``evals_lists``: per run, the evaluations needed for each target (None = not reached)."""
    hits = np.array([e for lst in evals_lists for e in lst if e is not None], dtype=float)
    total = len(evals_lists) * n_targets
    if total == 0:
        return np.zeros(len(grid))
    hits.sort()
    return np.searchsorted(hits, grid, side="right") / total
