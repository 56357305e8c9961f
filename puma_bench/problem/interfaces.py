"""The data passed between the layers: problem -> back end -> run -> trackers (plain dataclasses).

These types sit in the problem layer so that the problem, the back ends, the run and the trackers
can all name them without importing one another (see docs/architecture.md): the back end reports
:class:`Generation` s to an :class:`Observer` and returns a :class:`RunResult`; the run tells each
:class:`Tracker` what happened (:class:`RunMeta`, :class:`GenerationStats`). The back-end protocol
itself is :class:`puma_bench.optimise.backends.base.Backend`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:  # annotations only: the back ends need not import the robot model (pinocchio)
    from puma_bench.dynamics.simulation import SimResult
    from puma_bench.model.scenario import Scenario


@dataclass(frozen=True)
class BatchProblem:
    """What a back end needs of the tuning problem.

    evaluate: (N, n_var) variables -> ((N, n_obj) objectives, (N,) bool diverged), one batched call.
    xl, xu: the variables' box. The variables are the gains themselves, or (a scenario with a stable
    gain space) the unit square of each joint that ``decode`` maps onto its stable (kp, kd) region.
    decode: (N, n_var) variables -> (N, n_var) gains [kp.., kd..] (the identity for a gain box).
    """

    evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    xl: np.ndarray
    xu: np.ndarray
    n_obj: int
    decode: Callable[[np.ndarray], np.ndarray] = staticmethod(lambda X: np.asarray(X, dtype=float))

    @property
    def n_var(self) -> int:
        return len(self.xl)


@dataclass(frozen=True)
class Generation:
    """One report to the observer.

    index: 0 for the initial population, g after generation g.
    n_evals: evaluations so far (including this generation's).
    X, F, diverged: the current population (N, n_var), (N, n_obj), (N,).
    new_X, new_F, new_diverged: the solutions evaluated since the last report (the offspring; at
        index 0 the initial population) -- for the all-time archive.
    wall_time: s since the run started (evaluation included).
    eval_time: s spent inside the batched evaluation so far.
    """

    index: int
    n_evals: int
    X: np.ndarray
    F: np.ndarray
    diverged: np.ndarray
    new_X: np.ndarray
    new_F: np.ndarray
    new_diverged: np.ndarray
    wall_time: float
    eval_time: float


class Observer(Protocol):
    def on_generation(self, gen: Generation) -> None: ...


@dataclass(frozen=True)
class RunResult:
    """A back end's final population and its non-dominated subset."""

    X: np.ndarray
    F: np.ndarray
    diverged: np.ndarray
    nondominated: np.ndarray     # (N,) bool mask into X/F
    n_evals: int
    wall_time: float             # s
    eval_time: float             # s inside the batched evaluation


@dataclass(frozen=True)
class RunSpec:
    """Everything but the problem: algorithm and operator settings, budget, seed.

    algorithm: {"name": "nsga2" | ..., extra algorithm options}; operators: {"name": ...,
    "crossover": {...}, "mutation": {...}, "repair": ...} as in conf/operators/*.yaml.
    """

    algorithm: Mapping[str, Any]
    operators: Mapping[str, Any]
    pop_size: int
    n_gen: int
    seed: int
    options: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class RunMeta:
    run_dir: Path
    experiment: str
    algorithm: str
    operators: str
    backend: str
    seed: int
    scenario: str
    robot: str
    pop_size: int
    n_gen: int
    config_yaml: str              # the resolved config, as text
    variable_names: list[str]     # kp1..kp6, kd1..kd6
    objective_names: list[str]    # iae1..iae6


@dataclass(frozen=True)
class GenerationStats:
    generation: int
    n_evals: int
    hv: float                     # HV of the population's non-dominated set (normalised by the reference point)
    archive_hv: float             # HV of the all-time archive
    archive_size: int
    n_diverged: int               # diverged evaluations in this generation's new solutions
    f_min: np.ndarray             # (n_obj,) over the population
    f_median: np.ndarray          # (n_obj,)
    wall_time: float              # s
    rank: np.ndarray              # (N,) non-dominated rank of each individual, 0 = first front
    best: int                     # index of the best-compromise individual in the population


class Tracker(Protocol):
    def start(self, meta: RunMeta) -> None: ...

    def log_generation(self, gen: Generation, stats: GenerationStats) -> None: ...

    def finish(self, result: RunResult, best_gains: np.ndarray, sim: SimResult, scenario: Scenario) -> None:
        """``sim`` is the best-compromise gains simulated once more with ``record=True`` (N = 1)."""

    def close(self) -> None: ...
