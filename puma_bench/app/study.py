"""The study (``python -m puma_bench experiment=study``): a union of sweeps, one report.

* :class:`StudySweeper` -- Hydra's basic sweeper over the union of several Cartesian products
  (``hydra.sweeper.arms``, see ``conf/hydra/sweeper/puma_bench.yaml``): the operator-family grid, the
  other algorithms at the default cell, random search, the suite arms. Jobs keep one order, and the
  study's sub-folders are named by their overrides, so a re-run into the same folder resumes.
* :class:`StudyOutputs` -- the multirun callback: the study report with the problem's validity check,
  the fixed-point baselines (best uniform gain vector, the paper's Table 1) and the power statement
  in its first section.
* :func:`fixed_baselines` -- those fixed gain vectors' objectives, once per problem.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.plugins import Plugins
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from puma_bench.core.settings import REPORT, STUDY, ConfigError, check, parse_levels
from puma_bench.model.scenario import load_scenario
from puma_bench.model.stable_gains import contains
from puma_bench.problem.problem import decode, evaluate, hv_reference, reference_gains, variable_box
from puma_bench.report.manifest import check as check_output

from .callbacks import report_question
from .compose_cache import install
from .study_clock import clock_line, simulated


def _key(item: str) -> str:
    return item.split("=", 1)[0].lstrip("+~")


def arm_overrides(arm: Mapping[str, Any], arguments: list[str]) -> list[str]:
    """The arm's ``key=sweep`` items, minus the keys the command line sets, then the command line."""
    given = {_key(a) for a in arguments}
    return [f"{k}={v}" for k, v in arm.items() if k not in given] + list(arguments)


def study_jobs(params: Mapping[str, Any] | None, arms: Mapping[str, Mapping[str, Any]], arguments: list[str],
               parser: OverridesParser) -> list[list[str]]:
    """Every job's overrides: for each arm in order, the product of params, the arm and the command
    line (the command line wins over both); a job listed by two arms runs once."""
    seen, jobs = set(), []
    base = [f"{k}={v}" for k, v in (params or {}).items()]
    for arm in arms.values():
        if not arm:          # an arm set to null (e.g. by study_smoke) is switched off
            continue
        items = arm_overrides(arm, arguments)
        given = {_key(a) for a in items}
        conf = [b for b in base if _key(b) not in given] + items
        for batch in BasicSweeper.split_arguments(parser.parse_overrides(conf), None):
            for job in batch:
                sig = tuple(sorted(job))
                if sig not in seen:
                    seen.add(sig)
                    jobs.append(job)
    return jobs


class StudySweeper(BasicSweeper):
    """The app's sweeper: Hydra's BasicSweeper, each config class composed once
    (:mod:`puma_bench.app.compose_cache`), whose job list is the union of ``arms`` when they are given
    (see :func:`study_jobs`)."""

    def __init__(self, max_batch_size: int | None = None, params: dict | None = None, arms: dict | None = None):
        super().__init__(max_batch_size=max_batch_size, params=params)
        self.arms = dict(arms or {})

    def setup(self, *, hydra_context: Any, task_function: Any, config: DictConfig) -> None:
        install(hydra_context)   # one compose per config class, not per job (puma_bench.app.compose_cache)
        super().setup(hydra_context=hydra_context, task_function=task_function, config=config)

    def sweep(self, arguments: list[str]) -> Any:
        if not self.arms:
            return super().sweep(arguments)
        parser = OverridesParser.create(config_loader=self.hydra_context.config_loader)
        jobs = study_jobs(self.params, self.arms, list(arguments), parser)
        n = self.max_batch_size or len(jobs)
        self.overrides = [jobs[i:i + n] for i in range(0, len(jobs), n)]
        sweep_dir = Path(self.config.hydra.sweep.dir)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(self.config, sweep_dir / "multirun.yaml")
        returns, start = [], 0
        while not self.is_done():
            batch = self.get_job_batch()
            results = self.launcher.launch(batch, initial_job_idx=start)
            for r in results:
                _ = r.return_value       # raise if a job failed, as the basic sweeper does
            start += len(batch)
            returns.append(results)
        return returns


