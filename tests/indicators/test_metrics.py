"""Indicators: hypervolume on hand-computable cases, the archive against brute force at every
budget, its Monte Carlo HV against the exact one, the best compromise."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from puma_bench.indicators import dominance
from puma_bench.indicators.dominance import first_dominators, weakly_dominated
from puma_bench.indicators.hypervolume import HVEngine, hypervolume
from puma_bench.indicators.metrics import Archive, best_compromise
from puma_bench.indicators.pareto import nondominated_mask, nondominated_ranks


def test_hypervolume_of_hand_computable_sets():
    ref = np.array([1.0, 1.0])
    assert hypervolume(np.array([[0.5, 0.5]]), ref) == pytest.approx(0.25)
    # two points: 0.6*0.2 + 0.2*0.6 - 0.2*0.2 ... union of [0.4,1]x[0.8,1] and [0.8,1]x[0.4,1]
    assert hypervolume(np.array([[0.4, 0.8], [0.8, 0.4]]), ref) == pytest.approx(0.6 * 0.2 + 0.2 * 0.6 - 0.2 * 0.2)
    # normalisation by the reference point, points beyond it contribute nothing, never an error
    assert hypervolume(np.array([[1.0, 2.0], [3.0, 0.5]]), np.array([2.0, 4.0])) == pytest.approx(0.5 * 0.5)
    assert hypervolume(np.array([[5.0, 5.0]]), ref) == 0.0
    assert hypervolume(np.empty((0, 2)), ref) == 0.0
    assert hypervolume(np.array([[np.nan, 0.1], [0.5, 0.5]]), ref) == pytest.approx(0.25)
    # 3-D: a cube corner
    assert hypervolume(np.array([[0.5, 0.5, 0.5]]), np.ones(3)) == pytest.approx(0.125)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 12), st.just(3)), elements=st.integers(0, 4).map(float)),
       arrays(np.float64, st.tuples(st.integers(1, 12), st.just(3)), elements=st.integers(0, 4).map(float)))
def test_compiled_weak_dominance_equals_the_definition(A, B):
    """The definition, on small integer grids (ties and duplicates everywhere), serial and over every core, and
    the first-dominator kernel (which scans A in order) agrees."""
    expected = np.array([any(np.all(a <= b) for a in A) for b in B])
    np.testing.assert_array_equal(weakly_dominated(A, B), expected)
    np.testing.assert_array_equal(weakly_dominated(A, B, parallel=True), expected)
    np.testing.assert_array_equal(first_dominators(A, B) >= 0, expected)


@pytest.mark.parametrize("block", [dominance._BLOCK, 37])
def test_bitset_weak_dominance_equals_the_definition(monkeypatch, block):
    """The parallel test's bitsets, on sets larger than the rows it first tries one by one (several 64-row
    words, a partial last word, A cut into blocks of 37 rows): integer grids (ties, duplicates) and fronts of
    continuous points, as the report's samples meet them, against the definition."""
    monkeypatch.setattr(dominance, "_BLOCK", block)
    rng = np.random.default_rng(5)
    for n, k in [(dominance._SCAN + 1, 2), (64, 6), (65, 6), (300, 6), (1000, 4)]:
        grid = rng.integers(1, 6, (n, k)).astype(float), rng.integers(0, 7, (4000, k)).astype(float)
        X = rng.random((n, k))
        front = X / X.sum(1, keepdims=True), rng.uniform(0, 1.1, (4000, k)) ** 3
        for A, B in (grid, front):
            expected = (A[None, :, :] <= B[:, None, :]).all(2).any(1)
            assert 0 < expected.mean() < 1
            np.testing.assert_array_equal(weakly_dominated(A, B, parallel=True), expected)
            np.testing.assert_array_equal(weakly_dominated(A, B), expected)


