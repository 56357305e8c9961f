"""A run's files on disk: the one writer and the one reader of them (columns: :mod:`puma_bench.core.schema`).

Writes are atomic (temp file named ``.<name>.<pid>.<token>.puma_bench.tmp`` + rename), so an
interrupted run never looks complete and nothing under a final name is ever partial. A run is
complete when its summary.json (written last) says so and every file it lists has the recorded size
and SHA-256 and its tables pass the schema (:func:`run_status`; see experiments/README.md).
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import secrets
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from puma_bench.core import schema
from puma_bench.core.schema import ERROR, SUMMARY, TABLES

__all__ = ["ERROR", "SUMMARY", "TABLES", "write_table", "write_run", "write_json", "read_table", "read_summary",
           "read_json", "write_bytes", "config_digest", "clear_partial", "tmp_path", "file_record", "run_status",
           "verify_files", "remove_stale_tmp", "TMP_SUFFIX", "find_runs", "read_run_config", "read_verified"]

#: PyYAML's libyaml parser where the wheel has it (the same documents from the plain YAML Hydra writes): a run's
#: .hydra/config.yaml in pure Python took 49 ms, the most of verifying a run (measured on the study's runs)
YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

#: every temporary file the suite writes ends so; nothing a user keeps is named like this
TMP_SUFFIX = ".puma_bench.tmp"
_TMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.(?P<token>[0-9a-f]{12})" + re.escape(TMP_SUFFIX) + "$")


def tmp_path(path: Path) -> Path:
    """A temporary name next to ``path`` that only this process can produce:
    ``.<name>.<pid>.<12 hex>.puma_bench.tmp`` (the pid lets a later run tell a dead writer's leftover)."""
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(6)}{TMP_SUFFIX}")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # someone else's live process
        return True
    return True


def remove_stale_tmp(folder: Path) -> list[Path]:
    """Remove the temporary files of :func:`tmp_path`'s pattern in ``folder`` whose writer is dead
    (a killed run's leftovers); nothing else is touched. Returns what was removed."""
    removed = []
    folder = Path(folder)
    if not folder.is_dir():
        return removed
    for p in folder.iterdir():
        m = _TMP.match(p.name)
        if m and p.is_file() and int(m["pid"]) != os.getpid() and not _pid_alive(int(m["pid"])):
            p.unlink(missing_ok=True)
            removed.append(p)
    return removed


def _umask() -> int:
    """The process umask (reading it means setting it: set it back at once; read per write, not at import)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _atomic(path: Path, write) -> Path:
    """Write through a temp file in the same folder, then rename: readers never see half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = tmp_path(path)
    try:
        os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666 & ~_umask()))
        write(tmp)
        with open(tmp, "rb+") as fh:   # on disk before the rename: a crash never leaves a short final file
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


write_atomic = _atomic   # for the other writers (the report's text, CSV and figures)


def write_text(text: str, path: Path) -> Path:
    """``text`` to ``path``, atomically (:func:`write_atomic`)."""
    return _atomic(path, lambda tmp: Path(tmp).write_text(text))


def write_csv(df: pd.DataFrame, path: Path, **kwargs) -> Path:
    """``df.to_csv(path, **kwargs)``, atomically (:func:`write_atomic`)."""
    return _atomic(path, lambda tmp: df.to_csv(tmp, **kwargs))


def _conform(df: pd.DataFrame, table: str, n_joints: int) -> pd.DataFrame:
    """``df`` with exactly the schema's columns, in order, cast to the schema's dtypes; ValueError otherwise."""
    want = schema.columns(table, n_joints)
    missing = [c for c in want if c not in df.columns]
    extra = [c for c in df.columns if c not in want]
    if missing or extra:
        raise ValueError(f"{table}: columns differ from the schema (missing {missing}, unexpected {extra})")
    out = df[list(want)]
    dtypes = out.dtypes
    cast = {c: d for c, d in want.items() if str(dtypes[c]) != d}   # a cast of every column was 9 ms a table
    return out.astype(cast) if cast else out.copy()


def write_table(df: pd.DataFrame, run_dir: Path, table: str, n_joints: int) -> Path:
    """Write one of the run's tables (``schema.TABLES``) after checking it against the schema."""
    out = _conform(df, table, n_joints)
    return _atomic(Path(run_dir) / table, lambda tmp: out.to_parquet(tmp, index=False))