def fixed_baselines(robot: str, scenario: str, n_uniform: int | None = None) -> dict[str, np.ndarray]:
    """{label: (n_obj,) IAE, rad} of the fixed gain vectors compared with every algorithm:

    * the best uniform gain vector: gains lo + s (hi - lo) for s on the grid of conf/validity.yaml
      (``budget.n_uniform`` points in (0, 1]), the one of highest HV w.r.t. the problem's reference
      point (as in ``puma_bench.checks.validity``); diverged gains excluded;
    * the paper's Table 1 gains, when the robot has them (PUMA 560) and they lie in the search space.
    The uniform family is uniform in the optimisers' variables (the stable space's unit squares, or the box)."""
    from puma_bench.checks.validity import load_settings
    from puma_bench.indicators.hypervolume import hypervolume

    sc = load_scenario(scenario, robot=robot)
    ref = hv_reference(sc)       # the same "auto" point as the runs (computed once per process)
    n = int(n_uniform or load_settings()["budget"]["n_uniform"])
    lo, hi = variable_box(sc)
    U = decode(lo + np.linspace(0.0, 1.0, n + 1)[1:, None] * (hi - lo), sc)
    F, D = evaluate(U, scenario=sc, return_diverged=True)
    hv = [hypervolume(f[None], ref) if not d else -1.0 for f, d in zip(F, D)]
    out = {"best uniform gains": np.asarray(F[int(np.argmax(hv))], float)}
    try:
        g = np.asarray(reference_gains("paper_table1", robot=robot), float)
    except (KeyError, ValueError):
        g = None
    inside = g is not None and g.shape == lo.shape and (
        contains(sc.space, g[None])[0] if sc.space is not None else bool(np.all(g >= lo) & np.all(g <= hi)))
    if inside:
        out["paper Table 1"] = np.asarray(evaluate(g[None], scenario=sc)[0], float)
    return out


def write_study_report(paths, out, cfg: Mapping[str, Any], question: Mapping[str, Any],
                       command: str | None = None) -> Path:
    """The study report: ``build_report`` with the validity check, the fixed baselines and the power
    statement first. ``cfg``: the study's ``study`` block (conf/experiment/study.yaml; its schema:
    ``settings.STUDY``), whose ``validity`` and ``simulate`` say whether the report runs the validity
    check and re-simulates the best run; ``question``: what the report compares
    (:func:`puma_bench.app.callbacks.report_question`: ``compare`` and ``baseline``, whose ``operators``
    level is the family every other is set against in the grid)."""
    from puma_bench.report import build_report
    from puma_bench.report.loading import load_runs

    cfg = check(cfg, STUDY, "study")
    study_question(question)   # before any work: the grid needs its baseline family
    validity, simulate = cfg["validity"], cfg["simulate"]
    t0 = time.perf_counter()
    loaded = load_runs(paths)      # read and verified once: the report is built from the same runs
    stages = {"loading": time.perf_counter() - t0}
    t0 = time.perf_counter()
    problems = sorted({(r.robot, r.scenario) for r in loaded[0]})
    pre = []
    power = {"a12": cfg["a12"], "power": cfg["power"], "alpha": cfg["alpha"]}
    notes, summary = {}, []
    if validity:
        from puma_bench.checks.validity import cached_section

        for robot, scenario in problems:   # every problem of the report, so that none is read unchecked
            section, passed = cached_section(robot, scenario, level=2)
            pre.append(section)
            summary.append(f"- {robot} × {scenario}: {'passes' if passed else '**fails**'} the validity "
                           "check.")
            if not passed:
                notes[f"{scenario} / {robot}"] = (
                    f"this problem **fails the validity check** (section *Validity of the "
                    f"problem: {robot} x {scenario}*): its results are not evidence"
                )
    fixed = {}
    for robot, scenario in problems:
        try:
            fixed[(scenario, robot)] = fixed_baselines(robot, scenario)
        except (KeyError, ValueError, FileNotFoundError) as err:
            pre.append(f"- fixed baselines of {robot} / {scenario} not computed: {err}")
    stages["validity and fixed baselines"] = time.perf_counter() - t0
    command = command or "python -m puma_bench.study " + " ".join(str(p) for p in paths) + f" --out {out}"
    appendix = {"validity": ("the validity check of every problem", "\n".join(pre))} if pre else {}
    preamble = ("## Validity\n\n" + "\n".join(summary) + "\n") if summary else ""
    return build_report(list(paths), out, compare=tuple(question["compare"]), baseline=question["baseline"],
                        simulate=simulate, preamble=preamble, appendix=appendix, power=power,
                        fixed_baselines=fixed, grid=True, problem_notes=notes,
                        equivalence_margin=cfg["margin"], title="The study", command=command, loaded=loaded,
                        stages=stages)


