"""Hypervolume, exact and approximate: the package's one home for it (minimisation).

Exact HV is moocore's ``hypervolume``; approximate HV is moocore's ``hv_approx`` or a seeded Monte Carlo
estimate with its binomial standard error.

* :func:`hypervolume`: exact HV of raw objective vectors, normalised as (F - ideal) / (reference - ideal),
  reference point 1: the dominated fraction of the box [ideal, reference] (in [0, 1]). The run's
  per-generation HV, the study's baselines.
* :func:`exact_hv`: exact HV of normalised points up to the point (reference, ..., reference), ``REFERENCE``
  = 1.1 by default (the report's common normalisation, :mod:`puma_bench.report.indicators`).
* :func:`unit_hypervolume`: HV of normalised points, reference point 1: exact up to ``exact_max``
  non-dominated points, else ``moocore.hv_approx`` (Rphi-FWE+, deterministic). The validity check.
* :class:`MonteCarloHV`: the run's archive HV, incremental: points drawn once, uniform in [0, 1]^n,
  marked as dominated when a new archive member dominates them.
* :class:`HVEngine` / :class:`HVCurve`: the report's HV of normalised sets, exact or Monte Carlo, as a
  function of the evaluation budget (anytime curves, ECDF targets). Monte Carlo: ``n_samples`` points
  drawn uniformly in ``[0, reference]^k`` (one sample set per section, shared by all runs -- common
  random numbers, so the differences between runs carry much less noise than each estimate), HV =
  reference^k x (fraction dominated). For each sample the kernel finds the *first* archive row (in
  ``found_at`` order) dominating it, which gives the archive's HV at every evaluation budget from one
  pass.

The two Monte Carlo estimators are kept beside ``moocore.hv_approx``: the archive's is incremental
(each generation marks only the points its newcomers dominate: milliseconds per generation, where exact
HV of an archive of thousands of points in six objectives costs seconds to minutes per call), and the
report's gives the HV at every budget from one pass; moocore offers neither. Both use the package's
dominance kernel (:mod:`puma_bench.indicators.dominance`), imported on their first use: numba is not
imported with this module (the validity check and the study's sweeper use the exact parts only).
"""

from __future__ import annotations

from dataclasses import dataclass

import moocore
import numpy as np

from .pareto import nondominated_mask

# The report's HV reference point in normalised coordinates: 1.1 in every kept objective.
REFERENCE = 1.1


# ------------------------------------------------------------------------------------------- exact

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
    return float(moocore.hypervolume(Z, ref=np.ones(Z.shape[1])))


def exact_hv(Z: np.ndarray, reference: float = REFERENCE) -> float:
    """Exact HV of normalised points ``Z`` w.r.t. the point (reference, ..., reference)."""
    Z = np.asarray(Z, dtype=float)
    if len(Z) == 0:
        return 0.0
    k = Z.shape[1]
    return hypervolume(Z, np.full(k, reference)) * reference ** k


# ------------------------------------------------------------------------------ exact or approximate

def unit_hypervolume(Z, exact_max: int, approx_samples: int) -> tuple[float, str]:
    """HV of normalised objectives ``Z`` (reference point 1 in every objective) and how it was
    computed: exact (moocore.hypervolume) up to ``exact_max`` non-dominated points, else
    moocore.hv_approx (Rphi-FWE+, deterministic). Rows not strictly inside [0, 1) add nothing."""
    Z = np.asarray(Z, dtype=float)
    Z = Z[np.isfinite(Z).all(1) & (Z < 1.0).all(1)] if Z.size else Z.reshape(0, 1)
    if len(Z) == 0:
        return 0.0, "exact"
    Z = Z[moocore.is_nondominated(Z)]
    ref = np.ones(Z.shape[1])
    if len(Z) <= exact_max:
        return float(moocore.hypervolume(Z, ref=ref)), "exact"
    return (float(moocore.hv_approx(Z, ref=ref, nsamples=approx_samples, method="Rphi-FWE+")),
            f"hv_approx Rphi-FWE+ {approx_samples}")


# ------------------------------------------------------------------------------------- Monte Carlo

def standard_error(p, n_samples: int):
    """Binomial standard error of a dominated fraction ``p`` estimated from ``n_samples`` points."""
    return np.sqrt(p * (1 - p) / n_samples)


