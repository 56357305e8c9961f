"""A run's files on disk: the one writer and the one reader of them (columns: :mod:`puma_bench.schema`).

Writes are atomic (temp file + rename), so an interrupted run never looks complete; a run is complete
when its summary.json (written last) says so and its tables exist (see experiments/README.md).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import pandas as pd

from . import schema
from .schema import ERROR, SUMMARY, TABLES

__all__ = ["ERROR", "SUMMARY", "TABLES", "write_table", "write_run", "write_json", "read_table", "read_summary",
           "read_json", "config_digest", "clear_partial", "find_runs", "run_status", "read_run_config"]


def _umask() -> int:
    """The process umask (reading it means setting it: set it back at once; read per write, not at import)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _atomic(path: Path, write) -> Path:
    """Write through a temp file in the same folder, then rename: readers never see half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())   # mkstemp makes 0600; results are as readable as any file
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _conform(df: pd.DataFrame, table: str, n_joints: int) -> pd.DataFrame:
    """``df`` with exactly the schema's columns, in order, cast to the schema's dtypes; ValueError otherwise."""
    want = schema.columns(table, n_joints)
    missing = [c for c in want if c not in df.columns]
    extra = [c for c in df.columns if c not in want]
    if missing or extra:
        raise ValueError(f"{table}: columns differ from the schema (missing {missing}, unexpected {extra})")
    return df[list(want)].astype(want)


def write_table(df: pd.DataFrame, run_dir: Path, table: str, n_joints: int) -> Path:
    """Write one of the run's tables (``schema.TABLES``) after checking it against the schema."""
    out = _conform(df, table, n_joints)
    return _atomic(Path(run_dir) / table, lambda tmp: out.to_parquet(tmp, index=False))


def write_run(run_dir: Path, n_joints: int, *, history: pd.DataFrame | None, population: pd.DataFrame,
              archive: pd.DataFrame, summary: dict[str, Any] | None) -> Path:
    """Write a run's files, the summary last (its presence marks the run complete). The one writer of
    run folders: the run uses it, and so do the synthetic runs of the tests (``history=None`` or
    ``summary=None`` leave that file out, to fake an incomplete run)."""
    run_dir = Path(run_dir)
    if summary is not None:
        _check_summary(summary)
    if history is not None:
        write_table(history, run_dir, schema.HISTORY, n_joints)
    write_table(population, run_dir, schema.POPULATION, n_joints)
    write_table(archive, run_dir, schema.ARCHIVE, n_joints)
    if summary is not None:
        write_json(summary, run_dir / SUMMARY)
    return run_dir


def _check_summary(summary: dict[str, Any]) -> None:
    if summary.get("status") == "complete":
        missing = [k for k in schema.SUMMARY_KEYS if k not in summary]
        if missing:
            raise ValueError(f"{SUMMARY}: missing keys {missing}")
    json.dumps(summary, allow_nan=False)  # fail before writing anything if a value is not finite


def write_json(data: dict[str, Any], path: Path) -> Path:
    def write(tmp):
        with open(tmp, "w") as fh:
            json.dump(data, fh, indent=2, sort_keys=True, allow_nan=False)
            fh.write("\n")

    return _atomic(path, write)


# keys that say where or how verbosely a run reports, not what it computes
NON_RESULT_KEYS = ("output_root", "print_every", "tracking")


def config_digest(cfg: dict[str, Any]) -> str:
    """SHA-256 of the resolved run config without the keys that do not change results: a resumed
    sweep skips a job only if its summary was made with the same digest."""
    import hashlib

    kept = {k: v for k, v in cfg.items() if k not in NON_RESULT_KEYS and k != "hydra"}
    return hashlib.sha256(json.dumps(kept, sort_keys=True, default=str).encode()).hexdigest()


def read_json(path: Path) -> Any:
    """A JSON file's content; OSError / ValueError if unreadable."""
    with open(path) as fh:
        return json.load(fh)


def read_table(run_dir: Path, table: str, n_joints: int | None = None) -> pd.DataFrame:
    """One of the run's tables, checked against the schema (``n_joints`` None: inferred from the
    objective columns). Raises ValueError naming what is missing, OSError if unreadable."""
    df = pd.read_parquet(Path(run_dir) / table)
    if n_joints is None:
        n_joints = sum(1 for c in schema.objective_names(len(df.columns)) if c in df.columns)
        if n_joints == 0:
            raise ValueError(f"{table}: no objective columns (iae1, iae2, ...)")
    missing = [c for c in schema.columns(table, n_joints) if c not in df.columns]
    if missing:
        raise ValueError(f"{table}: missing columns {missing}")
    return df


