"""The cores this process may run on: its CPU affinity (a Slurm or ``taskset`` allocation counts,
not the machine's total). Read by the evaluator threads (:mod:`puma_bench.core.threads`), the app's
launcher and the report's figure workers (:mod:`puma_bench.report.figures`); :func:`in_threads`
maps over them."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - no sched_getaffinity on this platform
        return max(1, os.cpu_count() or 1)


def in_threads(fn, items) -> list:
    """``[fn(x) for x in items]``, in order, on one thread per core: reading parquet, hashing files and
    moocore's indicators release the GIL (measured: 100 runs' IGD+ 17.8 s on one thread)."""
    items = list(items)
    n = min(available_cores(), len(items))
    if n <= 1:
        return [fn(x) for x in items]
    with ThreadPoolExecutor(n, thread_name_prefix="in_threads") as ex:
        return list(ex.map(fn, items))
