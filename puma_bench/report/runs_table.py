"""The per-sweep table of loaded runs: a report reads a sweep's runs from one file, verified against the runs'
own files, instead of reading and verifying every run's tables again.

Why. Loading a run means hashing its three tables against summary.json's SHA-256, parsing them, checking them
against the schema and parsing its config: about 15 ms a run, so 150 s for the study's 5,986 runs, every
time its report is made. The result of that work (a :class:`~puma_bench.report.loading.Run`) depends only on
the run folder's bytes and on our loading code.

What. One parquet file per sweep folder (a folder holding multirun.yaml), one row per complete run: the run's
folder identity (every file's name, inode, size and modification time, and those of .hydra/config.yaml),
the SHA-256 of its summary.json, and what loading made of it (summary, flattened config, objective names,
dropped-row counts, the archive, final population and history arrays, bit for bit).

When a row is used. Only if, now, the run folder has the same identity and its summary.json (which holds the
tables' sizes and SHA-256) has the same SHA-256 as when the row was written, and the row was written from a
folder that had settled (no file newer than 2 s when read, as :func:`puma_bench.run.results.identity`'s
in-process cache asks): our writers rename a new file into place (a new inode), and any other change moves
a size or a time. Any other run (new, changed, skipped, unsettled) is loaded from its folder as before, and
the table is written again with it. A table is trusted only if it names this sweep folder, this format and
the SHA-256 of the loading code that made it, and its arrays hash to what it records; otherwise it is
ignored and replaced.

Where. Not in the sweep folder (its files are Hydra's and the runs'): ``<cache_root>/runs_table/<SHA-256 of
the sweep folder's path>.parquet`` (:func:`puma_bench.core.disk_cache.cache_root`; ``PUMA_BENCH_CACHE_DIR``),
only for sweeps of at least :data:`MIN_RUNS` runs, the :data:`KEEP` tables used last kept. A folder that cannot
be written only means loading every run each time.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from puma_bench.core import disk_cache, schema
from puma_bench.core.cores import in_threads
from puma_bench.run import results

FORMAT = 1
# Below this many runs a sweep loads in a few seconds (about 15 ms a run): a table would only add files.
MIN_RUNS = 200
# Tables kept in the cache folder, those used last (a study's is about the size of its runs' archives).
KEEP = 8
_META = b"puma_bench.runs_table"

# The modules whose code makes a Run from a folder: a change of any of them is another table.
_SOURCES = ("report/loading.py", "report/pooling.py", "run/results.py", "core/schema.py", "core/flat.py",
            "report/runs_table.py")


def sweep_of(run_dir: Path) -> Path | None:
    """The nearest folder above ``run_dir`` holding multirun.yaml (its sweep), or None."""
    for parent in Path(run_dir).resolve().parents:
        if (parent / schema.SWEEP).is_file():
            return parent
    return None


def table_path(sweep: Path) -> Path:
    """Where ``sweep``'s table is kept (see the module's docstring)."""
    name = hashlib.sha256(str(Path(sweep).resolve()).encode()).hexdigest()
    return disk_cache.cache_root() / "runs_table" / f"{name}.parquet"


def _code() -> str:
    root = Path(__file__).resolve().parents[1]
    return disk_cache.digest({"format": FORMAT, "pandas": pd.__version__, "pyarrow": pa.__version__},
                             [root / s for s in _SOURCES])


def stamp(run_dir: Path) -> tuple[str, str, bool] | None:
    """(identity of the run folder, SHA-256 of its summary.json, settled) now, or None if it cannot be read."""
    ident = results.identity(run_dir)
    if ident is None:
        return None
    try:
        cfg = (Path(run_dir) / ".hydra" / "config.yaml").stat()
        cfg_id = [cfg.st_ino, cfg.st_size, cfg.st_mtime_ns]
    except OSError:
        cfg, cfg_id = None, None
    try:
        summary = (Path(run_dir) / schema.SUMMARY).read_bytes()
    except OSError:
        return None
    newest = max([f[3] for f in ident[1]] + ([cfg.st_mtime_ns] if cfg is not None else []))
    settled = newest < time.time_ns() - results.SETTLED_NS   # as results' in-process cache
    return json.dumps([ident, cfg_id]), hashlib.sha256(summary).hexdigest(), settled


def _sha(columns: dict[str, np.ndarray], scalars: dict[str, list]) -> str:
    """SHA-256 of the table's arrays (as the disk cache hashes its arrays) and of its per-run values (the
    summaries' text among them)."""
    return hashlib.sha256((disk_cache.arrays_sha(columns) + json.dumps(scalars, sort_keys=True)).encode()).hexdigest()


