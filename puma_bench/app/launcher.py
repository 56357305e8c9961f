"""The app's launcher (``conf/hydra/launcher/puma_bench.yaml``, the default of every sweep): the jobs
of a sweep on every core, in worker processes forked from this one.

Why not Hydra's launchers as they are:

* the basic launcher runs one job after another in this process. Its kernel threads use every core
  while a generation is simulated, but pymoo's mating and survival and our indicators are serial,
  so one core of two idles through more than half of a run (measured 2026-12-16, per generation
  at pop 100: 26 + 17 ms of serial work beside 34 ms of two-thread simulation);
* joblib starts its loky workers as fresh interpreters: each imports Hydra, pymoo, Pinocchio,
  rerun and loads the kernel again (about 7 s of a 10-run sweep on this 2-core machine), and a
  kernel compiled for the first time is compiled by every worker at once.

Here the parent forks ``n_jobs`` workers, which inherit its imports (Hydra, the app, the composed
configs) and import the run's modules side by side; a serial kernel that is not in numba's cache
yet is compiled once, in the parent, before the fork, saying so first. Each worker runs whole jobs through Hydra's
``run_job``, exactly as the basic launcher does (same configs, same job numbers, same folders; the jobs of a
lockstep group through :func:`puma_bench.app.lean_job.run_job`, the same steps without its config copies), one
evaluator thread each when the workers fill the cores (``puma_bench.core.threads``). A batch of one job,
or ``n_jobs: 1``, runs in this process like the basic launcher. The kernel's results do not depend
on the thread count, so a sweep's tables are the same bits under every launcher
(``tests/core/test_threads.py``).

Fork, not spawn, saves the interpreter start and the imports the parent has made; it is safe here
because the parent has started no thread pool that a child would need: numba's threading layer is
never started in the parent by us (only the serial kernel may be compiled there), and if something
else started it the jobs run one after another instead; rerun starts its threads only when a
recording stream is created, which the parent does after the jobs (the merge), and registers its
own after-fork cleanup. Linux only; elsewhere (macOS's system frameworks do not
survive a fork, Windows has none) the jobs run one after another, as with the basic launcher.
"""

from __future__ import annotations

import importlib
import logging
import multiprocessing
import os
import sys
import threading
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.core.utils import JobReturn, configure_log, filter_overrides, run_job, setup_globals
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, open_dict

from puma_bench.core.lifecycle import die_with_parent, fork_blocker
from puma_bench.core.threads import JOBS_AT_ONCE, available_cores, threads_per_job  # JOBS_AT_ONCE: read in a worker

from . import gathering, lean_job
from .console import say

log = logging.getLogger(__name__)

# jobs per lockstep group with lockstep: auto. A group is one thread per run in one process: 16 keeps its
# threads and memory small while a round's kernel call holds 16 populations; a 2,460-job study makes 154
# groups, enough for the workers to share the load as groups of unequal cost end
LOCKSTEP_AUTO = 16

_ACTIVE: PoolLauncher | None = None   # the launcher whose jobs a forked worker runs (inherited by fork)


def jobs_at_once(n_jobs: Any, n_batch: int, cores: int | None = None) -> int:
    """Workers for a batch of ``n_batch`` jobs: ``n_jobs`` (``auto``: one per core), at most one per job."""
    n = (available_cores() if cores is None else cores) if n_jobs == "auto" else int(n_jobs)
    return max(1, min(n, n_batch))


class _Exit:
    """A job that raised SystemExit (e.g. its run folder is locked by another call): the code, sent back
    to the parent, which exits with it as the basic launcher would."""

    def __init__(self, code: Any):
        self.code = code


def _worker_init(workers: int) -> None:
    os.environ[JOBS_AT_ONCE] = str(workers)
    die_with_parent()   # a worker of this call exits when the app's process dies (puma_bench.core.lifecycle)


