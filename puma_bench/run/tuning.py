"""The tuning problem for any optimiser, and the recorder that writes its runs as the app does.

``tuning_problem(robot=..., scenario=...)`` returns a :class:`TuningProblem`:

(a) a batched callable: ``problem(X)`` -> (N, n) IAE objectives (rad, minimised) of (N, 2n)
    variables inside ``[problem.xl, problem.xu]``: the gains ``[kp1..kpn (1/s^2), kd1..kdn (1/s)]``
    themselves in a scenario with a gain box, or (``realistic``: a stable gain space) each joint's unit
    square, which ``problem.decode(X)`` maps to its gains (``problem.encode`` back);
    ``problem.evaluate(X)`` -> (objectives, diverged flags); ``variable_names``, ``objective_names``;
(b) ``problem.pymoo()``: a pymoo ``Problem`` (one batched evaluation per pymoo call);
(c) ``problem.optuna_objective()``: an Optuna objective ``trial -> tuple of n floats`` for
    ``study.optimize`` (one simulation per trial; for speed ask a batch of trials with
    ``study.ask(problem.optuna_distributions())`` and evaluate them together, as backend=optuna does).

``problem.recorder(run_dir, algorithm=..., seed=...)`` returns a :class:`RunRecorder`: evaluate
through it, report each generation's population, ``finish()``, and the folder holds the same files
as an app run (written by :func:`puma_bench.run.run.write_run`), ready for ``python -m puma_bench.report``.
Example: docs/usage.md, "Bring your own optimiser".
"""

from __future__ import annotations

import dataclasses
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from puma_bench.core import schema
from puma_bench.core.paths import conf_dir
from puma_bench.model.scenario import Scenario, load_scenario
from puma_bench.optimise.backends.base import BatchProblem, Generation, RunResult, TimedEvaluation
from puma_bench.problem.problem import batch_problem, encode, hv_reference

from .folder_lock import LOCK, FolderError, FolderLock


def _names(n_joints: int) -> tuple[list[str], list[str]]:
    """The results schema's gain and objective column names."""
    return schema.variable_names(n_joints), schema.objective_names(n_joints)


@dataclass(frozen=True)
class TuningProblem:
    """One robot x scenario gain-tuning problem; see the module docstring."""

    robot: str
    scenario: Scenario
    batch: BatchProblem
    evaluator: str

    @property
    def xl(self) -> np.ndarray:
        return self.batch.xl.copy()

    @property
    def xu(self) -> np.ndarray:
        return self.batch.xu.copy()

    @property
    def n_var(self) -> int:
        return self.batch.n_var

    @property
    def n_obj(self) -> int:
        return self.batch.n_obj

    @property
    def variable_names(self) -> list[str]:
        """The optimiser's variables: the gain names, or u1..un, v1..vn for a stable gain space."""
        n = self.scenario.n_joints
        if self.scenario.space is None:
            return _names(n)[0]
        return [f"u{j}" for j in range(1, n + 1)] + [f"v{j}" for j in range(1, n + 1)]

    @property
    def gain_names(self) -> list[str]:
        """kp1..kpn, kd1..kdn: the columns of the results tables."""
        return _names(self.scenario.n_joints)[0]

    def decode(self, X) -> np.ndarray:
        """(N, n_var) variables -> (N, 2n) gains (:func:`puma_bench.problem.problem.decode`)."""
        return self.batch.decode(np.atleast_2d(np.asarray(X, dtype=float)))

    def encode(self, gains) -> np.ndarray:
        """(N, 2n) gains -> the variables (:func:`puma_bench.problem.problem.encode`)."""
        return encode(gains, self.scenario)

    @property
    def objective_names(self) -> list[str]:
        return _names(self.scenario.n_joints)[1]

    def evaluate(self, X) -> tuple[np.ndarray, np.ndarray]:
        """(N, n_var) gains -> ((N, n_obj) IAE, (N,) bool diverged); one batched simulation."""
        return self.batch.evaluate(np.atleast_2d(np.asarray(X, dtype=float)))

    def __call__(self, X) -> np.ndarray:
        return self.evaluate(X)[0]

    def pymoo(self):
        """A pymoo ``Problem`` (``out["F"]``, and ``out["diverged"]``), evaluated in one batch per call."""
        from puma_bench.optimise.backends.pymoo_backend import PymooProblem

        return PymooProblem(self.batch)

    def optuna_distributions(self) -> dict:
        """``{name: FloatDistribution(xl, xu)}`` in variable order, for ``study.ask(...)``."""
        from optuna.distributions import FloatDistribution

        return {k: FloatDistribution(float(lo), float(hi))
                for k, lo, hi in zip(self.variable_names, self.batch.xl, self.batch.xu)}

    def optuna_objective(self) -> Callable[[Any], tuple[float, ...]]:
        """``trial -> (iae1, ..., iaen)`` for ``optuna.create_study(directions=["minimize"] * n_obj)``;
        sets the trial's user attribute ``diverged``."""
        space = self.optuna_distributions()

        def objective(trial) -> tuple[float, ...]:
            x = [trial.suggest_float(k, d.low, d.high) for k, d in space.items()]
            F, diverged = self.evaluate([x])
            trial.set_user_attr("diverged", bool(diverged[0]))
            return tuple(float(f) for f in F[0])

        return objective

    def recorder(self, run_dir, *, algorithm: str, seed: int, experiment: str = "own",
                 operators: str = "own", backend: str = "own") -> RunRecorder:
        return RunRecorder(self, run_dir, algorithm=algorithm, seed=seed, experiment=experiment,
                           operators=operators, backend=backend)