def study_question(question: Mapping[str, Any]) -> None:
    """ConfigError unless the report's question gives the ``operators`` level that every other family is
    set against in the grid (``hydra.callbacks.sweep_outputs.baseline.operators``)."""
    if "operators" not in question["baseline"]:
        raise ConfigError("hydra.callbacks.sweep_outputs.baseline.operators is missing: the study sets every "
                          "operator family against one (e.g. sbx_pm)")


class StudyOutputs(Callback):
    """After the study's multirun: ``report.md`` in the sweep folder, or ``study.report`` if set.
    ``compare``, ``baseline``: the report's question, as for every sweep (conf/config.yaml)."""

    def __init__(self, *, compare, baseline) -> None:
        self.question = report_question(compare, baseline)
        study_question(self.question)
        self._start = (time.time(), time.perf_counter())

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._start = (time.time(), time.perf_counter())

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep = Path(config.hydra.sweep.dir)
        block = OmegaConf.to_container(config.get("study") or {}, resolve=True)
        out = Path(block.get("report") or sweep / "report.md")
        try:
            print(f"report: {write_study_report([sweep], out, block, self.question)}")
        except ConfigError as err:   # the runs are kept: the report alone is `python -m puma_bench.study`
            print(f"puma_bench: error: no study report: {err} (every run is there: python -m puma_bench.study "
                  f"{sweep} --out <file.md>)", file=sys.stderr)
            return
        # the wall up to here: the runs and the report; the kernel is timed after it, not inside it
        wall = time.perf_counter() - self._start[1]
        try:
            runs, counts = simulated(sweep, self._start[0])
            print(clock_line(wall, runs, counts), flush=True)
        except (OSError, ValueError, KeyError) as err:   # a measurement, never the study's failure
            print(f"study: {wall / 60:.1f} min wall; the kernel's speed beside it was not measured ({err})")


#: entry-point group of the app's Hydra plugins (pyproject.toml): classes of the ``hydra_plugins``
#: namespace, which import this package; the package finds them by name and never imports them
PLUGIN_GROUP = "puma_bench.hydra_plugins"
# Used only when the entry points are missing (a plain checkout on sys.path, or an install made
# before they existed), as the back ends' built-ins are (puma_bench.optimise.backends)
_BUILTIN_PLUGINS = {
    "sweeper": "hydra_plugins.puma_bench_study:StudySweeper",
    "launcher": "hydra_plugins.puma_bench_study:PoolLauncher",
    "slurm_launcher": "hydra_plugins.puma_bench_study:GroupedSubmititLauncher",
}


def register_sweeper() -> None:
    """Make the app's sweeper and launcher (``hydra/sweeper=puma_bench``, ``hydra/launcher=puma_bench``,
    the defaults) instantiable: Hydra accepts plugins only from the ``hydra_plugins`` namespace and
    finds them by scanning it, which misses an editable install. They are loaded from the entry-point
    group :data:`PLUGIN_GROUP`, so that this package does not import the namespace that imports it."""
    eps = {ep.name: ep for ep in metadata.entry_points(group=PLUGIN_GROUP)}
    for name, value in _BUILTIN_PLUGINS.items():
        eps.setdefault(name, metadata.EntryPoint(name, value, PLUGIN_GROUP))
    for name in _BUILTIN_PLUGINS:
        Plugins.instance().register(eps[name].load())


