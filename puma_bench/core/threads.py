"""How many evaluator threads a job gets: ``num_threads: auto`` resolved at job start.

The cores are those this process may run on (``os.sched_getaffinity``: a Slurm or ``taskset``
allocation counts, not the machine's total). How many jobs share them depends on the launcher
that runs the sweep (Hydra's ``HydraConfig`` names it, ``hydra.launcher._target_``):

* no launcher (a single run) or Hydra's basic launcher: one job at a time, so the job takes every
  core (the kernel's ``prange`` over blocks of individuals);
* the app's launcher (``puma_bench.app.launcher``, the default): ``cores //`` the jobs it runs at once,
  which it sets in each worker (one job at a time in the app's process: every core);
* joblib: ``n_jobs`` jobs at once (``-1`` or unset = one per core), so each job gets
  ``cores // n_jobs`` threads, at least one: one thread per job when the jobs fill the cores;
* submitit (Slurm or local): the ``cpus_per_task`` the launcher asked for (its default is 1);
* any other launcher: one thread (it may run jobs side by side; never oversubscribe).

The kernel's blocks are independent and each is computed by the same code whatever thread runs
it, so results do not depend on the thread count (tested: ``tests/core/test_threads.py``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from .cores import available_cores

#: jobs the app's launcher (puma_bench.app.launcher) runs at once, set in each of its workers
JOBS_AT_ONCE = "PUMA_BENCH_JOBS_AT_ONCE"


def threads_per_job(jobs_at_once: int, cores: int | None = None) -> int:
    """Evaluator threads of each of ``jobs_at_once`` jobs sharing the cores: ``cores // jobs``, at least 1."""
    return max(1, (available_cores() if cores is None else int(cores)) // max(1, int(jobs_at_once)))


def resolve_num_threads(value: Any, launcher: Mapping | None = None, cores: int | None = None) -> int:
    """The evaluator's thread count for a job: ``value`` itself if it is an integer, else (``auto``)
    from the launcher's config ``launcher`` (``hydra.launcher``; None for a single run)."""
    if value != "auto":
        return int(value)
    cores = available_cores() if cores is None else int(cores)
    target = str((launcher or {}).get("_target_", "")) if launcher is not None else ""
    if launcher is None or target.endswith("BasicLauncher"):
        return cores
    if target.endswith("PoolLauncher"):
        at_once = os.environ.get(JOBS_AT_ONCE, "1")
        return threads_per_job(int(at_once) if at_once.isdigit() else 1, cores)
    if "joblib" in target.lower():
        n_jobs = (launcher or {}).get("n_jobs") or -1
        n_jobs = int(n_jobs)
        # joblib's negative n_jobs count from the cores: -1 = all of them, -2 = all but one, ...
        parallel = max(1, cores + 1 + n_jobs) if n_jobs < 0 else min(n_jobs, cores)
        return max(1, cores // max(1, parallel))
    if "submitit" in target.lower():
        return max(1, int((launcher or {}).get("cpus_per_task") or 1))
    return 1