def tuning_problem(robot: str = "puma560", scenario: str = "realistic", *, evaluator: str = "numba",
                   num_threads: int = 1) -> TuningProblem:
    """The gain-tuning problem of ``robot`` (conf/robot) in ``scenario`` (conf/scenario) for any optimiser."""
    sc = load_scenario(scenario, robot=robot)
    sc = dataclasses.replace(sc, hv_reference=hv_reference(sc))  # as the app does: the reports' HV reference
    return TuningProblem(
        robot=robot,
        scenario=sc,
        batch=batch_problem(sc, evaluator=evaluator, num_threads=num_threads),
        evaluator=evaluator,
    )


def own_run_folder(run_dir: Path) -> None:
    """FolderError unless ``run_dir`` is absent, empty, or a run folder of the suite's own (only its file
    names, and a summary.json / error.json in its format): a recorder never clears a folder of the user's."""
    from . import results

    if not run_dir.exists():
        return
    if not run_dir.is_dir():
        raise FolderError(f"{run_dir} is a file, not a folder; give the recorder a new or empty folder")
    names = {p.name for p in run_dir.iterdir() if not p.name.endswith(results.TMP_SUFFIX)} - {LOCK}
    foreign = sorted(names - {*results.TABLES, results.SUMMARY, results.ERROR})
    for name, keys in ((results.SUMMARY, {"status", "files", "n_evals"}), (results.ERROR, {"type", "message"})):
        if name in names:
            try:
                data = results.read_json(run_dir / name)
            except (OSError, ValueError):
                data = None
            if not (isinstance(data, dict) and keys <= set(data)):
                foreign.append(name)
    if foreign:
        raise FolderError(f"{run_dir} is not empty and not a recorded run (holds {', '.join(foreign[:5])}); give "
                          "the recorder a new or empty folder")
    if results.run_status(run_dir)[0] == "complete":   # a failed or unfinished one of ours may be recorded again
        raise FolderError(f"{run_dir} holds a complete recorded run; give the recorder a new folder (a run is "
                          "never overwritten)")


