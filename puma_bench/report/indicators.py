"""Quality indicators on a common normalisation: the normalisation, IGD+, anytime ECDFs.

Normalisation (per scenario and robot): the *pooled reference front* is the non-dominated set of the
union of every run's archive and final population. Its per-objective minimum and maximum are the ideal
and nadir points; an objective whose range there is degenerate (``range <= max(atol, rtol * scale)``,
scale = max(|ideal|, |nadir|)) is dropped (the front is then recomputed on the kept objectives, until
no more objectives drop). Kept objectives are mapped to ``z = (f - ideal) / (nadir - ideal)`` and the HV
reference point is 1.1 in every kept objective; HV is the volume dominated inside ``[0, 1.1]^k`` (its
maximum is ``1.1^k``).

Hypervolume (exact, or the seeded Monte Carlo estimate with its anytime curve) is
:mod:`puma_bench.indicators.hypervolume` (:class:`~puma_bench.indicators.hypervolume.HVEngine`). Bounding
its cost in six objectives (exact HV grows steeply with the number of points), the report uses

* ``exact`` when every non-dominated set of the section has at most ``exact_max`` points (default 100),
* ``mc`` otherwise: ``n_samples`` points uniform in ``[0, 1.1]^k``, shared by all runs of the section.

The archive at budget b is the archive rows with ``found_at <= b`` (then non-dominated). archive.parquet
keeps every row that ever entered the run's archive (evicted ones with ``dominated_at``), so this is
the archive the run held at b; for files holding only the final archive it is a lower bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import moocore
import numpy as np

from puma_bench.core import schema
from puma_bench.indicators.hypervolume import REFERENCE, HVCurve
from puma_bench.indicators.pareto import nondominated_mask


def nondominated_unique(F: np.ndarray) -> np.ndarray:
    """The non-dominated rows of ``F`` with exact duplicates removed, in ascending lexicographic order (as
    ``np.unique(F, axis=0)`` orders them: the report's sums over a front then run in that order)."""
    F = np.asarray(F, dtype=float)
    if len(F) == 0:
        return F.reshape(0, F.shape[1] if F.ndim == 2 else 0)
    # moocore drops the duplicates of a non-dominated row but its first, in the same pass: the rows np.unique and
    # then the filter would keep, found without sorting all of F (np.unique was half the cost)
    R = F[np.asarray(moocore.is_nondominated(F, keep_weakly=False), dtype=bool)]
    if (R == 0).any():   # -0.0 and 0.0 are one value to both; which copy is kept could differ: np.unique's way
        U = np.unique(F, axis=0)
        return U[nondominated_mask(U)]
    return R[np.lexsort(R.T[::-1])]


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
    kind: str = "pooled"         # pooled (ideal-nadir of the pooled front) | reference (the problem's) | log
    source: str = "pooled front's ideal and nadir, reference point 1.1"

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


def physical_normalisation(sets, reference, objective_names=None, source: str = "") -> Normalisation:
    """The problem's own scale: ``z = f / reference`` (IAE >= 0, so the ideal corner is 0), HV reference
    point 1 in every objective, so that HV is the dominated fraction of the box [0, reference] and only
    what beats the reference point on every objective adds to it. The pooled reference front (for
    IGD+) is the non-dominated set of every finite row of ``sets``, raw units."""
    ref = np.asarray(reference, dtype=float)
    sets = [np.asarray(S, dtype=float) for S in sets if len(S)]
    if not sets:
        raise ValueError("no finite objective vectors to normalise")
    P = np.vstack(sets)
    P = P[np.isfinite(P).all(1)]
    names = list(objective_names) if objective_names is not None else schema.objective_names(len(ref))
    front = nondominated_unique(P)
    norm = Normalisation(names, np.zeros_like(ref), ref, ref > 0, front, len(P), 0.0, 0.0, reference=1.0)
    norm.kind, norm.source = "reference", source
    return norm


class LogNormalisation(Normalisation):
    """:func:`pooled_normalisation` of log10(f): the pooled front's ideal and nadir in decades, so that a
    factor of two weighs the same at any IAE (one of the report's two other scales for HV)."""

    def transform(self, F: np.ndarray) -> np.ndarray:
        return super().transform(np.log10(np.maximum(np.asarray(F, dtype=float), LOG_FLOOR)))


LOG_FLOOR = 1e-12   # rad: IAE values below it are numerical zeros (a joint that does not move)


def log_normalisation(sets, objective_names=None) -> LogNormalisation:
    sets = [np.log10(np.maximum(np.asarray(S, dtype=float), LOG_FLOOR)) for S in sets if len(S)]
    n = pooled_normalisation(sets, objective_names)
    out = LogNormalisation(n.objective_names, n.ideal, n.nadir, n.kept, n.front, n.n_pooled, n.atol, n.rtol)
    out.kind, out.source = "log", "log10 of every objective, pooled front's ideal and nadir, reference point 1.1"
    return out


def best_sum(F: np.ndarray) -> float:
    """The best IAE sum of a set, rad: min over rows of sum_j f_j (NaN for an empty set)."""
    F = np.asarray(F, dtype=float)
    return float(F.sum(1).min()) if len(F) else float("nan")


def chebyshev(F: np.ndarray, ideal: np.ndarray) -> float:
    """The best Chebyshev point of a set from the problem's ideal, rad: min over rows of
    max_j (f_j - ideal_j), the largest per-joint IAE excess of the most balanced controller found."""
    F = np.asarray(F, dtype=float)
    return float((F - np.asarray(ideal, dtype=float)).max(1).min()) if len(F) else float("nan")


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


# --------------------------------------------------------------------------------------------- IGD+

def igd_plus(Z: np.ndarray, reference_front: np.ndarray, chunk_elems: int = 4_000_000) -> float:
    """IGD+ of ``Z`` w.r.t. ``reference_front`` (both normalised), moocore's igd_plus over reference chunks
    (IGD+ is a mean over the reference points, so the chunk means combine exactly by size; the chunks,
    sized for pymoo's former distance matrix, are kept so that the values stay the same bits)."""
    Z = np.asarray(Z, dtype=float)
    R = np.asarray(reference_front, dtype=float)
    if len(Z) == 0 or len(R) == 0:
        return float("nan")
    step = max(1, chunk_elems // max(1, len(Z) * Z.shape[1]))
    total = 0.0
    for i in range(0, len(R), step):
        part = R[i:i + step]
        total += float(moocore.igd_plus(Z, ref=part)) * len(part)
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
