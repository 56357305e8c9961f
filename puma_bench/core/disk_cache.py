"""Arrays computed once per machine and kept on disk: :func:`cached_arrays`.

Why. Some set-up results take seconds and depend only on a few numbers and on our code, e.g. the base
region of the stable gain space (~2.5 s, :func:`puma_bench.model.stable_gains.base_region`), which every
process of the app (a single run, each sweep, each test's run) would otherwise compute again.

Where: ``PUMA_BENCH_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/puma_bench`` (``~/.cache/puma_bench``), one
folder per kind of result. A file is named by the SHA-256 of everything its content depends on: the
key's numbers, the bytes of the source files that compute it, numpy's version and the SIMD loops numpy
dispatches to here (:mod:`puma_bench.core.cpu_target`), so a change of any of them is another file, and
the result is the same bits as computed. A file is trusted only if it holds that name and the SHA-256 of
its own arrays; otherwise it is computed again (and the file replaced: the folder is ours). It is
written to a temporary name and renamed, so processes that race write the same bytes and a reader never
sees half a file. A folder that cannot be written only means computing every time. Each folder keeps the
:data:`KEEP` files used last (a file read is marked used; a write drops the rest), so that a code change, which
names every result anew, leaves no growing pile of files behind.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import zipfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

Arrays = dict[str, np.ndarray]

# Files kept per folder: the base region of each (robot, scenario) margins a user runs, the validity section of each
# problem, with room for several code versions (a file is tens of kB).
KEEP = 64


def cache_root() -> Path:
    """``PUMA_BENCH_CACHE_DIR``, else ``$XDG_CACHE_HOME/puma_bench``, else ``~/.cache/puma_bench``."""
    if os.environ.get("PUMA_BENCH_CACHE_DIR"):
        return Path(os.environ["PUMA_BENCH_CACHE_DIR"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "puma_bench"


def _numpy_dispatch() -> list[str]:
    from numpy._core._multiarray_umath import __cpu_features__  # numpy is imported: no cost

    return sorted(k for k, on in __cpu_features__.items() if on)


def digest(key: Mapping[str, Any], sources: Sequence[Path]) -> str:
    """SHA-256 (hex) of what a cached result depends on (see the module's docstring)."""
    h = hashlib.sha256(json.dumps({"key": key, "numpy": np.__version__, "dispatch": _numpy_dispatch()},
                                  sort_keys=True).encode())
    for src in sources:
        h.update(Path(src).read_bytes())
    return h.hexdigest()


def arrays_sha(arrays: Arrays) -> str:
    """SHA-256 (hex) of named arrays: each name, dtype, shape and bytes, in name order (also the report's runs
    table's, :mod:`puma_bench.report.runs_table`)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _read(path: Path, name: str) -> Arrays | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):   # absent, truncated, not an npz
        return None
    meta = arrays.pop("_meta", None)
    if meta is None or meta.shape != (2,) or str(meta[0]) != name or str(meta[1]) != arrays_sha(arrays):
        return None
    return arrays


def cached_arrays(kind: str, key: Mapping[str, Any], sources: Sequence[Path], compute: Callable[[], Arrays]) -> Arrays:
    """``compute()``'s arrays, from ``<cache_root>/<kind>/<digest>.npz`` when a verified copy is there."""
    name = digest(key, sources)
    path = cache_root() / kind / f"{name}.npz"
    found = _read(path, name)
    if found is not None:
        mark_used(path)
        return found
    arrays = {k: np.asarray(v) for k, v in compute().items()}
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")   # a name only this process makes
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as fh:
            np.savez(fh, _meta=np.array([name, arrays_sha(arrays)]), **arrays)
        os.replace(tmp, path)
        prune(path.parent, ".npz", KEEP)
    except OSError:   # a read-only home, a full disk: computed every time, nothing else changes
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
    return arrays


def mark_used(path: Path) -> None:
    """Mark a file used now (its mtime: what :func:`prune` keeps by)."""
    try:
        os.utime(path)
    except OSError:   # a read-only cache: nothing is pruned there either
        pass


def prune(folder: Path, suffix: str, keep: int) -> None:
    """Keep the ``keep`` files of ``folder`` used last, of those named as this cache names them (a SHA-256 in hex
    and ``suffix``); never another file (also the runs table's folder, :mod:`puma_bench.report.runs_table`)."""
    ours = [p for p in folder.glob(f"*{suffix}") if re.fullmatch("[0-9a-f]{64}", p.name.removesuffix(suffix))]
    try:
        ours.sort(key=lambda p: p.stat().st_mtime_ns, reverse=True)
        for p in ours[keep:]:
            p.unlink(missing_ok=True)
    except OSError:   # another process pruned the same file first, or the folder is read-only
        pass
