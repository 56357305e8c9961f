"""Random search (backend=random algorithm=random): uniform in the box, the MOEA's evaluation count (same
bits and refusals: the contract, tests/optimise/test_backend_contract.py)."""

import numpy as np

from puma_bench.core.paths import load_group
from puma_bench.optimise.backends import get_backend
from puma_bench.problem.interfaces import RunSpec
from puma_bench.problem.problem import batch_problem

PROBLEM = batch_problem("realistic", evaluator="pinocchio")


class Recorder:
    def __init__(self):
        self.gens = []

    def on_generation(self, gen):
        self.gens.append(gen)


def spec(seed=0, pop_size=6, n_gen=3, algorithm="random"):
    return RunSpec(algorithm=load_group("algorithm", algorithm), operators=load_group("operators", "sbx_pm"),
                   pop_size=pop_size, n_gen=n_gen, seed=seed)


def test_random_search_draws_uniformly_at_the_moea_budget():
    rec = Recorder()
    res = get_backend("random").run(PROBLEM, spec(), rec)
    assert res.n_evals == 6 * (3 + 1) and [g.n_evals for g in rec.gens] == [6, 12, 18, 24]
    assert [g.index for g in rec.gens] == [0, 1, 2, 3]
    X = np.vstack([g.new_X for g in rec.gens])
    # the draws are numpy's: default_rng(seed).random per generation, scaled to the box
    rng = np.random.default_rng(0)
    expect = np.vstack([PROBLEM.xl + (PROBLEM.xu - PROBLEM.xl) * rng.random((6, PROBLEM.n_var)) for _ in range(4)])
    np.testing.assert_array_equal(X, expect)
    assert np.all(X >= PROBLEM.xl) and np.all(X <= PROBLEM.xu)
    np.testing.assert_array_equal(res.X, rec.gens[-1].X)
    F, _ = PROBLEM.evaluate(res.X)
    np.testing.assert_allclose(res.F, F, rtol=0, atol=0)