class RunRecorder:
    """Records a run of an optimiser outside the suite into ``run_dir``, in the app's format.

    ``evaluate(X)``: the problem's batched evaluation, counted, timed and kept for the all-time
    archive; ``generation(X, F, diverged)``: the population after the initial batch (first call,
    generation 0) and after each generation; ``finish()``: writes history, population, archive
    and summary.json (last) and returns the summary. The summary names ``algorithm``, ``seed``,
    ``experiment``, ``operators`` and ``backend`` (``own`` by default); ``pop_size`` is the size
    of the first population, ``n_gen`` the number of generations after it.
    """

    def __init__(self, problem: TuningProblem, run_dir, *, algorithm: str, seed: int, experiment: str = "own",
                 operators: str = "own", backend: str = "own"):
        from . import results
        from .run import RunObserver

        self.problem, self.run_dir = problem, Path(run_dir)
        self.fields = {"algorithm": str(algorithm), "seed": int(seed), "experiment": str(experiment),
                       "operators": str(operators), "backend": str(backend), "evaluator": problem.evaluator}
        own_run_folder(self.run_dir)   # before anything is written: never a folder or file of the user's
        self._lock = FolderLock(self.run_dir, "recorder").acquire()   # one writer at a time, until finish()
        weakref.finalize(self, self._lock.release)   # a recorder dropped unfinished frees its folder too
        try:
            results.clear_partial(self.run_dir)
        except BaseException:
            self._lock.release()
            raise
        mc = yaml.safe_load((conf_dir() / "config.yaml").read_text())["archive_mc_samples"]   # the app's default
        # the archive's Monte Carlo points from their own stream, as in the app
        self._observer = RunObserver(problem.scenario, 0, np.random.default_rng([int(seed), 0x0A4C]), int(mc), [],
                                     None, 0, decode=problem.batch.decode)
        self._timed = TimedEvaluation(problem.batch.evaluate)
        self._new: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._start = time.perf_counter()
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._pop_size = None
        self._index = 0

    def evaluate(self, X) -> tuple[np.ndarray, np.ndarray]:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        F, diverged = self._timed(X)
        self._new.append((X.copy(), F, np.asarray(diverged, bool)))
        return F, diverged

    def generation(self, X, F, diverged) -> None:
        if not self._new:
            raise ValueError("generation(): nothing was evaluated through the recorder since the last generation")
        X, F, D = np.atleast_2d(np.asarray(X, float)), np.atleast_2d(np.asarray(F, float)), np.asarray(diverged, bool)
        if X.shape != (len(F), self.problem.n_var) or F.shape[1] != self.problem.n_obj or D.shape != (len(F),):
            raise ValueError(
                f"generation(X, F, diverged): shapes (N, {self.problem.n_var}), (N, {self.problem.n_obj}), "
                f"(N,) expected, got {X.shape}, {F.shape}, {D.shape}"
            )
        nX, nF, nD = (np.concatenate(p) for p in zip(*self._new))
        self._new = []
        self._observer.on_generation(Generation(
            index=self._index, n_evals=self._timed.n_evals, X=X, F=F, diverged=D, new_X=nX, new_F=nF, new_diverged=nD,
            wall_time=time.perf_counter() - self._start, eval_time=self._timed.seconds))
        self._pop_size = self._pop_size or len(X)
        self._last = (X, F, D)
        self._index += 1

    def finish(self, command: str = "") -> dict[str, Any]:
        """Write the run's files (summary.json last), release the folder and return the summary."""

        if not self._lock.held:
            raise ValueError(f"finish(): the recorder was closed and no longer holds {self.run_dir}; another may "
                             "have written it since")
        if self._last is None:
            raise ValueError("finish(): no generation was reported (call generation() at least once)")
        if self._new:
            raise ValueError("finish(): evaluations after the last generation() would be missing from the archive")
        try:
            return self._write(command)
        finally:
            self.close()

    def close(self) -> None:
        """Release the folder (finish() does, and so does dropping the recorder)."""
        self._lock.release()

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _write(self, command: str) -> dict[str, Any]:
        from puma_bench.indicators.pareto import nondominated_mask

        from .run import write_run

        X, F, D = self._last
        res = RunResult(X=self.problem.decode(X), F=F, diverged=D, nondominated=nondominated_mask(F),
                        n_evals=self._timed.n_evals, wall_time=time.perf_counter() - self._start,
                        eval_time=self._timed.seconds)
        fields = {**self.fields, "pop_size": self._pop_size, "n_gen": self._index - 1, "command": command,
                  "tracking_time": 0.0}
        return write_run(self.run_dir, self.problem.scenario, self.problem.robot, res, self._observer, fields)
