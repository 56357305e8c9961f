"""How many seeds a study needs: power of the two-sided Wilcoxon rank-sum test for a given A12.

The effect is a normal location shift, the model under which Vargha and Delaney's A12 has a closed
form: X ~ N(delta, 1), Y ~ N(0, 1) gives A12 = P(X > Y) = Phi(delta / sqrt(2)), so
delta = sqrt(2) Phi^-1(A12). The rank sum's p-value depends on the ranks only, so the power is the
same for any strictly increasing transform of both samples (skewed HV values included).

:func:`rank_sum_power` estimates the power by simulation (``scipy.stats.mannwhitneyu``, asymptotic
p with tie and continuity correction, vectorised over the replicates); :func:`seeds_for_power`
finds the smallest n per group reaching a target power at ``alpha / m``, the threshold that the
smallest p of a Holm family of m tests must pass (Holm's first step is Bonferroni's).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats


def shift_for_a12(a12: float) -> float:
    """Location shift (in standard deviations) of two unit normals whose A12 is ``a12``."""
    if not 0.0 < a12 < 1.0:
        raise ValueError(f"a12 must lie in (0, 1), got {a12}")
    return math.sqrt(2.0) * float(stats.norm.ppf(a12))


def rank_sum_power(n: int, a12: float, alpha: float, *, reps: int = 4000, rng: np.random.Generator,
                   m: int | None = None) -> float:
    """Probability that the two-sided rank-sum test rejects at level ``alpha`` (divided by ``m``
    if given) with ``n`` runs per group and true effect ``a12``; Monte Carlo over ``reps`` pairs
    of samples drawn from ``rng`` (standard error <= 0.5 / sqrt(reps))."""
    if n < 2:
        raise ValueError(f"n must be >= 2, got {n}")
    level = alpha / (m or 1)
    d = shift_for_a12(a12)
    x = rng.standard_normal((reps, n)) + d
    y = rng.standard_normal((reps, n))
    p = stats.mannwhitneyu(x, y, alternative="two-sided", method="asymptotic", axis=1).pvalue
    return float(np.mean(p < level))


def seeds_for_power(a12: float = 0.71, power: float = 0.8, alpha: float = 0.05, m: int = 1, *,
                    n_min: int = 30, n_max: int = 400, reps: int = 4000, seed: int = 0) -> tuple[int, float]:
    """(smallest n >= ``n_min`` per group whose simulated power at ``alpha / m`` is >= ``power``,
    that power). Each n gets its own generator from ``seed`` (same inputs, same answer). The scan
    starts 6 below the normal approximation (:func:`normal_approx_n`), far below where the
    simulated power crosses the target, to save simulations."""
    start = max(n_min, int(normal_approx_n(a12, power, alpha, m)) - 6)
    for n in range(start, n_max + 1):
        pw = rank_sum_power(n, a12, alpha, m=m, reps=reps, rng=np.random.default_rng([seed, n]))
        if pw >= power:
            return n, pw
    raise ValueError(f"power {power} not reached with n <= {n_max} (a12={a12}, alpha={alpha}, m={m})")


def normal_approx_n(a12: float, power: float, alpha: float, m: int = 1) -> float:
    """Closed-form check: n per group of the two-sample z test, divided by the rank sum's
    asymptotic relative efficiency under normality (3/pi): 2 (z_{1-a/2m} + z_power)^2 / delta^2 / (3/pi)."""
    d = shift_for_a12(a12)
    z = stats.norm.ppf(1 - alpha / (2 * m)) + stats.norm.ppf(power)
    return 2.0 * z * z / (d * d) / (3.0 / math.pi)
