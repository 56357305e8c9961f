"""The validity check's measures with closed forms, each unit-tested on its own
(tests/checks/test_validity.py): which bound a gain lies on, where a sweep's minimum is, Pareto
dominance counts, relative change, the nominal loop's spectral radius, the non-dominated rows, the
problem's HV reference point (:mod:`puma_bench.checks.validity` uses them)."""

from __future__ import annotations

import moocore
import numpy as np

from puma_bench.model.scenario import Scenario
from puma_bench.model.stability import spectral_radius
from puma_bench.problem import problem


def hv_reference(sc: Scenario) -> np.ndarray:
    """The scenario's HV reference point, rad: ``problem.hv_reference(sc)`` where the suite has it
    (reference points resolved outside the Scenario), else the Scenario's own field."""
    fn = getattr(problem, "hv_reference", None)
    return np.asarray(fn(sc) if callable(fn) else sc.hv_reference, dtype=float)


def boundary_side(X, lower, upper, rtol: float) -> np.ndarray:
    """Per gain, -1 if within ``rtol`` x (upper - lower) of the lower bound, +1 of the upper, else 0."""
    X = np.asarray(X, dtype=float)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    tol = rtol * (upper - lower)
    side = np.zeros(X.shape, dtype=int)
    side[X <= lower + tol] = -1
    side[X >= upper - tol] = 1
    return side


def minimum_at_end(values) -> int:
    """-1 if the first value of a sweep is strictly below every other, +1 if the last is, else 0
    (a flat sweep has no minimum at a bound; flat objectives are the activity check's business)."""
    v = np.asarray(values, dtype=float)
    if len(v) < 2:
        return 0
    if v[0] < v[1:].min():
        return -1
    if v[-1] < v[:-1].min():
        return 1
    return 0


def dominated_counts(P, F) -> np.ndarray:
    """(len(P),) int: how many rows of ``F`` each row of ``P`` Pareto-dominates (minimisation:
    <= in every objective, < in one)."""
    P, F = np.atleast_2d(np.asarray(P, dtype=float)), np.atleast_2d(np.asarray(F, dtype=float))
    if P.size == 0 or F.size == 0:
        return np.zeros(len(P), dtype=int)
    le = (P[:, None, :] <= F[None, :, :]).all(2)
    lt = (P[:, None, :] < F[None, :, :]).any(2)
    return (le & lt).sum(1)


def relative_change(F, G) -> np.ndarray:
    """Per column, sum|G - F| / sum F (0 where both are 0, 1 where only F sums to 0)."""
    F, G = np.asarray(F, dtype=float), np.asarray(G, dtype=float)
    num, den = np.abs(G - F).sum(0), F.sum(0)
    out = np.where(num == 0, 0.0, 1.0)
    return np.divide(num, den, out=out, where=den > 0)


def nominal_radius(sc: Scenario, kp, kd):
    """Spectral radius of the nominal sampled-data loop per joint (puma_bench.model.stability: double
    integrator, ZOH, the scenario's delay and velocity estimate) for gains kp, kd (broadcast), or
    None when the scenario is not a sampled-data loop. A diagnostic, not a verdict: >= 1 means the
    nominal loop is unstable, which a 1 s horizon with saturated torques may not show as divergence."""
    if sc.control != "zoh":
        return None
    return spectral_radius(np.asarray(kp, float), np.asarray(kd, float), sc.dt,
                           int(getattr(sc, "delay_periods", 0)), str(getattr(sc, "velocity", "measured")))


def nondominated(F) -> np.ndarray:
    """(N,) bool: non-dominated rows, one of each set of duplicates kept (moocore)."""
    F = np.asarray(F, dtype=float)
    return np.asarray(moocore.is_nondominated(F), dtype=bool) if len(F) else np.zeros(0, bool)