def _read(path: Path, sweep: Path, code: str, Run: type) -> dict[str, tuple[str, str, object]]:
    """{folder name relative to the sweep: (identity, summary SHA-256, Run, its texts as :func:`_storable`
    gives them)} of a trusted table, else {}."""
    try:
        table = pq.read_table(path)
        meta = json.loads((table.schema.metadata or {}).get(_META, b"{}"))
    except (OSError, ValueError, pa.ArrowException):
        return {}
    if not isinstance(meta, dict) or meta.get("sweep") != str(sweep) or meta.get("code") != code:
        return {}
    try:
        cols = {name: table.column(name).combine_chunks() for name in table.column_names}
        # copied once: arrow's buffers are read-only, and a run loaded from its folder holds writable arrays
        flat = {name: np.array(c.values) for name, c in cols.items() if pa.types.is_large_list(c.type)}
        offsets = {name: np.asarray(c.offsets) for name, c in cols.items() if pa.types.is_large_list(c.type)}
        scalars = {name: c.to_pylist() for name, c in cols.items() if not pa.types.is_large_list(c.type)}
        if _sha(flat, scalars) != meta.get("sha256"):
            return {}
        disk_cache.mark_used(path)   # a table read is kept before the ones not read since
        return _runs(sweep, Run, flat, offsets, scalars)
    except Exception:   # noqa: BLE001 - a table of ours that does not hold what it should: not used
        return {}


def _runs(sweep: Path, Run: type, flat: dict, offsets: dict, scalars: dict) -> dict:
    out = {}
    for i, rel in enumerate(scalars["path"]):
        n = scalars["n_obj"][i]

        def rows(name, width, i=i):
            lo, hi = offsets[name][i], offsets[name][i + 1]
            return flat[name][lo:hi].reshape(-1, width) if width else flat[name][lo:hi]

        history = None
        hcols = json.loads(scalars["history_columns"][i])
        if hcols is not None:
            values = rows("history", len(hcols))
            history = pd.DataFrame({c: values[:, k].astype(dt) for k, (c, dt) in enumerate(hcols)})
        run = Run(path=sweep / rel, summary=json.loads(scalars["summary"][i]),
                  objective_names=json.loads(scalars["objective_names"][i]),
                  archive_F=rows("archive_F", n), archive_X=rows("archive_X", 2 * n),
                  found_at=rows("found_at", 0), population_F=rows("population_F", n), history=history,
                  n_evals=scalars["n_evals"][i], counts=json.loads(scalars["counts"][i]),
                  config=json.loads(scalars["config"][i]))
        texts = (scalars["summary"][i], scalars["config"][i], scalars["history_columns"][i])
        out[rel] = (scalars["identity"][i], scalars["summary_sha256"][i], run, texts)
    return out


def _storable(run) -> tuple[str, str, str] | None:
    """(summary, config, history columns) as JSON if they come back from JSON as they are, else None."""
    try:
        texts = [json.dumps(run.summary, allow_nan=False), json.dumps(run.config, allow_nan=False)]
    except (TypeError, ValueError):   # a value JSON cannot hold (a YAML date, a NaN): loaded each time
        return None
    if [json.loads(t) for t in texts] != [run.summary, run.config]:
        return None
    h = run.history
    if h is None:
        return (*texts, "null")
    if not all(pd.api.types.is_integer_dtype(t) or pd.api.types.is_float_dtype(t) for t in h.dtypes):
        return None
    values = h.to_numpy(dtype=float)
    ints = [c for c, t in h.dtypes.items() if pd.api.types.is_integer_dtype(t)]
    if ints and not (np.abs(h[ints].to_numpy()) < 2 ** 53).all():   # exact as float64
        return None
    if not isinstance(h.index, pd.RangeIndex) or h.index.start != 0 or h.index.step != 1 or not len(values):
        return None
    return (*texts, json.dumps([[str(c), str(t)] for c, t in h.dtypes.items()]))


