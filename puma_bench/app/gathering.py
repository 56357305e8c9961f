"""A worker's jobs run as one batch: the jobs are prepared one after another through Hydra, as every launcher
runs them (config, folder, ``.hydra/``, job logging; :func:`puma_bench.app.lean_job.run_job`), then run together
in lockstep (:mod:`puma_bench.run.lockstep`: one thread per run, one kernel call per round of their candidates).

While :func:`gather` is active, the app's task (:func:`puma_bench.app.cli._task`) does not run its job: it
locks the run folder, prepares the job and hands it to the :class:`Gathering`, which returns a
:class:`Deferred` as the job's value; :meth:`Gathering.run` then runs them all and releases every folder.
Hydra's job machinery is never entered from two threads: its state (``HydraConfig``, the root logger's
file) belongs to one job at a time, so a batched job says its lines into its own log file
(:func:`puma_bench.app.console.own_log_say`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from hydra.core.utils import JobStatus

from puma_bench.run.lockstep import Member, problem_key, run_batch, shared_evaluate

from .console import own_log_say

_GATHERING: Gathering | None = None


@dataclass(frozen=True)
class Deferred:
    """The value a gathered job returns at first: which outcome of :meth:`Gathering.run` is its own."""

    index: int


class Gathering:
    """The jobs prepared so far, each with its folder's lock, to be run together."""

    def __init__(self) -> None:
        self.jobs: list[tuple[Any, Any]] = []

    def add(self, job, lock) -> Deferred:
        self.jobs.append((job, lock))
        return Deferred(len(self.jobs) - 1)

    def run(self) -> list[Member]:
        """Run the gathered jobs in lockstep, one :class:`Member` each (its ``result``, the job's final HV, or
        its ``error``), in the order they were added; every folder is released, whatever happens."""
        first: dict[str, dict] = {}
        members = []
        for job, lock in self.jobs:
            key = problem_key(job.plain)
            first.setdefault(key, job.plain)
            members.append(Member(key=key, work=lambda evaluate, job=job, lock=lock: _run(job, lock, evaluate)))
        try:
            run_batch(members, lambda key: shared_evaluate(first[key]))
        finally:
            for _, lock in self.jobs:
                lock.release()   # idempotent: each run released its own as it ended
        return members


def _run(job, lock, evaluate) -> float:
    try:
        with own_log_say(job.job_num, job.run_dir / "puma_bench.log") as say:
            return job.run(evaluate, say=say)
    finally:
        lock.release()


def settle(rets: list, outcomes: list[Member]) -> Any:
    """The gathered jobs' Hydra ``JobReturn``s get their runs' outcomes (the value, or the error as Hydra keeps
    a failed job's); returns the exit code of a run that exited (e.g. the disk is full), else None."""
    code = None
    for ret in rets:
        d = ret._return_value
        if ret.status != JobStatus.COMPLETED or not isinstance(d, Deferred):
            continue
        out = outcomes[d.index]
        if isinstance(out.error, SystemExit) and code is None:
            code = out.error.code
        if out.error is not None:
            ret.status = JobStatus.FAILED
        ret.return_value = out.error if out.error is not None else out.result
    return code


def collecting() -> Gathering | None:
    """The active gathering, or None: the task runs its job at once."""
    return _GATHERING


@contextlib.contextmanager
def gather() -> Iterator[Gathering]:
    """Jobs run in this block are gathered (see the module's docstring)."""
    global _GATHERING
    if _GATHERING is not None:
        raise RuntimeError("gather(): already gathering")
    _GATHERING = Gathering()
    try:
        yield _GATHERING
    finally:
        _GATHERING = None
