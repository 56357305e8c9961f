"""DEAP back end: Deb's NSGA-II as in DEAP's own NSGA-II example, with either operator family.

Loop (DEAP ``examples/ga/nsga2.py``): ``selNSGA2`` to assign crowding distances, then per generation
``selTournamentDCD`` (dominance + crowding binary tournament, each individual twice), pairwise
crossover with probability ``crossover.prob``, mutation of every offspring, one batched evaluation
of all offspring, ``selNSGA2`` over parents + offspring.

Differences from pymoo's NSGA-II, both faithful to Deb et al. 2002 in different details:
- mating selection: DEAP's ``selTournamentDCD`` compares by Pareto dominance and crowding on two
  random permutations; pymoo's binary tournament compares by rank and crowding on random pairs;
- SBX: DEAP's ``cxSimulatedBinaryBounded`` exchanges each variable with probability 0.5 (fixed) and
  does not swap the two children; pymoo's ``SBX`` has ``prob_var`` (0.5 here) and swaps them with
  probability 0.5 -- the same distribution of offspring pairs;
- initial population: uniform in the box in both; drawn from each back end's own generator.

DEAP's tools draw from the ``random`` module; for reproducibility they are pointed, for the length
of a run only, at a ``random.Random(seed)`` owned by the run (no global state is seeded or left). The
pointer is per thread (:class:`_ThreadRandom`), so runs batched across seeds in threads of one process
(:mod:`puma_bench.run.lockstep`) each draw from their own generator.
"""

from __future__ import annotations

import contextlib
import random
import threading
import time

import numpy as np
from deap import base, creator, tools
from deap.tools import crossover as deap_crossover
from deap.tools import emo as deap_emo
from deap.tools import mutation as deap_mutation

from puma_bench.indicators.pareto import nondominated_mask
from puma_bench.optimise.operators import make_numpy_operators, resolve_config

from .base import BatchProblem, Generation, Observer, RunResult, RunSpec, TimedEvaluation, check_algorithm

ALGORITHMS = ("nsga2",)


class _ThreadRandom:
    """Stands for the ``random`` module in DEAP's operator modules: each attribute (``random``, ``sample``,
    ``gauss`` ...) is the current thread's generator's, or the module's own outside a run."""

    def __init__(self):
        self._local = threading.local()

    def __getattr__(self, name: str):
        return getattr(getattr(self._local, "rng", None) or random, name)


_RANDOM = _ThreadRandom()
_MODULES = (deap_crossover, deap_mutation, deap_emo)


@contextlib.contextmanager
def _deap_random(rng: random.Random):
    """Make DEAP's operator modules draw from ``rng`` in this thread instead of the global ``random`` module."""
    for m in _MODULES:   # once per process, and idempotent: the stand-in stays, as ``random`` outside a run
        if m.random is not _RANDOM:
            m.random = _RANDOM
    saved = getattr(_RANDOM._local, "rng", None)
    _RANDOM._local.rng = rng
    try:
        yield
    finally:
        _RANDOM._local.rng = saved


def _individual_class(n_obj: int):
    fitness, individual = f"FitnessMin{n_obj}", f"PumaIndividual{n_obj}"
    if not hasattr(creator, fitness):
        creator.create(fitness, base.Fitness, weights=(-1.0,) * n_obj)
    if not hasattr(creator, individual):
        creator.create(individual, list, fitness=getattr(creator, fitness), diverged=False)
    return getattr(creator, individual)