def write_run(run_dir: Path, n_joints: int, *, history: pd.DataFrame | None, population: pd.DataFrame,
              archive: pd.DataFrame, summary: dict[str, Any] | None, recordings: tuple[str, ...] = ()) -> Path:
    """Write a run's files, the summary last (its presence marks the run complete). The one writer of
    run folders: the run uses it, and so do the synthetic runs of the tests (``history=None`` or
    ``summary=None`` leave that file out, to fake an incomplete run). The summary gets ``files``:
    size and SHA-256 of each table and of the ``recordings`` (file names in ``run_dir``, e.g. run.rrd)."""
    run_dir = Path(run_dir)
    if summary is not None:
        _check_summary(summary)
    if history is not None:
        write_table(history, run_dir, schema.HISTORY, n_joints)
    write_table(population, run_dir, schema.POPULATION, n_joints)
    write_table(archive, run_dir, schema.ARCHIVE, n_joints)
    if summary is not None:
        names = [*TABLES[1:], *([TABLES[0]] if history is not None else []), *recordings]
        summary = {**summary, "files": {n: file_record(run_dir / n) for n in sorted(set(names))
                                        if (run_dir / n).is_file()}}
        write_json(summary, run_dir / SUMMARY)
    return run_dir


def file_record(path: Path) -> dict[str, Any]:
    """{"size": bytes, "sha256": hex} of a file (what summary.json records per result file)."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
            size += len(block)
    return {"size": size, "sha256": h.hexdigest()}


def verify_files(run_dir: Path, summary: dict[str, Any]) -> str | None:
    """None if every file listed in ``summary["files"]`` has its recorded size and SHA-256, else the
    first mismatch in words (a summary without the list is corrupt: :func:`run_status`)."""
    files = summary.get("files")
    if files is None:
        return None
    if not isinstance(files, dict):
        return "summary.json: 'files' is not an object"
    for name, want in sorted(files.items()):
        p = Path(run_dir) / name
        try:
            got = file_record(p)
        except OSError as exc:
            return f"{name}: {exc.strerror or exc.__class__.__name__}"
        if not isinstance(want, dict) or got["size"] != want.get("size"):
            recorded = want.get("size") if isinstance(want, dict) else want
            return f"{name}: {got['size']} bytes, summary.json records {recorded}"
        if got["sha256"] != want.get("sha256"):
            return f"{name}: SHA-256 differs from summary.json"
    return None


def _check_summary(summary: dict[str, Any]) -> None:
    if summary.get("status") == "complete":
        missing = [k for k in schema.SUMMARY_KEYS if k not in summary]
        if missing:
            raise ValueError(f"{SUMMARY}: missing keys {missing}")
    json.dumps(summary, allow_nan=False)  # fail before writing anything if a value is not finite


def write_bytes(data: bytes, path: Path) -> Path:
    """``data`` to ``path``, atomically and fsynced (a full disk raises here, OSError ENOSPC, and leaves no file)."""
    return _atomic(Path(path), lambda tmp: Path(tmp).write_bytes(data))


def write_json(data: dict[str, Any], path: Path) -> Path:
    def write(tmp):
        with open(tmp, "w") as fh:
            json.dump(data, fh, indent=2, sort_keys=True, allow_nan=False)
            fh.write("\n")

    return _atomic(path, write)


# keys that say where or how verbosely a run reports, not what it computes
NON_RESULT_KEYS = ("output_root", "print_every", "tracking", "max_jobs")


def config_digest(cfg: dict[str, Any]) -> str:
    """SHA-256 of the resolved run config without the keys that do not change results: a resumed
    sweep skips a job only if its summary was made with the same digest."""
    kept = {k: v for k, v in cfg.items() if k not in NON_RESULT_KEYS and k != "hydra"}
    return hashlib.sha256(json.dumps(kept, sort_keys=True, default=str).encode()).hexdigest()


def read_json(path: Path) -> Any:
    """A JSON file's content; OSError / ValueError if unreadable."""
    with open(path) as fh:
        return json.load(fh)