def test_monte_carlo_value_of_a_set_is_its_curve_at_the_end():
    """HVEngine.value (any dominating point) gives the very bits of the curve with every point found at 0
    (the first dominating point, in order), on fronts of the report's size and in six objectives."""
    rng = np.random.default_rng(3)
    engine = HVEngine(6, "mc", 2 ** 14, seed=1)
    for n in (0, 1, 7, 300):
        Z = rng.uniform(0, 1.2, size=(n, 6))
        Z[: n // 3] = np.round(Z[: n // 3], 1)   # ties with one another
        curve = engine.curve(Z, np.zeros(n, np.int64))
        assert engine.value(Z) == (curve.final, curve.se_at(np.inf))


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 40), st.integers(2, 6)), elements=st.integers(0, 4).map(float)))
def test_moocore_ranks_equal_pymoo_nondominated_sorting(F):
    """pareto.nondominated_ranks (moocore) is pymoo's fast non-dominated sort, ties included."""
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    _, rank = NonDominatedSorting().do(F, return_rank=True)
    np.testing.assert_array_equal(nondominated_ranks(F), rank)
    np.testing.assert_array_equal(nondominated_mask(F), np.asarray(rank) == 0)


def brute_force_archive(F, diverged, budget):
    """{objective vector: evaluation number of its first copy} of the non-dominated, non-diverged
    solutions among the first ``budget`` evaluations."""
    idx = np.flatnonzero(~diverged[:budget])
    nd = idx[nondominated_mask(F[idx])]
    out = {}
    for i in nd:
        out.setdefault(tuple(F[i]), i + 1)
    return out


def test_archive_equals_brute_force_at_every_budget():
    rng = np.random.default_rng(3)
    archive = Archive(2, 3, np.full(3, 2.0), np.random.default_rng(1), mc_samples=1 << 12)
    Fs, Ds = [], []
    for g in range(15):
        F = np.round(rng.random((20, 3)) * (1 - g / 20) + 0.1, 2)   # rounding makes ties and duplicates
        F[rng.random(20) < 0.1] = F[0]
        D = rng.random(20) < 0.1
        archive.add(F[:, :2], F, D, 20 * g)
        Fs.append(F)
        Ds.append(D)
    F, D = np.vstack(Fs), np.concatenate(Ds)
    rows_F = np.vstack([archive.F, archive.evicted_F])
    found = np.concatenate([archive.found_at, archive.evicted_found_at])
    gone = np.concatenate([np.zeros(len(archive), dtype=int), archive.evicted_at])
    assert len(archive.evicted_F) > 0
    for budget in (1, 20, 55, 100, 201, 300):
        held = (found <= budget) & ((gone == 0) | (gone > budget))
        assert {tuple(f): int(t) for f, t in zip(rows_F[held], found[held])} == brute_force_archive(F, D, budget)
    assert np.all(gone[gone > 0] > found[gone > 0])


def test_archive_monte_carlo_hv_matches_exact_hv_within_its_standard_error():
    rng = np.random.default_rng(5)
    ref = np.full(4, 1.0)
    archive = Archive(1, 4, ref, np.random.default_rng(9), mc_samples=1 << 16)
    allF = []
    for g in range(10):
        F = rng.random((30, 4)) * 0.8 + 0.1
        archive.add(F[:, :1], F, np.zeros(30, bool), 30 * g)
        allF.append(F)
    exact = hypervolume(np.vstack(allF), ref)
    assert abs(archive.hv - exact) < 4 * archive.hv_se
    assert 0 < archive.hv_se < 0.01


def test_best_compromise_is_the_nondominated_point_nearest_the_ideal():
    F = np.array([[0.0, 10.0], [10.0, 0.0], [4.0, 4.0], [6.0, 6.0], [5.0, 5.0]])
    assert best_compromise(F) == 2                # (6,6) and (5,5) are dominated by (4,4)
    F = np.array([[1.0, 1.0, 7.0], [2.0, 0.5, 7.0], [0.5, 3.0, 7.0]])  # third objective degenerate: ignored
    assert best_compromise(F) == 0
