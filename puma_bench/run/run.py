"""One optimisation run: problem + back end + observer that computes the per-generation indicators,
feeds the trackers, prints progress, and writes the run's tables (see experiments/README.md)."""

from __future__ import annotations

import contextlib
import dataclasses
import platform
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from puma_bench.core import cpu_target, schema
from puma_bench.core.provenance import code_commit, package_versions
from puma_bench.indicators.hypervolume import hypervolume
from puma_bench.indicators.metrics import Archive, best_compromise
from puma_bench.indicators.pareto import nondominated_ranks
from puma_bench.model.scenario import Scenario, load_scenario
from puma_bench.optimise.backends import get_backend
from puma_bench.problem.interfaces import Generation, GenerationStats, RunMeta, RunResult, RunSpec, Tracker
from puma_bench.problem.problem import batch_problem, hv_reference, hv_reference_source, simulate

from . import results


class RunObserver:
    """Turns each back-end report into indicators, a history row, tracker calls and a console line."""

    def __init__(self, scenario: Scenario, n_gen: int, rng: np.random.Generator, mc_samples: int,
                 trackers: list[Tracker], say: Callable[[str], None] | None, print_every: int,
                 decode: Callable[[np.ndarray], np.ndarray] | None = None):
        n = scenario.n_joints
        self.decode = decode   # the back end's variables -> gains: the tables and trackers see gains
        self.scenario, self.n_gen, self.trackers = scenario, n_gen, trackers
        self.archive = Archive(2 * n, n, scenario.hv_reference, rng, mc_samples)
        self.rows: list[dict[str, Any]] = []
        self.say, self.print_every = say, print_every
        self.last: GenerationStats | None = None
        self.tracking_time = 0.0

    def on_generation(self, gen: Generation) -> None:
        if self.decode is not None:   # the population's gains only for the trackers: nothing else here reads them
            X = self.decode(gen.X) if self.trackers else gen.X
            gen = dataclasses.replace(gen, X=X, new_X=self.decode(gen.new_X))
        self.archive.add(gen.new_X, gen.new_F, gen.new_diverged, gen.n_evals - len(gen.new_X))
        ok = ~gen.diverged
        live = gen.F[ok] if ok.any() else gen.F   # all diverged: the (finite) penalties are all there is
        rank = nondominated_ranks(gen.F)
        stats = GenerationStats(
            generation=gen.index, n_evals=gen.n_evals,
            hv=hypervolume(gen.F[ok & (rank == 0)], self.scenario.hv_reference),
            archive_hv=self.archive.hv, archive_size=len(self.archive),
            n_diverged=int(np.count_nonzero(gen.new_diverged)),
            f_min=live.min(0), f_median=np.median(live, 0), wall_time=gen.wall_time,
            rank=rank, best=best_compromise(gen.F),
        )
        row = {"generation": gen.index, "n_evals": gen.n_evals, "hv": stats.hv, "archive_hv": stats.archive_hv,
               "archive_hv_se": self.archive.hv_se, "archive_size": stats.archive_size,
               "n_diverged": stats.n_diverged, "wall_time": gen.wall_time, "eval_time": gen.eval_time}
        for j, (lo, med) in enumerate(zip(stats.f_min, stats.f_median), start=1):
            row[f"iae{j}_min"], row[f"iae{j}_median"] = float(lo), float(med)
        self.rows.append(row)
        self.last = stats
        t0 = time.perf_counter()
        for tr in self.trackers:
            tr.log_generation(gen, stats)
        self.tracking_time += time.perf_counter() - t0
        if self.say and self.print_every and (gen.index % self.print_every == 0 or gen.index == self.n_gen):
            self.say(f"gen {gen.index:>4}/{self.n_gen}  evals {gen.n_evals:>6}  HV {stats.hv:.4f}  "
                     f"archive HV {stats.archive_hv:.4f} ({stats.archive_size} pts)  diverged {stats.n_diverged}  "
                     f"{gen.wall_time:6.1f} s")

    def history(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows)


