"""Optuna back end (``backend=optuna``, extra ``pip install -e '.[optuna]'``): ask-tell, one batch per generation.

Algorithms: ``nsga2`` (``NSGAIISampler``), ``nsga3`` (``NSGAIIISampler``) and ``tpe`` (the
multi-objective ``TPESampler``, a model-based contrast to the generational samplers).

Loop, per generation: ``study.ask(distributions)`` ``pop_size`` times (the sampler draws each
trial's 2n gains at ask time), *one* batched evaluation of the pop_size gain vectors, then
``study.tell`` of every trial. Optuna's GA samplers put a trial in generation g+1 once pop_size
trials of generation g are complete, so asking a whole generation before telling any of it is
exactly the generational algorithm (no trial ever waits on another's evaluation).

Operators (Optuna has no GEATbx operators; where it has an equivalent we use it):

* ``sbx_pm``: ``SBXCrossover(eta=eta_c, uniform_crossover_prob=prob_bin, use_child_gene_prob=prob_var)``
  with ``PolynomialMutation(eta=eta_m)``, ``crossover_prob=prob``, ``mutation_prob=prob_var``
  (per variable). Optuna's SBX returns one child per mating (one of the pair, at random).
* ``realvalued`` (GEATbx intermediate recombination + real-valued mutation): ``BLXAlphaCrossover(alpha=d)``,
  the nearest Optuna recombination, and our own :func:`puma_bench.optimise.operators.realvalued_mutation`
  as an Optuna ``BaseMutation`` (Optuna clips the mutated value onto the box: ``repair=clip``).
  How BLX-alpha differs from GEATbx intermediate recombination with d = 0.25: for *one* child
  and parents inside the box the two are the same distribution -- each variable uniform on
  [min - d |P2 - P1|, max + d |P2 - P1|] (P1 + a (P2 - P1), a ~ U[-d, 1 + d], is that interval
  for either ordering of the parents). They differ in what surrounds that draw:

  1. the box: Optuna *redraws* a child that leaves the search box -- new parents (two new
     tournaments) and a new child, until every variable is inside -- so no probability mass lands
     on a bound and, near a bound, the child's density is the truncated uniform; ours clips
     (``repair=clip``), which puts the overshooting mass *on* the bound
     (tests/optimise/test_optuna_backend.py measures both);
  2. offspring per mating: one (Optuna) vs two with independent alphas (GEATbx);
  3. mating: Optuna's binary tournament is by Pareto dominance only (no crowding), and a mating
     that does not cross (probability 1 - prob) copies one parent drawn uniformly from the
     parent population, not a tournament winner.

* ``realvalued_line`` (one alpha shared by all variables): no Optuna equivalent -- refused.

``algorithm=tpe`` uses no variation operator (the operators group is recorded but unused); the
population it reports is the NSGA-II elite (rank, then crowding; Optuna's own selection) of the
previous population and the new batch -- a reporting device only, TPE's model sees every trial.

Determinism: the sampler is seeded with ``seed`` (its own ``RandomState``); the real-valued
mutation draws from ``numpy.random.default_rng([seed, 0x0B7A])``; storage is in memory and trials
are asked and told in one order, so the same seed gives the same bits. Optuna's log messages
(one INFO line per trial) and experimental-feature warnings are silenced for the run only.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import time
import warnings

import numpy as np

from puma_bench.indicators.pareto import nondominated_mask
from puma_bench.optimise.operators import realvalued_mutation, resolve_config

from .base import BatchProblem, Generation, Observer, RunResult, RunSpec, TimedEvaluation, check_algorithm

ALGORITHMS = ("nsga2", "nsga3", "tpe")
CROSSOVERS = ("sbx", "intermediate")       # -> SBXCrossover, BLXAlphaCrossover


def _das_dennis_partitions(cfg, n_obj: int, pop_size: int) -> int:
    """NSGA-III's lattice parameter: configured, or (as in the pymoo back end) the largest
    simplex lattice with at most pop_size points, C(p + m - 1, m - 1) of them."""
    p = cfg.get("n_partitions")
    if p is not None:
        return int(p)
    p = 1
    while math.comb(p + 1 + n_obj - 1, n_obj - 1) <= pop_size:
        p += 1
    return p


@contextlib.contextmanager
def _quiet(optuna):
    """Optuna logs one INFO line per trial and warns on experimental operators: silence both, for the run only."""
    level = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            yield
    finally:
        optuna.logging.set_verbosity(level)


def _realvalued_mutation(optuna, mut_range: float, precision: float, rng: np.random.Generator):
    """GEATbx real-valued mutation of one variable as an Optuna ``BaseMutation`` (which variables
    mutate is Optuna's ``mutation_prob``; Optuna clips the result onto the box)."""
    from optuna.samplers.nsgaii import BaseMutation

    class RealValuedMutation(BaseMutation):
        def mutation(self, param, _optuna_rng, study, search_space_bounds):
            lo, hi = float(search_space_bounds[0]), float(search_space_bounds[1])
            x = realvalued_mutation(np.array([param]), [lo], [hi], 1.0, mut_range, precision, rng)
            return float(x[0])

    return RealValuedMutation()


class OptunaBackend:
    name = "optuna"

    def check(self, problem: BatchProblem, spec: RunSpec) -> None:
        if importlib.util.find_spec("optuna") is None:
            raise ValueError("backend=optuna needs Optuna, an optional extra: pip install -e '.[optuna]'")
        name = check_algorithm(self.name, spec, ALGORITHMS, "use backend=pymoo for moead, smsemoa, agemoea")
        if spec.pop_size < 2:
            raise ValueError(f"pop_size must be >= 2, got {spec.pop_size}")
        if name == "nsga3":
            method = spec.algorithm.get("ref_dirs", {}).get("method", "das-dennis")
            if method != "das-dennis":
                raise ValueError(f"backend=optuna: Optuna's NSGA-III takes a das-dennis lattice only; "
                                 f"algorithm.ref_dirs.method must be das-dennis, got {method!r}")
            if spec.pop_size < problem.n_obj:
                raise ValueError(f"algorithm=nsga3 needs pop_size >= n_obj = {problem.n_obj}, got {spec.pop_size}")
        if name == "tpe":
            return
        ops = resolve_config(spec.operators, problem.n_var)
        ct, mt = ops["crossover"]["type"], ops["mutation"]["type"]
        if ct not in CROSSOVERS:
            raise ValueError(f"backend=optuna has no equivalent of operators.crossover.type={ct!r} (one alpha "
                             f"for all variables); allowed: {', '.join(CROSSOVERS)} (operators=sbx_pm or realvalued)")
        if (ct == "sbx") != (mt == "polynomial"):
            raise ValueError("backend=optuna runs sbx with polynomial mutation or intermediate (BLX-alpha) with "
                             "realvalued mutation; operators.crossover.type and operators.mutation.type must match")
        if ops["repair"] != "clip":
            raise ValueError(f"backend=optuna: Optuna redraws crossover children outside the box and clips "
                             f"mutated values; operators.repair must be clip, got {ops['repair']!r}")
        if ct == "sbx" and ops["crossover"]["prob_var"] == 0:
            raise ValueError("backend=optuna: SBXCrossover needs operators.crossover.prob_var > 0")

    def sampler(self, problem: BatchProblem, spec: RunSpec):
        """The configured Optuna sampler (call inside :func:`_quiet` to skip experimental warnings)."""
        import optuna
        from optuna.samplers import nsgaii

        self.check(problem, spec)
        name = spec.algorithm["name"]
        if name == "tpe":
            a = spec.algorithm
            return optuna.samplers.TPESampler(seed=spec.seed, n_startup_trials=int(a["n_startup_trials"]),
                                              multivariate=bool(a.get("multivariate", False)),
                                              constant_liar=bool(a.get("constant_liar", False)))
        ops = resolve_config(spec.operators, problem.n_var)
        cx, mu = ops["crossover"], ops["mutation"]
        if cx["type"] == "sbx":
            crossover = nsgaii.SBXCrossover(eta=cx["eta"], uniform_crossover_prob=cx["prob_bin"],
                                            use_child_gene_prob=cx["prob_var"])
            mutation = nsgaii.PolynomialMutation(eta=mu["eta"])
        else:
            crossover = nsgaii.BLXAlphaCrossover(alpha=cx["d"])
            mutation = _realvalued_mutation(optuna, mu["range"], mu["precision"],
                                            np.random.default_rng([spec.seed, 0x0B7A]))
        common = dict(population_size=spec.pop_size, crossover=crossover, crossover_prob=cx["prob"],
                      mutation=mutation, mutation_prob=mu["prob_var"], seed=spec.seed)
        if name == "nsga2":
            return optuna.samplers.NSGAIISampler(**common)
        p = _das_dennis_partitions(spec.algorithm.get("ref_dirs", {}), problem.n_obj, spec.pop_size)
        return optuna.samplers.NSGAIIISampler(dividing_parameter=p, **common)

    def run(self, problem: BatchProblem, spec: RunSpec, observer: Observer | None = None) -> RunResult:
        import optuna
        from optuna.distributions import FloatDistribution
        from optuna.samplers.nsgaii._elite_population_selection_strategy import (
            NSGAIIElitePopulationSelectionStrategy,
        )

        N, n = spec.pop_size, problem.n_var
        names = [f"x{i:02d}" for i in range(n)]
        space = {k: FloatDistribution(float(lo), float(hi)) for k, lo, hi in zip(names, problem.xl, problem.xu)}
        timed = TimedEvaluation(problem.evaluate)
        total = (spec.n_gen + 1) * N           # every trial, indexed by its number (asked in order)
        Xs, Fs, Ds = np.empty((total, n)), np.empty((total, problem.n_obj)), np.empty(total, bool)
        with _quiet(optuna):
            sampler = self.sampler(problem, spec)
            study = optuna.create_study(directions=["minimize"] * problem.n_obj, sampler=sampler)
            elite = (
                NSGAIIElitePopulationSelectionStrategy(population_size=N) if spec.algorithm["name"] == "tpe" else None
            )
            population: list = []
            start = time.perf_counter()
            for g in range(spec.n_gen + 1):
                trials = [study.ask(space) for _ in range(N)]
                X = np.array([[t.params[k] for k in names] for t in trials], dtype=float)
                F, diverged = timed(X)
                for t, f in zip(trials, F):
                    study.tell(t, f.tolist())
                new = slice(g * N, (g + 1) * N)
                Xs[new], Fs[new], Ds[new] = X, F, diverged
                if elite is None:  # the survivors: the parents of the next generation (cached by the sampler)
                    population = sampler.get_parent_population(study, g + 1)
                else:
                    done = study.get_trials(deepcopy=False)
                    population = elite(study, population + done[new])
                rows = np.array([t.number for t in population])
                if observer is not None:
                    observer.on_generation(Generation(
                        index=g, n_evals=timed.n_evals, X=Xs[rows], F=Fs[rows], diverged=Ds[rows],
                        new_X=X, new_F=F, new_diverged=Ds[new].copy(), wall_time=time.perf_counter() - start,
                        eval_time=timed.seconds,
                    ))
        F = Fs[rows]
        return RunResult(X=Xs[rows], F=F, diverged=Ds[rows], nondominated=nondominated_mask(F),
                         n_evals=timed.n_evals, wall_time=time.perf_counter() - start, eval_time=timed.seconds)
