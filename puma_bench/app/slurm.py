"""``hydra/launcher=puma_bench_slurm``: Hydra's submitit Slurm launcher, ``group_size`` jobs per array task.

Why. The study's jobs are small (72 to 4,160 evaluations, seconds each), and each Slurm array task pays
a scheduling slot, an interpreter start and the imports (Hydra, pymoo, Pinocchio; several seconds), so
one task per job spends more time starting than computing. Here one array task runs ``group_size``
consecutive jobs of the batch, in lockstep (``lockstep: true``, the default: prepared one after another,
then run together, one kernel call per round of their candidates, :mod:`puma_bench.app.gathering`; the
same bits as one by one), each prepared through Hydra's ``run_job`` exactly as
``hydra/launcher=submitit_slurm`` runs its one job (:meth:`BaseSubmititLauncher.__call__`): the same
config, job number, run folder and log file per job, so the same bits; a finished job is skipped by the
app (``summary.json`` with the same config digest), so a resume works per job, not per group. A job that
raises is recorded as failed (Hydra's ``run_job``) and the task goes on with the next job of its group.

Every other key is ``submitit_slurm``'s (this config extends Hydra's ``SlurmQueueConf``), with
``array_parallelism`` (at most that many tasks of an array running at once; submitit's default 256).
``group_size: 1`` is ``submitit_slurm`` itself: one task per job. A task that is
preempted or times out is never resubmitted by submitit (its callable, a group, has no ``checkpoint``
as Hydra's launcher has, whatever ``max_num_timeout`` says): run the same command again, which
resumes the jobs that did not finish.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, filter_overrides
from omegaconf import OmegaConf

from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf, SlurmQueueConf
from hydra_plugins.hydra_submitit_launcher.submitit_launcher import SlurmLauncher

from . import gathering

log = logging.getLogger(__name__)

NAME = "puma_bench_slurm"   # the option of the hydra/launcher group


@dataclass
class GroupedSlurmConf(SlurmQueueConf):
    _target_: str = "hydra_plugins.puma_bench_study.GroupedSubmititLauncher"
    group_size: int = 1   # jobs run in one Slurm array task
    lockstep: bool = True  # a task's jobs run together in lockstep (puma_bench.app.gathering), else one by one
    # the local launchers' key, which conf/experiment/study.yaml sets (a schema of Hydra's refuses an unknown
    # key, so submitit_slurm cannot run the study): accepted and unused, a task's threads are cpus_per_task
    n_jobs: Any | None = None


def register() -> None:
    """Make ``hydra/launcher=puma_bench_slurm`` an option (Hydra's ConfigStore; the Slurm tasks receive it
    with Hydra's singletons, so their own compose of a job's config finds it too)."""
    ConfigStore.instance().store(group="hydra/launcher", name=NAME, node=GroupedSlurmConf, provider="puma_bench")


def groups(n_jobs: int, group_size: int) -> list[range]:
    """The batch's job positions in consecutive groups of ``group_size`` (the last one may be shorter)."""
    if group_size < 1:
        raise ValueError(f"hydra.launcher.group_size={group_size}: give an integer >= 1")
    return [range(i, min(i + group_size, n_jobs)) for i in range(0, n_jobs, group_size)]


class GroupedSubmititLauncher(SlurmLauncher):
    """:class:`SlurmLauncher` whose array tasks each run a group of jobs (see the module's docstring)."""

    def __init__(self, group_size: int = 1, n_jobs: Any = None, lockstep: bool = True, **params: Any) -> None:
        super().__init__(**params)
        self.group_size = int(group_size)
        self.lockstep = bool(lockstep)
        groups(1, self.group_size)   # a bad group_size is refused when the sweep starts, before any folder

    def run_group(self, jobs: list[tuple]) -> list[JobReturn]:
        """One array task: each job's ``__call__`` arguments in turn (as submitit_slurm's task runs one); with
        ``lockstep``, the jobs are prepared in turn and then run together (:mod:`puma_bench.app.gathering`)."""
        if not self.lockstep or len(jobs) == 1:
            return [self(*job) for job in jobs]
        with gathering.gather() as group:
            rets = [self(*job) for job in jobs]
        gathering.settle(rets, group.run())   # a run that exited is a failed job of the array, as one alone
        return rets

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        import submitit  # as Hydra's launcher does: the plugin scan stays fast

        assert self.config is not None and len(job_overrides) > 0
        # the executor as SlurmLauncher.launch builds it (same folder, resources, parameter names)
        params = dict(self.params)
        executor = submitit.AutoExecutor(cluster="slurm", folder=params.pop("submitit_folder"),
                                         **{f"slurm_{k}": params.pop(k) for k in ("max_num_timeout",) if k in params})
        base = set(OmegaConf.structured(BaseQueueConf).keys())
        executor.update_parameters(**{k if k in base else f"slurm_{k}": v for k, v in params.items()})
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        if "mode" in self.config.hydra.sweep:   # as Hydra's launcher: the sweep folder's permissions
            os.chmod(sweep_dir, mode=int(str(self.config.hydra.sweep.mode), 8))
        state = Singleton.get_state()
        jobs = []
        for i, overrides in enumerate(job_overrides):
            idx = initial_job_idx + i
            jobs.append((list(overrides), "hydra.sweep.dir", idx, f"job_id_for_{idx}", state))
        parts = groups(len(jobs), self.group_size)
        log.info(f"Submitit 'slurm' sweep output dir : {self.config.hydra.sweep.dir}; {len(jobs)} jobs in "
                 f"{len(parts)} array tasks of up to {self.group_size} jobs")
        for i, (overrides, *_rest) in enumerate(jobs):
            log.info(f"\t#{initial_job_idx + i} : {' '.join(filter_overrides(overrides))}")
        tasks = executor.map_array(self.run_group, [[jobs[k] for k in part] for part in parts])
        return [r for t in tasks for r in t.results()[0]]
