"""The back-end interface: how an MOEA library runs our problem and reports to us.

A back end gets the problem (batched evaluation, bounds, n_obj), an algorithm spec, operator
specs, population size, generations and a seed; it runs and calls ``observer.on_generation`` once
for the initial population (index 0) and once after every generation, then returns a
:class:`RunResult`. The problem, the run, the trackers and the reports never import a back end's
library (pymoo's HV and IGD+ indicators aside, which the suite uses as indicators for every back
end); the operators are pymoo operators and also offer numpy cores that the DEAP back end wraps.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

# the shared types live in the problem layer; named here too because they are the back ends' interface
from puma_bench.problem.interfaces import BatchProblem, Generation, Observer, RunResult, RunSpec  # noqa: F401


class Backend(Protocol):
    name: str

    def check(self, problem: BatchProblem, spec: RunSpec) -> None:
        """Raise ValueError, naming the setting and what is allowed, for a combination it cannot run."""

    def run(self, problem: BatchProblem, spec: RunSpec, observer: Observer | None = None) -> RunResult: ...


def check_algorithm(backend: str, spec: RunSpec, algorithms, hint: str = "") -> str:
    """The spec's algorithm name, or ValueError naming the ones ``backend`` runs (``hint``: where the
    others are)."""
    name = spec.algorithm.get("name")
    if name not in algorithms:
        raise ValueError(f"algorithm={name!r} is not available in backend={backend}; allowed: "
                         f"{', '.join(algorithms)}" + (f" ({hint})" if hint else ""))
    return name


class TimedEvaluation:
    """Wraps a BatchProblem.evaluate to count evaluations and time spent evaluating."""

    def __init__(self, evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]):
        self._evaluate = evaluate
        self._clock = time.perf_counter
        self.n_evals = 0
        self.seconds = 0.0

    def __call__(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t0 = self._clock()
        F, diverged = self._evaluate(X)
        self.seconds += self._clock() - t0
        self.n_evals += len(X)
        return F, diverged