def _verify(sweep: Path, k: int, seed: int) -> int:
    from puma_bench.run.verify import verify

    if k < 1:
        print(f"puma_bench.study: error: --verify must be a positive number of runs, got {k}", file=sys.stderr)
        return 2
    try:
        same, done = verify(sweep, k, seed=seed)
    except ValueError as err:
        print(f"puma_bench.study: error: {err}", file=sys.stderr)
        return 2
    return 0 if done and same == done else 1


def main(argv: list[str] | None = None) -> int:
    """``python -m puma_bench.study [SWEEP] [--out FILE]``: rewrite the study report from a finished
    study folder (its ``multirun.yaml`` gives the study block), without starting or checking a job.
    ``--verify K``: instead, re-run K of its runs drawn at random and say how many are bit-identical
    (:mod:`puma_bench.run.verify`; exit 1 if one differs)."""
    ap = argparse.ArgumentParser(
        prog="python -m puma_bench.study",
        description="Rewrite the study report from a finished study folder; no run is started.",
    )
    ap.add_argument("sweep", nargs="?", default="experiments/study", help="the study folder [experiments/study]")
    ap.add_argument("--out", default=None, help="the report (default: the study's study.report)")
    ap.add_argument("--baseline", action="append", default=None, metavar="FACTOR=LEVEL",
                    help="the level every other is set against (default: the study's own, from its multirun.yaml)")
    ap.add_argument("--verify", type=int, default=None, metavar="K",
                    help="re-run K runs drawn at random and compare them bit for bit with the recorded ones "
                         "(no report is written)")
    ap.add_argument("--verify-seed", type=int, default=0, metavar="S", help="seeds the draw of --verify [0]")
    a = ap.parse_args(argv)
    sweep = Path(a.sweep)
    if not (sweep / "multirun.yaml").is_file():
        print(f"puma_bench.study: error: {sweep}/multirun.yaml not found: not a study folder "
              "(run `python -m puma_bench experiment=study` first)", file=sys.stderr)
        return 2
    if a.verify is not None:
        return _verify(sweep, a.verify, a.verify_seed)
    from puma_bench.report.loading import question_of

    notes: list[str] = []   # said once the report is written: an error stays the only line
    study = OmegaConf.load(sweep / "multirun.yaml").get("study")
    if study is None:
        print(f"puma_bench.study: error: {sweep} is a sweep, not a study (its multirun.yaml has no study block); "
              f"its report: python -m puma_bench.report {sweep}", file=sys.stderr)
        return 2
    try:
        block = check(OmegaConf.to_container(study, resolve=False), STUDY, f"{sweep}/multirun.yaml: study")
        question = question_of(sweep, say=notes.append if a.baseline is None else None)
        if a.baseline is not None:
            question = {**question, "baseline": REPORT["baseline"](parse_levels(a.baseline, "--baseline"),
                                                                   "--baseline")}
        study_question(question)
    except ConfigError as err:
        print(f"puma_bench.study: error: {err}", file=sys.stderr)
        return 2
    out = Path(a.out or block["report"] or sweep / "report.md")
    try:
        check_output(out)
    except ConfigError as err:
        print(f"puma_bench.study: error: {err}", file=sys.stderr)
        return 2
    command = "python -m puma_bench.study " + " ".join([str(sweep), "--out", str(out)]
                                                        + [f"--baseline {b}" for b in (a.baseline or [])])
    report = write_study_report([sweep], out, block, question, command=command)
    for n in notes:
        print(f"puma_bench.study: note: {n}", file=sys.stderr)
    print(f"report: {report}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