def read_table(run_dir: Path, table: str, n_joints: int | None = None) -> pd.DataFrame:
    """One of the run's tables, checked against the schema (``n_joints`` None: inferred from the
    objective columns). Raises ValueError naming what is missing, OSError if unreadable."""
    try:
        df = pd.read_parquet(Path(run_dir) / table)
    except FileNotFoundError:
        raise
    except Exception as exc:  # noqa: BLE001 - a cut or empty file: pyarrow's own error types
        raise ValueError(f"{table}: unreadable ({exc.__class__.__name__}: {' '.join(str(exc).split())[:150]})") from exc
    if n_joints is None:
        n_joints = sum(1 for c in schema.objective_names(len(df.columns)) if c in df.columns)
        if n_joints == 0:
            raise ValueError(f"{table}: no objective columns (iae1, iae2, ...)")
    missing = [c for c in schema.columns(table, n_joints) if c not in df.columns]
    if missing:
        raise ValueError(f"{table}: missing columns {missing}")
    _validate(df, table, n_joints)
    return df


def _validate(df: pd.DataFrame, table: str, n_joints: int) -> None:
    """ValueError unless ``df`` holds the schema's dtypes, finite numbers, IAE >= 0 and no duplicate
    rows (history: one row per generation; a final population may hold clones, so it is exempt)."""
    want = schema.columns(table, n_joints)
    dtypes = df.dtypes   # one lookup: column by column, the checks were most of a run's verification
    wrong = {c: str(dtypes[c]) for c, d in want.items() if str(dtypes[c]) != d}
    if wrong:
        raise ValueError(f"{table}: dtypes differ from the schema: " +
                         ", ".join(f"{c} is {t}, not {want[c]}" for c, t in list(wrong.items())[:4]))
    if len(df) == 0:
        raise ValueError(f"{table}: no rows")
    num = [c for c, d in want.items() if d == "float64"]
    values = df[num].to_numpy(dtype=float) if num else np.zeros((len(df), 0))
    bad = [c for c, ok in zip(num, np.isfinite(values).all(0)) if not ok]
    if bad:
        raise ValueError(f"{table}: non-finite values in {bad[:4]}")
    iae = [c for c in want if c.startswith("iae")]   # float64 columns of the schema (the dtypes are checked)
    neg = [c for c, below in zip(num, (values < 0).any(0)) if below and c in iae]
    if neg:
        raise ValueError(f"{table}: negative IAE in {neg[:4]} (an integrated absolute error is >= 0)")
    if table == schema.HISTORY and df["generation"].duplicated().any():
        raise ValueError(
            f"{table}: duplicate generations {sorted(set(df['generation'][df['generation'].duplicated()]))[:5]}"
        )
    if table == schema.ARCHIVE and df[list(want)].duplicated().any():
        raise ValueError(f"{table}: {int(df[list(want)].duplicated().sum())} duplicate rows")


def read_summary(run_dir: Path) -> dict | None:
    """The run's summary if the run is complete and verified (:func:`run_status`), else None."""
    status, _, summary = _status(Path(run_dir))
    return summary if status == "complete" else None


def status_and_summary(path: Path) -> tuple[str, str, dict | None]:
    """:func:`run_status` and, for a complete run, its verified summary (else None): one verification."""
    return _status(Path(path))


def run_status(path: Path) -> tuple[str, str]:
    """(status, reason) of a run folder: status is ``complete`` (summary says so and every file
    matches its recorded size and SHA-256 and passes the schema), ``corrupt`` (summary says complete
    but a file is missing, differs or fails the schema: the reason names it), ``failed`` (error.json,
    no complete summary) or ``incomplete`` (running, killed, or not a run)."""
    status, reason, _ = _status(Path(path))
    return status, reason


#: complete verifications made in this process, by the folder's file identities (see _status)
_VERIFIED: dict[tuple, dict] = {}
_VERIFIED_MAX = 100_000
SETTLED_NS = 2_000_000_000   # 2 s


def identity(run_dir: Path) -> tuple | None:
    """(folder, (name, inode, size, mtime) of every file in it), or None if it cannot be listed."""
    try:
        with os.scandir(run_dir) as it:
            files = sorted((e.name, st.st_ino, st.st_size, st.st_mtime_ns)
                           for e in it if e.is_file(follow_symlinks=False) for st in [e.stat(follow_symlinks=False)])
    except OSError:
        return None
    return (str(Path(run_dir).resolve()), tuple(files))


def _status(run_dir: Path) -> tuple[str, str, dict | None]:
    status, reason, summary, _ = _status_tables(run_dir)
    return status, reason, summary


