"""Hydra's ``run_job`` for the jobs of a lockstep group, without its defensive copies of the config.

Why not ``hydra.core.utils.run_job`` itself: it deep-copies the job's config twice (the task's config, then
the Hydra node's), beside the two masked copies of ``HydraConfig.set_config``. OmegaConf copies node by node,
about 20 ms for the study's config (470 nodes, 231 of them the robot's published parameters), so a job of a
small study cell paid about 120 ms of Hydra's machinery before its run of 60-200 ms (measured on this
2-core machine). A lockstep group (:mod:`puma_bench.app.gathering`) prepares its jobs one after another
in one process before running them together, so this cost is serial and repeated for every job.

:func:`run_job` does what ``run_job`` does, step for step, in the same order (Hydra 1.3,
``hydra/core/utils.py``): the same ``HydraConfig`` while the task runs, the same output folder, working
directory, job logging, ``.hydra/`` files (byte-identical, ``tests/app/test_lockstep_sweep.py``),
environment, callbacks and :class:`JobReturn`. Two things differ, neither visible to a task or a callback:

* the task's config is a pickled copy (:func:`puma_bench.app.config_copy.copy_config`), not a deep copy;
* ``JobReturn.hydra_cfg`` is the ``HydraConfig`` copy made for this job by ``set_config``, read-only as
  every job sees it, not a second copy of it.

Only the app's launcher calls it, and only for jobs gathered into a lockstep group; every other path (one
job at a time, ``hydra.launcher.lockstep=1``, Slurm, Hydra's own launchers) goes through Hydra's
``run_job``, the reference the tests compare against.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

from hydra import version
from hydra.core.hydra_config import HydraConfig
from hydra.core.utils import JobReturn, JobRuntime, JobStatus, configure_log, env_override
from hydra.core.utils import run_job as hydra_run_job  # the reference, for what is not lean (below)
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from .config_copy import copy_config


def _save_config(cfg, filename: str, output_dir: Path) -> None:
    # as hydra.core.utils._save_config writes it (a private function of Hydra's, so not imported)
    output_dir.mkdir(parents=True, exist_ok=True)
    with open(str(output_dir / filename), "w", encoding="utf-8") as file:
        file.write(OmegaConf.to_yaml(cfg))


def _flush_loggers() -> None:
    # as hydra.core.utils._flush_loggers: the logging module has no public call that flushes every handler
    for ref in logging._handlerList:  # type: ignore[attr-defined]
        try:
            ref().flush()
        except Exception:  # noqa: BLE001 - as Hydra: a handler that cannot flush does not stop the job
            pass


def run_job(*, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig,
            job_dir_key: str = "hydra.sweep.dir", job_subdir_key: str | None = "hydra.sweep.subdir") -> JobReturn:
    """``hydra.core.utils.run_job(hydra_context, task_function, config, job_dir_key, job_subdir_key)`` (see the
    module's docstring for the two copies it does not make)."""
    if config.hydra.job.chdir is None and not version.base_at_least("1.2"):
        # Hydra's default working directory under an old version_base comes with its deprecation warning
        return hydra_run_job(hydra_context=hydra_context, task_function=task_function, config=config,
                             job_dir_key=job_dir_key, job_subdir_key=job_subdir_key)
    if hydra_context is None:
        raise ValueError("run_job: hydra_context is required")
    callbacks = hydra_context.callbacks
    old_cwd = os.getcwd()
    hydra_config = HydraConfig.instance()
    orig_hydra_cfg = hydra_config.cfg
    hydra_config.set_config(config)   # the job's Hydra node, for interpolations in its folder's name
    output_dir = str(OmegaConf.select(config, job_dir_key))
    if job_subdir_key is not None:
        output_dir = os.path.join(output_dir, str(OmegaConf.select(config, job_subdir_key)))
    with read_write(config.hydra.runtime):
        with open_dict(config.hydra.runtime):
            config.hydra.runtime.output_dir = os.path.abspath(output_dir)
    hydra_config.set_config(config)
    chdir = None
    try:
        ret = JobReturn()
        task_cfg = copy_config(config)
        with read_write(task_cfg):
            with open_dict(task_cfg):
                del task_cfg["hydra"]
        ret.cfg = task_cfg
        hydra_cfg = hydra_config.cfg   # this job's own copy (set_config), read-only
        ret.hydra_cfg = hydra_cfg
        overrides = OmegaConf.to_container(config.hydra.overrides.task)
        assert isinstance(overrides, list)
        ret.overrides = overrides
        Path(output_dir).mkdir(parents=True, exist_ok=True)
        chdir = bool(hydra_cfg.hydra.job.chdir)   # unset: False from version_base 1.2 on (older: above)
        if chdir:
            os.chdir(output_dir)
            ret.working_dir = output_dir
        else:
            ret.working_dir = os.getcwd()
        configure_log(config.hydra.job_logging, config.hydra.verbose)
        if config.hydra.output_subdir is not None:
            hydra_output = Path(config.hydra.runtime.output_dir) / Path(config.hydra.output_subdir)
            _save_config(task_cfg, "config.yaml", hydra_output)
            _save_config(hydra_cfg, "hydra.yaml", hydra_output)
            _save_config(config.hydra.overrides.task, "overrides.yaml", hydra_output)
        with env_override(hydra_cfg.hydra.job.env_set):
            callbacks.on_job_start(config=config, task_function=task_function)
            try:
                ret.return_value = task_function(task_cfg)
                ret.status = JobStatus.COMPLETED
            except Exception as e:  # noqa: BLE001 - as Hydra: the job failed, its exception is its value
                ret.return_value = e
                ret.status = JobStatus.FAILED
        ret.task_name = JobRuntime.instance().get("name")
        _flush_loggers()
        callbacks.on_job_end(config=config, job_return=ret)
        return ret
    finally:
        hydra_config.cfg = orig_hydra_cfg
        if chdir:
            os.chdir(old_cwd)