class DeapBackend:
    name = "deap"

    def check(self, problem: BatchProblem, spec: RunSpec) -> None:
        check_algorithm(self.name, spec, ALGORITHMS, "use backend=pymoo for nsga3, moead, smsemoa, agemoea")
        if spec.pop_size < 4 or spec.pop_size % 4:
            raise ValueError(f"backend=deap needs pop_size a multiple of 4 and >= 4 (selTournamentDCD), "
                             f"got pop_size={spec.pop_size}; use backend=pymoo for other sizes")
        ops = resolve_config(spec.operators, problem.n_var)
        nd = spec.options.get("nondominated_sort", "log")
        if nd not in ("log", "standard"):
            raise ValueError(f"backend.nondominated_sort must be one of log, standard; got {nd!r}")
        if ops["crossover"]["type"] == "sbx" and ops["crossover"]["prob_var"] != 0.5:
            raise ValueError("backend=deap: DEAP's cxSimulatedBinaryBounded exchanges each variable with "
                             "probability 0.5; operators.crossover.prob_var must be 0.5")
        if (ops["crossover"]["type"] == "sbx") != (ops["mutation"]["type"] == "polynomial"):
            raise ValueError("backend=deap runs sbx with polynomial mutation (DEAP's operators) or the real-valued "
                             "family (ours); operators.crossover.type and operators.mutation.type must match")

    def run(self, problem: BatchProblem, spec: RunSpec, observer: Observer | None = None) -> RunResult:
        self.check(problem, spec)
        Individual = _individual_class(problem.n_obj)
        N, n = spec.pop_size, problem.n_var
        xl, xu = np.asarray(problem.xl, float), np.asarray(problem.xu, float)
        ops = resolve_config(spec.operators, n)
        nd = spec.options.get("nondominated_sort", "log")
        np_rng = np.random.default_rng(spec.seed)
        py_rng = random.Random(spec.seed)
        timed = TimedEvaluation(problem.evaluate)
        start = time.perf_counter()
        p_cross = float(ops["crossover"]["prob"])
        if ops["crossover"]["type"] == "sbx":
            eta_c = float(ops["crossover"]["eta"])
            eta_m = float(ops["mutation"]["eta"])
            indpb = ops["mutation"]["prob_var"]
            vary = None
        else:
            cross, mutate = make_numpy_operators(ops, xl, xu, apply_crossover_prob=False)

            def vary(P: np.ndarray) -> np.ndarray:
                P1, P2 = P[0::2], P[1::2]
                mated = np_rng.random(len(P1)) < p_cross
                C1, C2 = cross(P1, P2, np_rng)
                C = P.copy()
                C[0::2][mated], C[1::2][mated] = C1[mated], C2[mated]
                return mutate(C, np_rng)

        def evaluate(pop):
            X = np.array(pop, dtype=float)
            F, diverged = timed(X)
            for ind, f, d in zip(pop, F, diverged):
                ind.fitness.values = tuple(f)
                ind.diverged = bool(d)
            return X, F, diverged

        def report(index, pop, new):
            if observer is None:
                return
            X = np.array(pop, dtype=float)
            observer.on_generation(Generation(
                index=index, n_evals=timed.n_evals, X=X, F=np.array([i.fitness.values for i in pop]),
                diverged=np.array([i.diverged for i in pop]), new_X=new[0], new_F=new[1],
                new_diverged=np.asarray(new[2], bool), wall_time=time.perf_counter() - start,
                eval_time=timed.seconds,
            ))

        with _deap_random(py_rng):
            pop = [Individual(x) for x in np_rng.uniform(xl, xu, (N, n))]
            new = evaluate(pop)
            pop = tools.selNSGA2(pop, N, nd=nd)    # assigns the crowding distances used by DCD
            report(0, pop, new)
            for g in range(1, spec.n_gen + 1):
                parents = tools.selTournamentDCD(pop, N)
                if vary is None:
                    offspring = [Individual(list(p)) for p in parents]
                    for a, b in zip(offspring[::2], offspring[1::2]):
                        if py_rng.random() <= p_cross:
                            tools.cxSimulatedBinaryBounded(a, b, eta_c, list(xl), list(xu))
                        tools.mutPolynomialBounded(a, eta_m, list(xl), list(xu), indpb)
                        tools.mutPolynomialBounded(b, eta_m, list(xl), list(xu), indpb)
                else:
                    offspring = [Individual(x) for x in vary(np.array(parents, dtype=float))]
                new = evaluate(offspring)
                pop = tools.selNSGA2(pop + offspring, N, nd=nd)
                report(g, pop, new)
        X = np.array(pop, dtype=float)
        F = np.array([i.fitness.values for i in pop])
        return RunResult(
            X=X, F=F, diverged=np.array([i.diverged for i in pop]), nondominated=nondominated_mask(F),
            n_evals=timed.n_evals, wall_time=time.perf_counter() - start, eval_time=timed.seconds,
        )
