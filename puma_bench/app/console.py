"""What the app prints, in one place: paths as shown, a job's line prefix, and the before/after lines
of a step that may be slow (validation, merge, report)."""

from __future__ import annotations

import contextlib
import logging
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

#: a step that ends sooner than this (s) prints nothing before it; one that takes longer says so
SLOW = 1.0


def shown(path: Path) -> str:
    """A path as the console shows it: relative to the working directory when it lies below it, else
    absolute (the same rule for every path the app prints)."""
    path = Path(path).absolute()
    try:
        return str(path.relative_to(Path.cwd().absolute())) or "."
    except ValueError:
        return str(path)


def say(line: str) -> None:
    """Print one whole line at once and flush it: lines of jobs running in parallel processes
    (the app's launcher, joblib, submitit) then interleave by line, never within one."""
    sys.stdout.write(line + "\n")
    sys.stdout.flush()


#: a job's own lines, into its run folder's log file: Hydra's job logging (conf/hydra/job_logging/puma_bench.yaml)
#: gives the root logger that file and, for INFO, no console handler, so the console shows each line once
JOB_LOG = logging.getLogger("puma_bench.job")


def job_say(job: int | None) -> Callable[[str], None]:
    """A ``say`` for a job's lines: printed, with the job id first in a sweep (``[3] ...``; ``job`` None: a
    single run), and logged (:data:`JOB_LOG`, without the id: the log file is the job's own)."""
    prefix = "" if job is None else f"[{job}] "

    def out(line: str) -> None:
        say(prefix + line)
        JOB_LOG.info(line)

    return out


@contextlib.contextmanager
def own_log_say(job: int | None, log_file: Path) -> Iterator[Callable[[str], None]]:
    """:func:`job_say` for a job that runs in a thread beside others (a batch, :mod:`puma_bench.app.gathering`):
    its lines go to its own log file (appended, the format of conf/hydra/job_logging/puma_bench.yaml)
    through a logger of its own, not through the root logger that Hydra points at one job at a time."""
    prefix = "" if job is None else f"[{job}] "
    logger = logging.getLogger(f"{JOB_LOG.name}.batched.{id(log_file)}")
    logger.propagate = False
    logger.setLevel(logging.INFO)
    handler = logging.FileHandler(log_file, mode="a")
    handler.setFormatter(logging.Formatter(f"[%(asctime)s][{JOB_LOG.name}][%(levelname)s] - %(message)s"))
    logger.addHandler(handler)

    def out(line: str) -> None:
        say(prefix + line)
        logger.info(line)

    try:
        yield out
    finally:
        logger.removeHandler(handler)
        handler.close()


class Step:
    """Handle of :func:`slow_step`: set ``done`` to the text of the closing line."""

    def __init__(self):
        self.done = ""
        self.announced = False
        self.seconds = 0.0


@contextlib.contextmanager
def slow_step(before: str, out: Callable[[str], None] = say, after: bool = True) -> Iterator[Step]:
    """Say ``before ...`` once the step has run for :data:`SLOW` seconds, and, if it did, a closing line
    ``<step.done or before: done> (x.x s)``. A quick step prints nothing of its own, so short runs stay
    as quiet as before; a slow one is never silent for more than a second."""
    step = Step()
    lock = threading.Lock()
    finished = threading.Event()

    def announce():
        with lock:
            if not finished.is_set():
                step.announced = True
                out(f"{before} ...")

    timer = threading.Timer(SLOW, announce)
    timer.daemon = True
    t0 = time.perf_counter()
    timer.start()
    try:
        yield step
    finally:
        with lock:
            finished.set()
        timer.cancel()
        timer.join()   # no thread of ours left behind: the app's launcher forks only from a one-thread process
    step.seconds = time.perf_counter() - t0
    if step.announced and after:   # not after an exception: its own message says what happened
        out(f"{step.done or before + ': done'} ({step.seconds:.1f} s)")
