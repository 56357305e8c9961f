"""What the app prints, in one place: paths as shown, a job's line prefix, and the before/after lines
of a step that may be slow (validation, merge, report)."""

from __future__ import annotations

import contextlib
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


def job_say(job: int | None) -> Callable[[str], None]:
    """A ``say`` that prefixes each line with the job id, ``[3] ...``, in a sweep (``job`` None: a single run)."""
    if job is None:
        return say
    return lambda line: say(f"[{job}] {line}")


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