def read_summary(run_dir: Path) -> dict | None:
    """The run's summary if the run is complete (valid summary.json with status complete and its tables), else None."""
    run_dir = Path(run_dir)
    try:
        summary = read_json(run_dir / SUMMARY)
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict) or summary.get("status") != "complete":
        return None
    if not all((run_dir / t).is_file() for t in TABLES):
        return None
    return summary


def clear_partial(run_dir: Path) -> None:
    """Remove what an interrupted attempt left (tables, recording, temp files, error) before a fresh start."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        return
    for p in run_dir.iterdir():
        if p.is_file() and (p.name in TABLES or p.name in (SUMMARY, ERROR) or p.suffix in (".rrd", ".tmp")
                            or p.name.startswith(".")):
            p.unlink()


# ---- the index of run folders: the sweep's job table, `python -m puma_bench.runs` and the report ----
# (cli helper, issue 16; run_status is a minimal version until the reliability helper's lands)

def find_runs(paths) -> list[Path]:
    """Every run folder at or below ``paths`` (sorted, unique, resolved): a folder holding summary.json,
    error.json or Hydra's ``.hydra/config.yaml``. FileNotFoundError naming a path that does not exist."""
    found: set[Path] = set()
    for p in paths:
        p = Path(p)
        if not p.exists():
            raise FileNotFoundError(f"no such run or sweep folder: {p}")
        if p.is_file():
            p = p.parent
        for root, dirs, files in os.walk(p):
            rootp = Path(root)
            if rootp.name == ".hydra":
                dirs[:] = []
                continue
            dirs[:] = sorted(d for d in dirs if not d.endswith("_files") and d != "__pycache__")
            if SUMMARY in files or ERROR in files or (rootp / ".hydra" / "config.yaml").is_file():
                found.add(rootp.resolve())
    return sorted(found)


def _table_readable(path: Path) -> str | None:
    """None if the parquet file's footer reads (cheap: metadata only), else why not."""
    import pyarrow.parquet as pq

    try:
        pq.read_metadata(path)
    except FileNotFoundError:
        return f"{path.name} missing"
    except Exception as exc:  # noqa: BLE001 - any unreadable file is corrupt, whatever pyarrow raises
        return f"{path.name} unreadable ({type(exc).__name__})"
    return None


def run_status(run_dir: Path) -> tuple[str, str]:
    """(status, reason) of a run folder: ``complete`` (summary.json reads with status complete and every
    table reads), ``corrupt`` (summary.json or a table present but unreadable, or a table missing next to a
    complete summary), ``failed`` (error.json, no complete summary: reason = its type and message) or
    ``incomplete`` (running or killed: neither)."""
    run_dir = Path(run_dir)
    sfile = run_dir / SUMMARY
    if sfile.exists():
        try:
            summary = read_json(sfile)
        except (OSError, ValueError) as exc:
            summary, why = None, f"{SUMMARY} unreadable ({type(exc).__name__})"
        else:
            why = None if isinstance(summary, dict) else f"{SUMMARY} is not an object"
        if why is None and summary.get("status") == "complete":
            bad = [r for r in (_table_readable(run_dir / t) for t in TABLES) if r]
            return ("corrupt", "; ".join(bad)) if bad else ("complete", "")
        if why is not None and not (run_dir / ERROR).exists():
            return "corrupt", why
    if (run_dir / ERROR).exists():
        try:
            err = read_json(run_dir / ERROR)
            text = f"{err.get('type', '')}: {' '.join(str(err.get('message', '')).split())}"[:200]
        except (OSError, ValueError, AttributeError):
            text = f"{ERROR} unreadable"
        return "failed", text
    return "incomplete", f"no {SUMMARY} (running or killed)"


def read_run_config(run_dir: Path) -> dict | None:
    """The run's resolved config as Hydra saved it (``.hydra/config.yaml``), or None if absent/unreadable:
    the key settings of a run that wrote no summary (failed, killed)."""
    import yaml

    try:
        with open(Path(run_dir) / ".hydra" / "config.yaml") as fh:
            cfg = yaml.safe_load(fh)
    except (OSError, yaml.YAMLError):
        return None
    return cfg if isinstance(cfg, dict) else None
