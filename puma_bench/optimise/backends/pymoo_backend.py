"""pymoo back end: NSGA-II, NSGA-III, MOEA/D, SMS-EMOA and AGE-MOEA with our operator families.

The tuning problem is a batched pymoo ``Problem`` (:class:`PymooProblem`); every offspring
population goes through one call of the batched evaluator. The observer is fed from a pymoo
``Callback``; the solutions evaluated since the last report are collected by the problem itself,
so that the archive sees every evaluation (MOEA/D evaluates one offspring at a time).
"""

from __future__ import annotations

import importlib
import time

import numpy as np
from pymoo.core.callback import Callback
from pymoo.core.problem import Problem
from pymoo.operators.sampling.rnd import FloatRandomSampling
from pymoo.util.ref_dirs import get_reference_directions

from puma_bench.indicators.pareto import nondominated_mask
from puma_bench.optimise.operators import make_pymoo_operators

from .base import BatchProblem, Generation, Observer, RunResult, RunSpec, TimedEvaluation, check_algorithm

# where each algorithm's class lives, imported by build() for the one a run uses: pymoo's AGE-MOEA
# module alone costs more to import (it compiles numba functions) than NSGA-II's whole run overhead
_CLASSES = {"nsga2": ("pymoo.algorithms.moo.nsga2", "NSGA2"), "nsga3": ("pymoo.algorithms.moo.nsga3", "NSGA3"),
            "moead": ("pymoo.algorithms.moo.moead", "MOEAD"), "smsemoa": ("pymoo.algorithms.moo.sms", "SMSEMOA"),
            "agemoea": ("pymoo.algorithms.moo.age", "AGEMOEA")}


def _algorithm_class(name: str):
    module, cls = _CLASSES[name]
    return getattr(importlib.import_module(module), cls)

ALGORITHMS = ("nsga2", "nsga3", "moead", "smsemoa", "agemoea")
# the settings each algorithm reads from conf/algorithm/<name>.yaml (their values live only there)
SETTINGS = {"nsga2": ("eliminate_duplicates",), "nsga3": ("eliminate_duplicates", "ref_dirs"),
            "moead": ("n_neighbors", "prob_neighbor_mating", "ref_dirs"), "smsemoa": ("eliminate_duplicates",),
            "agemoea": ("eliminate_duplicates",)}


