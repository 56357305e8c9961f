"""numba's on-disk cache, one folder per CPU target: :func:`njit` is ``numba.njit`` whose cached machine
code goes to ``<base>/puma_bench-<cpu>-<hash>/`` (:func:`cache_dir`).

Why. numba keys each cached overload on the CPU it was compiled for (the index key holds
``codegen.magic_tuple()``: LLVM triple, CPU name, CPU features; numba/core/caching.py, 0.68), but every
CPU's entry lives in the same index file (``*.nbi``) and the same numbered data files (``*.nbc``). A
process updates the index by reading it, adding its entry and writing it back, and it picks the data
file's number from what it has read. On a cluster whose nodes share a file system (the venv, or
``NUMBA_CACHE_DIR``, on NFS), two nodes of different CPUs that compile at the same time both read an
index without their entry, both pick ``*.1.nbc``, and the last writer wins: one entry is lost (a
recompile) or, worse, the index points one CPU at the other's machine code (an illegal instruction).
One folder per CPU target keeps every index and data file to nodes that compile the same code; nodes
of the same CPU that race write the same bytes.

Where. ``<base>`` is ``NUMBA_CACHE_DIR`` when set (numba's own variable, read by numba at import), else
numba's default place: the ``__pycache__`` folder next to the module when it is writable, else numba's
per-user cache folder (``~/.cache/numba`` on Linux). The CPU target is numba's, which
:mod:`puma_bench.core.cpu_target` pins to x86-64-v3 through ``NUMBA_CPU_NAME`` / ``NUMBA_CPU_FEATURES``
(the opt-in host target, e.g. AVX-512, gets a folder of its own). Only the functions decorated with
:func:`njit` use it: numba's ``config.CACHE_DIR`` is set while numba picks their cache locator (at
decoration) and restored after, so other numba code in the process keeps numba's defaults.
"""

from __future__ import annotations

import functools
import hashlib
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numba
from numba.core import config, registry
from numba.misc.appdirs import AppDirs  # numba's own choice of the per-user cache folder

PREFIX = "puma_bench-"


@functools.cache
def cpu_target() -> str:
    """``<cpu name>-<12 hex digits>``: numba's CPU name and a hash of its whole codegen key (LLVM triple,
    CPU name, CPU features), the part of numba's cache key that says which machine code it is."""
    triple, name, features = registry.cpu_target.target_context.codegen().magic_tuple()
    digest = hashlib.sha256("\0".join((triple, name, features)).encode()).hexdigest()[:12]
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name) or "cpu"
    return f"{safe}-{digest}"


def _writable(folder: Path) -> bool:
    """True if ``folder`` exists and is writable, or can be made (its nearest existing parent is writable)."""
    p = folder
    while not p.exists():
        if p.parent == p:
            return False
        p = p.parent
    return p.is_dir() and os.access(p, os.W_OK | os.X_OK)


def base_dir(module_file: str | os.PathLike) -> Path:
    """Where numba would put the cache of ``module_file``'s functions (see the module's docstring)."""
    if config.CACHE_DIR:
        return Path(config.CACHE_DIR)
    in_tree = Path(module_file).resolve().parent / "__pycache__"
    if _writable(in_tree):
        return in_tree
    return Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)


def cache_dir(module_file: str | os.PathLike) -> Path:
    """The cache folder of this CPU target for ``module_file``'s functions: ``<base>/puma_bench-<cpu target>``."""
    return base_dir(module_file) / f"{PREFIX}{cpu_target()}"


@contextmanager
def _cache_dir_set(folder: Path):
    old = config.CACHE_DIR
    config.CACHE_DIR = str(folder)
    try:
        yield
    finally:
        config.CACHE_DIR = old


def njit(*args: Any, **options: Any):
    """``numba.njit`` (same arguments), the cache of this CPU target (:func:`cache_dir`) when ``cache=True``."""
    if args and callable(args[0]):
        return njit(**options)(args[0])

    def decorate(fn):
        if not options.get("cache"):
            return numba.njit(*args, **options)(fn)
        with _cache_dir_set(cache_dir(fn.__code__.co_filename)):
            return numba.njit(*args, **options)(fn)   # numba picks the function's cache folder here

    return decorate