def read_verified(run_dir: Path) -> tuple[str, str, dict | None, dict[str, pd.DataFrame]]:
    """:func:`status_and_summary` and, for a complete run, the tables its verification read (``{name:
    DataFrame}``, checked against the schema; {} otherwise): a reader of the run's tables (the report's
    loading) gets them from the one verification instead of reading and checking them a second time."""
    run_dir = Path(run_dir)
    status, reason, summary, tables = _status_tables(run_dir)
    if status == "complete" and not tables:   # remembered from an earlier verification: the same bytes
        n_obj = summary.get("n_obj")
        n_obj = int(n_obj) if isinstance(n_obj, int) else None
        tables = {t: read_table(run_dir, t, n_obj) for t in TABLES if (run_dir / t).is_file()}
    return status, reason, summary, tables


def _status_tables(run_dir: Path) -> tuple[str, str, dict | None, dict[str, pd.DataFrame]]:
    """The verification, done once per state of the folder in a process. A sweep's end verifies every
    run three times (the merge, the report, the jobs' table): a folder in which no file was added,
    removed, replaced (our writers rename: a new inode), resized or touched since it was verified
    complete is still the same bytes, so the second and third get the first's answer. Anything else
    is verified in full again. Only folders whose newest file is older than :data:`SETTLED_NS` are
    remembered: file times tick coarsely (a few ms), so a same-size rewrite in place right after a
    write could keep its time; one after the settling time cannot. (A file changed in place and then
    given back its old time on purpose, ``os.utime``, is not seen within the process that verified it.)"""
    t0 = time.time_ns()
    key = identity(run_dir)
    hit = _VERIFIED.get(key) if key is not None else None
    if hit is not None:
        return "complete", "", json.loads(json.dumps(hit)), {}   # a copy: the caller may change it
    status, reason, summary, tables = _verify(run_dir)
    settled = key is not None and all(f[3] < t0 - SETTLED_NS for f in key[1])
    if status == "complete" and settled and key == identity(run_dir):   # unchanged while read
        if len(_VERIFIED) >= _VERIFIED_MAX:
            _VERIFIED.clear()
        _VERIFIED[key] = json.loads(json.dumps(summary))
    return status, reason, summary, tables


def _verify(run_dir: Path) -> tuple[str, str, dict | None, dict[str, pd.DataFrame]]:
    unreadable = None
    try:
        summary = read_json(run_dir / SUMMARY)
    except FileNotFoundError:
        summary = None
    except (OSError, ValueError) as exc:
        summary, unreadable = None, f"{SUMMARY} unreadable ({exc.__class__.__name__})"
    if not isinstance(summary, dict) or summary.get("status") != "complete":
        if (run_dir / ERROR).is_file():
            try:
                err = read_json(run_dir / ERROR)
                msg = f"{err.get('type')}: {' '.join(str(err.get('message', '')).split())}"[:200]
            except (OSError, ValueError, AttributeError):
                msg = f"{ERROR} unreadable"
            return "failed", msg, None, {}   # a run that failed says so, whatever it left half-written
        if unreadable:
            return "corrupt", unreadable, None, {}
        if summary is None:
            return "incomplete", f"no {SUMMARY} (running, killed or not a run)", None, {}
        return "incomplete", (f"{SUMMARY} status is {summary.get('status')!r}" if isinstance(summary, dict)
                              else f"{SUMMARY} is not an object"), None, {}
    if "files" not in summary:   # without its checksums nothing in the folder could be verified
        return "corrupt", f"{SUMMARY} lists no files (their sizes and SHA-256): the run cannot be verified", None, {}
    cfg = read_run_config(run_dir)   # parsed once, for the labels and the tables' shape
    mismatch = verify_files(run_dir, summary) or _labels_differ(summary, cfg)
    if mismatch:
        return "corrupt", mismatch, None, {}
    n_obj = summary.get("n_obj")
    tables = {}
    for table in TABLES:
        if not (run_dir / table).is_file():
            if table == schema.HISTORY and "files" in summary:   # written without history (synthetic runs)
                continue
            return "corrupt", f"{table}: missing", None, {}
        try:
            tables[table] = read_table(run_dir, table, int(n_obj) if isinstance(n_obj, int) else None)
        except ValueError as exc:  # the schema's checks: the message names the table
            return "corrupt", " ".join(str(exc).split())[:200], None, {}
        except Exception as exc:  # noqa: BLE001 - pyarrow raises its own types for a cut file
            return (
                "corrupt",
                f"{table}: unreadable ({exc.__class__.__name__}: {' '.join(str(exc).split())[:150]})",
                None, {},
            )
    inconsistent = _tables_differ(summary, tables, cfg)
    if inconsistent:
        return "corrupt", inconsistent, None, {}
    return "complete", "", summary, tables