class PymooProblem(Problem):
    """The tuning problem for pymoo: one batched evaluation per call; remembers what it evaluated."""

    def __init__(self, problem: BatchProblem):
        super().__init__(n_var=problem.n_var, n_obj=problem.n_obj, xl=problem.xl, xu=problem.xu)
        self.timed = TimedEvaluation(problem.evaluate)
        self._new: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def _evaluate(self, X, out, *args, **kwargs):
        F, diverged = self.timed(X)
        out["F"] = F
        out["diverged"] = diverged
        self._new.append((np.array(X, copy=True), F, diverged))

    def drain(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Solutions evaluated since the last drain, as (X, F, diverged)."""
        X, F, D = (np.concatenate(parts) for parts in zip(*self._new)) if self._new else (
            np.empty((0, self.n_var)), np.empty((0, self.n_obj)), np.empty(0, bool))
        self._new = []
        return X, F, D


def _ref_dirs(cfg, n_obj: int, pop_size: int) -> np.ndarray:
    method = cfg["method"]
    if method == "energy":
        return get_reference_directions("energy", n_obj, pop_size, seed=int(cfg["seed"]))
    if method != "das-dennis":
        raise ValueError(f"algorithm.ref_dirs.method must be one of das-dennis, energy; got {method!r}")
    p = cfg["n_partitions"]
    if p is None:  # the largest simplex lattice with at most pop_size directions
        p = 1
        while len(get_reference_directions("das-dennis", n_obj, n_partitions=p + 1)) <= pop_size:
            p += 1
    return get_reference_directions("das-dennis", n_obj, n_partitions=int(p))


class _Report(Callback):
    def __init__(self, problem: PymooProblem, observer: Observer | None, start: float):
        super().__init__()
        self.problem, self.observer, self.start = problem, observer, start

    def notify(self, algorithm):
        X_new, F_new, D_new = self.problem.drain()
        if self.observer is None:
            return
        pop = algorithm.pop
        self.observer.on_generation(Generation(
            index=algorithm.n_gen - 1,
            n_evals=self.problem.timed.n_evals,
            X=pop.get("X"), F=pop.get("F"), diverged=pop.get("diverged").astype(bool),
            new_X=X_new, new_F=F_new, new_diverged=D_new.astype(bool),
            wall_time=time.perf_counter() - self.start,
            eval_time=self.problem.timed.seconds,
        ))


class PymooBackend:
    name = "pymoo"

    def check(self, problem: BatchProblem, spec: RunSpec) -> None:
        name = check_algorithm(self.name, spec, ALGORITHMS)
        missing = [k for k in SETTINGS[name] if k not in spec.algorithm]
        if missing:
            raise ValueError(f"algorithm={name} needs the setting(s) {', '.join(f'algorithm.{k}' for k in missing)} "
                             f"(see conf/algorithm/{name}.yaml)")
        ref = spec.algorithm.get("ref_dirs")
        if ref is not None and not all(k in ref for k in ("method", "n_partitions", "seed")):
            raise ValueError(f"algorithm.ref_dirs needs method, n_partitions and seed, got {dict(ref)!r}")
        if spec.pop_size < 2:
            raise ValueError(f"pop_size must be >= 2, got {spec.pop_size}")
        if name in ("nsga3", "moead") and spec.pop_size < problem.n_obj:
            raise ValueError(f"algorithm={name} needs pop_size >= n_obj = {problem.n_obj} (one reference "
                             f"direction per objective at least), got pop_size={spec.pop_size}")
        if name == "moead" and spec.pop_size < 3:
            raise ValueError("algorithm=moead needs pop_size >= 3 (two neighbours to mate)")

    def build(self, problem: BatchProblem, spec: RunSpec):
        """The configured pymoo algorithm object."""
        self.check(problem, spec)
        cfg = spec.algorithm
        crossover, mutation = make_pymoo_operators(spec.operators, problem.n_var)
        common = dict(sampling=FloatRandomSampling(), crossover=crossover, mutation=mutation)
        name = cfg["name"]
        algorithm = _algorithm_class(name)
        if name == "moead":   # steady state: no duplicate elimination to set
            ref = _ref_dirs(cfg["ref_dirs"], problem.n_obj, spec.pop_size)
            return algorithm(ref_dirs=ref, n_neighbors=min(int(cfg["n_neighbors"]), len(ref)),
                             prob_neighbor_mating=float(cfg["prob_neighbor_mating"]), **common)
        dup = bool(cfg["eliminate_duplicates"])
        if name == "nsga3":
            ref = _ref_dirs(cfg["ref_dirs"], problem.n_obj, spec.pop_size)
            return algorithm(ref_dirs=ref, pop_size=spec.pop_size, eliminate_duplicates=dup, **common)
        return algorithm(pop_size=spec.pop_size, eliminate_duplicates=dup, **common)   # nsga2, smsemoa, agemoea

    def run(self, problem: BatchProblem, spec: RunSpec, observer: Observer | None = None) -> RunResult:
        algorithm = self.build(problem, spec)
        pproblem = PymooProblem(problem)
        start = time.perf_counter()
        # pymoo counts the initial population as generation 1: n_gen generations after it = n_gen + 1
        algorithm.setup(pproblem, termination=("n_gen", spec.n_gen + 1), seed=spec.seed,
                        callback=_Report(pproblem, observer, start), verbose=False)
        while algorithm.has_next():
            algorithm.next()
        pop = algorithm.pop
        F = pop.get("F")
        return RunResult(
            X=pop.get("X"), F=F, diverged=pop.get("diverged").astype(bool), nondominated=nondominated_mask(F),
            n_evals=pproblem.timed.n_evals, wall_time=time.perf_counter() - start, eval_time=pproblem.timed.seconds,
        )