class MonteCarloHV:
    """Incremental Monte Carlo HV in the normalised box [0, 1]^n: ``n_samples`` points drawn once,
    uniformly (from the generator passed in), each marked once some point added dominates it.

    The dominated region only grows when points are added (the archive's: the region dominated by
    every solution ever evaluated), so each call tests only the points not yet dominated. ``hv`` is
    the dominated fraction, ``hv_se`` its binomial standard error."""

    def __init__(self, n_obj: int, rng: np.random.Generator, n_samples: int):
        self._n = int(n_samples)
        # the samples not yet dominated, in draw order, kept as one array: each generation tests them as they
        # are and rebuilds the array only when some are dominated (an index of the open ones, gathered every
        # generation, was a third of the update)
        self._open = rng.random((self._n, n_obj))

    @property
    def hv(self) -> float:
        return float(1.0 - len(self._open) / self._n)

    @property
    def hv_se(self) -> float:
        return float(standard_error(self.hv, self._n))

    def add(self, Z: np.ndarray) -> None:
        """Mark the points that rows of ``Z`` (normalised; rows not inside [0, 1) add nothing) dominate."""
        from .dominance import weakly_dominated

        hit = weakly_dominated(Z[(Z < 1).all(1)], self._open)
        if hit.any():
            self._open = self._open[~hit]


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
        return float(self.volume * standard_error(p, self.n_samples))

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
    """HV of normalised sets for one report section, exact or Monte Carlo (see the module docstring)."""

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

    def curve(self, Z: np.ndarray, found_at: np.ndarray, budgets=None) -> HVCurve:
        """The archive's HV by budget. Exact: at every distinct ``found_at`` (a generation's end), or, given
        ``budgets``, only at those and at the last ``found_at`` (exact HV in six objectives costs up to
        0.2 s per call: a report asks for its budgets and a figure's grid, not every generation);
        between steps the curve holds the step before. Monte Carlo: every budget from one pass."""
        Z = np.asarray(Z, dtype=float)
        found_at = np.asarray(found_at, dtype=np.int64)
        inside = (Z < self.reference).all(1) if len(Z) else np.zeros(0, bool)
        Z, found_at = Z[inside], found_at[inside]
        order = np.argsort(found_at, kind="stable")
        Z, found_at = Z[order], found_at[order]
        if self.method == "exact":
            steps = np.unique(found_at)
            if budgets is not None and len(steps):
                b = np.asarray(budgets, dtype=np.int64)
                steps = np.unique(np.r_[b[(b >= steps[0]) & (b < steps[-1])], steps[-1]])
            values = np.array([exact_hv(Z[found_at <= b], self.reference) for b in steps])
            values = np.maximum.accumulate(values) if len(values) else values
            return HVCurve("exact", steps=steps, values=values)
        if len(Z):
            from .dominance import first_dominators

            idx = first_dominators(Z, self.samples, parallel=True)
            times = np.sort(found_at[idx[idx >= 0]])
        else:
            times = np.zeros(0, np.int64)
        return HVCurve("mc", times=times, n_samples=self.n_samples, volume=self.volume)

    def value(self, Z: np.ndarray) -> tuple[float, float]:
        """(HV, standard error) of one set. Monte Carlo: the samples some point dominates (any point: no
        order to keep), the same curve as :meth:`curve` with every point found at 0."""
        if self.method == "exact":
            c = self.curve(Z, np.zeros(len(Z), np.int64))
            return c.final, c.se_at(np.inf)
        from .dominance import weakly_dominated

        Z = np.asarray(Z, dtype=float)
        Z = Z[(Z < self.reference).all(1)] if len(Z) else Z
        hit = int(weakly_dominated(Z, self.samples, parallel=True).sum()) if len(Z) else 0
        c = HVCurve("mc", times=np.zeros(hit, np.int64), n_samples=self.n_samples, volume=self.volume)
        return c.final, c.se_at(np.inf)


def choose_method(set_sizes, requested: str = "auto", exact_max: int = 100) -> str:
    """``exact`` if every set has at most ``exact_max`` points, else ``mc`` (unless one is requested)."""
    if requested != "auto":
        return requested
    return "exact" if max(set_sizes, default=0) <= exact_max else "mc"