def _tables(res: RunResult, archive: Archive, n_joints: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    var, obj = schema.variable_names(n_joints), schema.objective_names(n_joints)
    pop = pd.DataFrame(np.hstack([res.X, res.F]), columns=var + obj)
    pop["nondominated"] = res.nondominated
    pop["diverged"] = res.diverged
    pop["rank"] = nondominated_ranks(res.F)
    arc = pd.DataFrame(
        np.vstack([np.hstack([archive.X, archive.F]), np.hstack([archive.evicted_X, archive.evicted_F])]),
        columns=var + obj,
    )
    arc["found_at"] = np.concatenate([archive.found_at, archive.evicted_found_at])
    arc["dominated_at"] = np.concatenate([np.zeros(len(archive), dtype=np.int64), archive.evicted_at])
    arc["final"] = arc["dominated_at"] == 0
    return pop, arc


def execute(cfg: Mapping[str, Any], run_dir: Path, *, trackers: list[Tracker] = (), config_yaml: str = "",
            say: Callable[[str], None] | None = print, command: str = "",
            extra: Mapping[str, Any] | None = None,
            evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None) -> dict[str, Any]:
    """Run one optimisation described by the (resolved, validated) config and write its files.

    ``evaluate``: the batched evaluation to use instead of the problem's own, e.g. a member's of
    :class:`puma_bench.run.lockstep.Lockstep` (runs batched across seeds; the same bits).
    Returns the summary (also written, last, as summary.json).
    """
    run_dir = Path(run_dir)
    results.clear_partial(run_dir)
    robot_cfg = cfg["robot"]
    robot = str(robot_cfg["name"])
    scenario = load_scenario(cfg["scenario"], robot=robot_cfg)
    scenario = dataclasses.replace(scenario, hv_reference=hv_reference(scenario))  # auto: resolved once per problem
    problem = batch_problem(scenario, evaluator=cfg["evaluator"], num_threads=int(cfg["num_threads"]))
    if evaluate is not None:
        problem = dataclasses.replace(problem, evaluate=evaluate)
    spec = RunSpec(algorithm=cfg["algorithm"], operators=cfg["operators"], pop_size=int(cfg["pop_size"]),
                   n_gen=int(cfg["n_gen"]), seed=int(cfg["seed"]), options=cfg["backend"])
    backend = get_backend(cfg["backend"]["name"])
    backend.check(problem, spec)
    var, obj = schema.variable_names(scenario.n_joints), schema.objective_names(scenario.n_joints)
    meta = RunMeta(run_dir=run_dir, experiment=str(cfg["experiment_name"]), algorithm=spec.algorithm["name"],
                   operators=spec.operators["name"], backend=backend.name, seed=spec.seed, scenario=scenario.name,
                   robot=robot, pop_size=spec.pop_size, n_gen=spec.n_gen, config_yaml=config_yaml,
                   variable_names=var, objective_names=obj)
    # the archive's Monte Carlo points come from their own stream, so they never perturb the back end's
    archive_rng = np.random.default_rng([spec.seed, 0x0A4C])
    observer = RunObserver(scenario, spec.n_gen, archive_rng, int(cfg["archive_mc_samples"]), list(trackers), say,
                           int(cfg["print_every"]), decode=problem.decode)
    with contextlib.ExitStack() as stack:   # every started tracker is closed, whatever happens
        for tr in trackers:
            tr.start(meta)
            stack.callback(tr.close)
        res = backend.run(problem, spec, observer)
        res = dataclasses.replace(res, X=problem.decode(res.X))   # the tables hold gains
        best = best_compromise(res.F)
        # the recorded simulation of the best compromise is for the trackers only
        sim = simulate(res.X[best : best + 1], scenario, record=True, evaluator="pinocchio") if trackers else None
        t0 = time.perf_counter()
        for tr in trackers:
            tr.finish(res, res.X[best], sim, scenario)
        stack.close()
        tracking_time = observer.tracking_time + time.perf_counter() - t0
    fields = {"seed": spec.seed, "experiment": meta.experiment, "algorithm": meta.algorithm,
              "operators": meta.operators, "backend": backend.name, "evaluator": cfg["evaluator"],
              "pop_size": spec.pop_size, "n_gen": spec.n_gen, "tracking_time": tracking_time, "command": command,
              **(extra or {})}
    recordings = tuple(Path(p).name for tr in trackers for p in _recordings(tr))
    summary = write_run(run_dir, scenario, robot, res, observer, fields, recordings)
    for tr in trackers:   # the optional hook (tracking.base): the run folder is complete
        if callable(getattr(tr, "run_written", None)):
            tr.run_written(run_dir, summary)
    return summary


def _recordings(tracker) -> tuple:
    """The files a tracker wrote in the run folder: its ``recordings`` (several), else its ``path`` (one)."""
    paths = getattr(tracker, "recordings", None)
    if paths is None:
        path = getattr(tracker, "path", None)
        paths = () if path is None else (path,)
    return tuple(paths)


def write_run(run_dir: Path, scenario: Scenario, robot: str, res: RunResult, observer: RunObserver,
              fields: Mapping[str, Any], recordings: tuple[str, ...] = ()) -> dict[str, Any]:
    """Write a finished run's tables, then (last, so that its presence means complete) summary.json.

    The one writer of run folders: the app's runs and :class:`puma_bench.run.tuning.RunRecorder`'s (an
    optimiser outside the suite) go through it. ``fields``: what identifies the run (seed,
    experiment, algorithm, operators, backend, evaluator, pop_size, n_gen, command, tracking_time,
    ...), merged into the summary. ``recordings``: file names in ``run_dir`` the trackers wrote
    (e.g. run.rrd), whose size and checksum summary.json records too.
    """
    run_dir = Path(run_dir)
    var, obj = schema.variable_names(scenario.n_joints), schema.objective_names(scenario.n_joints)
    best = best_compromise(res.F)
    pop, arc = _tables(res, observer.archive, scenario.n_joints)
    last = observer.last
    summary = {
        "status": "complete", "scenario": scenario.name, "robot": robot, "n_evals": res.n_evals,
        "final_hv": last.hv, "final_archive_hv": last.archive_hv, "final_archive_hv_se": observer.archive.hv_se,
        "archive_size": len(observer.archive), "hv_reference": scenario.hv_reference.tolist(),
        "hv_reference_source": hv_reference_source(scenario),
        "n_obj": scenario.n_joints, "objective_names": obj, "variable_names": var,
        "wall_time": res.wall_time, "eval_time": res.eval_time, "tracking_time": 0.0,
        "n_diverged_total": int(sum(r["n_diverged"] for r in observer.rows)),
        "best_compromise": {"gains": dict(zip(var, map(float, res.X[best]))),
                            "iae": dict(zip(obj, map(float, res.F[best])))},
        "versions": package_versions(), "git_commit": code_commit(), "command": "",
        "platform": platform.platform(), "cpu_target": cpu_target.describe(),
        **fields,
    }
    results.write_run(run_dir, scenario.n_joints, history=observer.history(), population=pop, archive=arc,
                      summary=summary, recordings=recordings)
    return summary
