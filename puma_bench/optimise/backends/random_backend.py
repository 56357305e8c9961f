"""Random search, the trivial baseline: ``backend=random algorithm=random``.

Generation 0 and each of the ``n_gen`` generations draw ``pop_size`` gain vectors uniformly in the
box [xl, xu] (independently per variable, from ``numpy.random.default_rng(seed)``), so a run spends
exactly the evaluations of an MOEA run with the same pop_size and n_gen, pop_size (n_gen + 1), and
goes through the same observer, archive, indicators and results files. Its "population" is the
last batch drawn (the operators are not used).
"""

from __future__ import annotations

import time

import numpy as np

from puma_bench.indicators.pareto import nondominated_mask
from puma_bench.problem.interfaces import BatchProblem, Generation, Observer, RunResult, RunSpec

from .base import TimedEvaluation, check_algorithm

ALGORITHMS = ("random",)


class RandomBackend:
    name = "random"

    def check(self, problem: BatchProblem, spec: RunSpec) -> None:
        check_algorithm(self.name, spec, ALGORITHMS)
        if spec.pop_size < 1:
            raise ValueError(f"pop_size must be >= 1, got {spec.pop_size}")

    def run(self, problem: BatchProblem, spec: RunSpec, observer: Observer | None = None) -> RunResult:
        self.check(problem, spec)
        rng = np.random.default_rng(spec.seed)
        timed = TimedEvaluation(problem.evaluate)
        xl, xu = np.asarray(problem.xl, float), np.asarray(problem.xu, float)
        start = time.perf_counter()
        X = F = D = None
        for g in range(spec.n_gen + 1):
            X = xl + (xu - xl) * rng.random((spec.pop_size, problem.n_var))
            F, D = timed(X)
            D = np.asarray(D, bool)
            if observer is not None:
                observer.on_generation(Generation(
                    index=g, n_evals=timed.n_evals, X=X, F=F, diverged=D, new_X=X, new_F=F, new_diverged=D,
                    wall_time=time.perf_counter() - start, eval_time=timed.seconds))
        return RunResult(X=X, F=F, diverged=D, nondominated=nondominated_mask(F), n_evals=timed.n_evals,
                         wall_time=time.perf_counter() - start, eval_time=timed.seconds)