def _job(idx: int, overrides: list[str]) -> JobReturn | _Exit:
    assert _ACTIVE is not None, "a puma_bench launcher worker runs only in a process forked by launch()"
    try:
        return _ACTIVE.run_one(idx, overrides)
    except SystemExit as exc:
        return _Exit(exc.code)


def _group(idx: int, overrides: list[list[str]]) -> tuple[list[JobReturn], _Exit | None]:
    assert _ACTIVE is not None, "a puma_bench launcher worker runs only in a process forked by launch()"
    return _ACTIVE.run_group(idx, overrides)


def lockstep_groups(n_jobs: int, workers: int, size: Any) -> list[range]:
    """The jobs 0..n_jobs-1 cut into consecutive groups of near-equal size, each run in lockstep: at least one
    per worker, each of at most ``size`` jobs (``auto``: :data:`LOCKSTEP_AUTO`)."""
    given = size
    size = LOCKSTEP_AUTO if size == "auto" else int(size)
    if size < 1:
        raise ValueError(f"hydra.launcher.lockstep must be auto or an integer >= 1, got {given!r}")
    count = max(min(workers, n_jobs), -(-n_jobs // size))
    edges = [round(i * n_jobs / count) for i in range(count + 1)]
    return [range(a, b) for a, b in zip(edges, edges[1:]) if b > a]


def _compile_once(config: DictConfig, threads_per_job: int) -> None:
    """The serial kernel, when the jobs will use it and it is not yet in numba's cache, is compiled here,
    once, saying so first, before the fork: the workers then load it from the cache instead of each
    compiling it at the same time. A cached kernel is left to the workers, which load it (and import
    the run's modules) side by side on their cores. The parallel kernel (jobs of several threads) is
    never touched here: loading it starts numba's threading layer, which must not run in a process
    that forks; its workers compile or load it themselves."""
    if config.get("evaluator") != "numba" or threads_per_job != 1:
        return
    from puma_bench.dynamics import kernel

    if not kernel.is_compiled_cached(parallel=False):
        say("compiling the simulation kernel (first run only) ...")
        say(f"compiled in {kernel.warmup(parallel=False):.1f} s")


def _warm_up_sweep_end() -> None:
    """Import what the sweep's end needs in this process (the report: pandas, scipy, matplotlib; about 4 s),
    while the workers run the jobs, so that the report starts at once when they are done."""
    try:
        importlib.import_module("puma_bench.report.markdown")
    except Exception:  # noqa: BLE001 - only a head start: the callback imports it again and reports the error
        pass


class PoolLauncher(Launcher):
    """``n_jobs`` jobs at once (``auto``: one per core of this process's CPU affinity) in forked workers, in
    groups of up to ``lockstep`` jobs run in lockstep (:mod:`puma_bench.app.gathering`; 1: one job at a time)."""

    def __init__(self, n_jobs: Any = "auto", lockstep: Any = "auto") -> None:
        super().__init__()
        self.n_jobs = n_jobs
        self.lockstep = lockstep
        self.config: DictConfig | None = None
        self.task_function: TaskFunction | None = None
        self.hydra_context: HydraContext | None = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config, self.hydra_context, self.task_function = config, hydra_context, task_function

    def run_one(self, idx: int, overrides: Sequence[str], lean: bool = False) -> JobReturn:
        """One job, as Hydra's basic launcher runs it (same config, job id and number, folders); ``lean``: through
        :func:`puma_bench.app.lean_job.run_job` (a lockstep group's jobs), else Hydra's ``run_job``."""
        assert self.config is not None and self.hydra_context is not None and self.task_function is not None
        sweep_config = self.hydra_context.config_loader.load_sweep_config(self.config, list(overrides))
        with open_dict(sweep_config):
            sweep_config.hydra.job.id = idx
            sweep_config.hydra.job.num = idx
        HydraConfig.instance().set_config(sweep_config)
        runner = lean_job.run_job if lean else run_job
        ret = runner(hydra_context=self.hydra_context, task_function=self.task_function, config=sweep_config,
                     job_dir_key="hydra.sweep.dir", job_subdir_key="hydra.sweep.subdir")
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        return ret

    def run_group(self, idx: int, overrides: Sequence[Sequence[str]]) -> tuple[list[JobReturn], _Exit | None]:
        """Jobs ``idx``, ``idx + 1``, ... as one lockstep group: prepared one by one through Hydra, then run
        together. A job that exits while being prepared (its folder is locked) stops the group there, as the basic
        launcher starts no job after it; the jobs prepared before it still run."""
        rets: list[JobReturn] = []
        stop = None
        with gathering.gather() as jobs:
            for i, o in enumerate(overrides):
                try:
                    rets.append(self.run_one(idx + i, o, lean=True))
                except SystemExit as exc:
                    stop = _Exit(exc.code)
                    break
        code = gathering.settle(rets, jobs.run())
        return rets, (_Exit(code) if code is not None else None) or stop

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        global _ACTIVE
        setup_globals()
        assert self.config is not None
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        Path(str(self.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)
        workers = jobs_at_once(self.n_jobs, len(job_overrides))
        blocker = fork_blocker() if workers > 1 else None   # e.g. an earlier one-job batch ran the threaded kernel
        if blocker:
            log.info(f"{blocker}, which must not fork: one job at a time")
            workers = 1
        log.info(f"Launching {len(job_overrides)} jobs locally, {workers} at a time")
        for i, overrides in enumerate(job_overrides):
            log.info(f"\t#{initial_job_idx + i} : {' '.join(filter_overrides(overrides))}")
        groups = lockstep_groups(len(job_overrides), workers, self.lockstep) if self.lockstep != 1 else None
        if workers == 1:
            os.environ[JOBS_AT_ONCE] = "1"
            if groups is None:
                return [self.run_one(initial_job_idx + i, o) for i, o in enumerate(job_overrides)]
            out: list[JobReturn] = []
            for g in groups:
                rets, stop_at = self.run_group(initial_job_idx + g.start, [job_overrides[i] for i in g])
                out += rets
                if stop_at is not None:
                    raise SystemExit(stop_at.code)
            return out
        num_threads = self.config["num_threads"]   # a job's threads (puma_bench.core.threads)
        threads = threads_per_job(workers) if num_threads == "auto" else int(num_threads)
        sys.stdout.flush()   # a line buffered here would be printed again by every worker
        sys.stderr.flush()
        _compile_once(self.config, threads)
        _ACTIVE = self
        stop: list[_Exit] = []
        warm: threading.Thread | None = None
        try:
            with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                                     initializer=_worker_init, initargs=(workers,)) as pool:
                if groups is None:
                    futures = [pool.submit(_job, initial_job_idx + i, list(o)) for i, o in enumerate(job_overrides)]
                else:
                    futures = [pool.submit(_group, initial_job_idx + g.start, [list(job_overrides[i]) for i in g])
                               for g in groups]
                # every worker is forked by the first submit (fork context): a thread is safe from here on
                warm = threading.Thread(target=_warm_up_sweep_end, name="puma_bench-warm-up", daemon=True)
                warm.start()
                try:
                    for f in as_completed(futures):
                        if f.cancelled():
                            continue
                        r = f.result()   # a worker that died raises BrokenProcessPool here
                        if isinstance(r, tuple):   # a lockstep group: its jobs' returns, and its exit if one exited
                            r = r[1]
                        if isinstance(r, _Exit) and not stop:
                            stop.append(r)   # as the basic launcher stops at such a job: start no other
                            for g in futures:
                                g.cancel()
                except BaseException:   # Ctrl-C (the workers get it too) or a dead worker: start no other job
                    for g in futures:
                        g.cancel()
                    raise
        finally:
            _ACTIVE = None
            if warm is not None:
                warm.join()   # no import in progress when this process forks again (a later batch)
        if stop:
            raise SystemExit(stop[0].code)
        if groups is None:
            return [f.result() for f in futures]
        return [ret for f in futures for ret in f.result()[0]]