def _tables_differ(summary: dict[str, Any], tables: dict[str, pd.DataFrame], cfg: dict | None) -> str | None:
    """The first way the tables contradict the summary, in words, or None: the history's last row holds the
    run's evaluations (``n_evals``); a run of the app (its config digest and ``.hydra/config.yaml``) has one
    final individual per ``pop_size`` and one history row per generation up to ``n_gen``. A table cut, or one of
    another run, rehashed to match, is caught here."""
    history = tables.get(schema.HISTORY)
    if history is not None and "n_evals" in summary:
        last = int(history.sort_values("generation")["n_evals"].iloc[-1])
        if last != int(summary["n_evals"]):
            return f"{SUMMARY} says n_evals={summary['n_evals']!r}, the history's last row {last}"
    if "config_digest" not in summary or cfg is None:
        return None   # not a run of the app (a recorded optimiser outside the suite, a test's synthetic run)
    pop, n_gen = summary.get("pop_size"), summary.get("n_gen")
    if isinstance(pop, int) and len(tables[schema.POPULATION]) != pop:
        return f"{schema.POPULATION}: {len(tables[schema.POPULATION])} rows, the run's pop_size is {pop}"
    if history is not None and isinstance(n_gen, int):
        gens = sorted(int(g) for g in history["generation"])
        if gens[-1] != n_gen or len(gens) != gens[-1] - gens[0] + 1:
            return f"{schema.HISTORY}: generations {gens[0]}..{gens[-1]} ({len(gens)} rows), the run's n_gen is {n_gen}"
    return None


#: summary labels and where the run's own config (.hydra/config.yaml) holds them
_LABELS = (("seed", ("seed",)), ("pop_size", ("pop_size",)), ("n_gen", ("n_gen",)), ("evaluator", ("evaluator",)),
           ("operators", ("operators", "name")), ("algorithm", ("algorithm", "name")))   # (not backend: a plugin's
# class may name itself other than its entry point, conf/backend/<entry point>.yaml)


def _labels_differ(summary: dict[str, Any], cfg: dict | None) -> str | None:
    """The first label of the summary (seed, operators, ...) that its run's .hydra/config.yaml contradicts, in
    words; None if they agree or the run has no such config (a recorded run of an optimiser outside the suite).
    The labels group runs in the listings and the report: an edited one would relabel a run. ``cfg``: the
    run's config (:func:`read_run_config`)."""
    if cfg is None:
        return None
    for label, path in _LABELS:
        v: Any = cfg
        for k in path:
            v = v.get(k) if isinstance(v, dict) else None
        if v is None or label not in summary or (isinstance(v, str) and "${" in v):
            continue
        if str(v) != str(summary[label]):
            return f"{SUMMARY} says {label}={summary[label]!r}, the run's .hydra/config.yaml {v!r}"
    return None


def clear_partial(run_dir: Path) -> None:
    """Before a fresh attempt in a run folder the run owns: remove dead writers' temporary files
    (:func:`remove_stale_tmp`) and the previous attempt's summary.json / error.json, so the folder
    does not look complete or failed while it runs. Tables and the recording are replaced atomically
    when rewritten; nothing else is ever deleted."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        return
    remove_stale_tmp(run_dir)
    for name in (SUMMARY, ERROR):
        (run_dir / name).unlink(missing_ok=True)


def is_disk_full(exc: BaseException) -> bool:
    """True if ``exc`` (or one it was raised from) is ENOSPC / EDQUOT."""
    while exc is not None:
        if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
            return True
        if "No space left on device" in str(exc):
            return True
        exc = exc.__cause__ or exc.__context__
    return False


# ---- the index of run folders: the sweep's job table, `python -m puma_bench.runs` and the report ----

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


def read_run_config(run_dir: Path) -> dict | None:
    """The run's resolved config as Hydra saved it (``.hydra/config.yaml``), or None if absent/unreadable:
    the key settings of a run that wrote no summary (failed, killed)."""
    try:
        with open(Path(run_dir) / ".hydra" / "config.yaml") as fh:
            cfg = yaml.load(fh, Loader=YAML_LOADER)
    except (OSError, yaml.YAMLError):
        return None
    return cfg if isinstance(cfg, dict) else None