def _write(path: Path, sweep: Path, code: str, entries: list[tuple]) -> None:
    """Write the table of ``entries`` (relative folder, identity, summary SHA-256, Run, :func:`_storable`'s
    texts), atomically."""
    keep = [(e[:4], e[4]) for e in entries]
    runs = [e[3] for e, _ in keep]
    lists = {
        "archive_F": [r.archive_F.ravel() for r in runs], "archive_X": [r.archive_X.ravel() for r in runs],
        "found_at": [r.found_at.astype(np.int64) for r in runs], "population_F": [r.population_F.ravel() for r in runs],
        "history": [np.zeros(0) if r.history is None else r.history.to_numpy(dtype=float).ravel() for r in runs],
    }
    flat, arrays = {}, {}
    for name, parts in lists.items():
        values = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64 if name == "found_at" else float)
        offsets = np.concatenate([[0], np.cumsum([len(p) for p in parts])]).astype(np.int64)
        flat[name] = values
        arrays[name] = pa.LargeListArray.from_arrays(pa.array(offsets), pa.array(values))
    scalars = {
        "path": [e[0] for e, _ in keep], "identity": [e[1] for e, _ in keep],
        "summary_sha256": [e[2] for e, _ in keep], "n_obj": [r.n_obj for r in runs],
        "n_evals": [int(r.n_evals) for r in runs], "summary": [s[0] for _, s in keep],
        "config": [s[1] for _, s in keep], "history_columns": [s[2] for _, s in keep],
        "objective_names": [json.dumps(r.objective_names) for r in runs],
        "counts": [json.dumps(r.counts) for r in runs],
    }
    table = pa.table({**{k: pa.array(v) for k, v in scalars.items()}, **arrays})
    meta = {"sweep": str(sweep), "code": code, "format": FORMAT, "sha256": _sha(flat, scalars)}
    table = table.replace_schema_metadata({_META: json.dumps(meta).encode()})
    results.write_atomic(path, lambda tmp: pq.write_table(table, tmp, compression="zstd"))
    disk_cache.prune(path.parent, ".parquet", KEEP)


def load(dirs: Sequence[Path], load_one: Callable[[Path], object], Run: type, min_runs: int = MIN_RUNS) -> list:
    """``[load_one(d) for d in dirs]`` (a ``Run`` or a Skipped each, in order), a sweep's unchanged runs taken
    from its table (see the module's docstring) and the table written again when it changed. ``Run``:
    :class:`puma_bench.report.loading.Run` (passed in: that module imports this one)."""
    dirs = [Path(d) for d in dirs]
    by_sweep: dict[Path | None, list[int]] = {}
    for i, d in enumerate(dirs):
        by_sweep.setdefault(sweep_of(d), []).append(i)
    out: list = [None] * len(dirs)
    for sweep, idx in by_sweep.items():
        if sweep is None or len(idx) < min_runs:
            for i, r in zip(idx, in_threads(load_one, [dirs[i] for i in idx])):
                out[i] = r
            continue
        _load_sweep(sweep, [dirs[i] for i in idx], load_one, Run, idx, out)
    return out


def _load_sweep(sweep: Path, dirs: list[Path], load_one, Run: type, idx: list[int], out: list) -> None:
    code, path = _code(), table_path(sweep)
    table = _read(path, sweep, code, Run)
    rels = [str(d.resolve().relative_to(sweep)) for d in dirs]
    before = in_threads(stamp, dirs)
    todo = []
    for k, (rel, st) in enumerate(zip(rels, before)):
        row = table.get(rel)
        if st is not None and st[2] and row is not None and row[:2] == st[:2]:
            run = row[2]
            run.path = dirs[k]   # the folder as the caller named it
            out[idx[k]] = run
        else:
            todo.append(k)
    fresh = in_threads(load_one, [dirs[k] for k in todo])
    after = dict(zip(todo, in_threads(stamp, [dirs[k] for k in todo])))
    for k, r in zip(todo, fresh):
        out[idx[k]] = r
    # a run is kept in the table if it loaded complete from a settled folder that did not change while read
    entries = [(k, (rels[k], before[k][0], before[k][1], out[idx[k]])) for k in range(len(dirs))
               if isinstance(out[idx[k]], Run) and before[k] is not None and before[k][2]
               and (after.get(k) or before[k])[:2] == before[k][:2]]
    entries = [(*e, table[e[0]][3] if k not in after else _storable(e[3])) for k, e in entries]
    entries = [e for e in entries if e[4] is not None]
    if {e[0]: tuple(e[1:3]) for e in entries} != {rel: tuple(row[:2]) for rel, row in table.items()}:
        try:
            _write(path, sweep, code, entries)
        except OSError:   # a read-only or full cache folder: every run is loaded each time, nothing else changes
            pass
