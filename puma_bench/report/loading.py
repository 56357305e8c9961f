"""Find and read the runs below some folders (the per-run files of ``experiments/README.md``).

A *run folder* is any folder holding ``summary.json``, ``error.json`` or ``.hydra/config.yaml``. A run
is *complete* when ``summary.json`` parses to an object with ``status == "complete"`` and its
``archive.parquet`` and ``population.parquet`` can be read with the objective columns; everything
else is *skipped* with a reason (and error.json's message if there is one), never an exception.

Objective vectors that are not finite, and diverged population members, are dropped at load time
and counted (``Run.counts``), so no NaN or inf reaches an indicator, a table or a plot.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from omegaconf import OmegaConf

from puma_bench.core import schema
from puma_bench.core.paths import conf_dir
from puma_bench.core.settings import (
    GROUP_FACTORS,  # noqa: F401  (summary.json fields that make a group of runs)
    REPORT,
    ConfigError,
    check,
)
from puma_bench.run import results

from . import runs_table
from .pooling import run_values


def sweep_question(folder) -> dict | None:
    """The question a sweep's own report answered, ``{"compare": [...], "baseline": {...}}``: the
    parameters of ``hydra.callbacks.sweep_outputs`` in ``<folder>/multirun.yaml`` (settings.REPORT).
    None for a folder without that file, or a sweep made before those parameters existed; ConfigError
    naming the file for one that does not parse or holds bad values."""
    f = Path(folder) / "multirun.yaml"
    if not f.is_file():
        return None
    try:
        cb = OmegaConf.select(OmegaConf.load(f), "hydra.callbacks.sweep_outputs", default=None)
        cb = OmegaConf.to_container(cb, resolve=False) if cb is not None else {}
    except Exception as err:   # any parse error of a file we did not write: one line naming it
        raise ConfigError(f"{f}: cannot read hydra.callbacks.sweep_outputs ({' '.join(str(err).split())})") from None
    if not isinstance(cb, dict) or not set(REPORT) & set(cb):
        return None
    return check({k: cb.get(k) for k in REPORT}, REPORT, f"{f}: hydra.callbacks.sweep_outputs")


def conf_question() -> dict:
    """The question conf/config.yaml gives a sweep's report (``hydra.callbacks.sweep_outputs``): what a
    report of folders that record none (run folders, sweeps made before it was recorded) answers."""
    cb = yaml.safe_load((conf_dir() / "config.yaml").read_text())["hydra"]["callbacks"]["sweep_outputs"]
    return check({k: cb.get(k) for k in REPORT}, REPORT, "conf/config.yaml: hydra.callbacks.sweep_outputs")


def question_of(folder, say=None) -> dict:
    """:func:`sweep_question` of ``folder``, else :func:`conf_question` (``say``: told which, once)."""
    q = sweep_question(folder)
    if q is None:
        q = conf_question()
        if say is not None:
            say(f"{folder} records no report question (not a sweep, or one made before it was recorded): "
                f"conf/config.yaml's is used, compare {', '.join(q['compare'])}, baseline "
                + (", ".join(f"{k}={v}" for k, v in q["baseline"].items()) or "none"))
    return q




@dataclass
class Skipped:
    """A run folder left out of the report."""

    path: Path
    reason: str
    error: str | None = None       # error.json "type: message", if present


@dataclass
class Run:
    """One complete run, objectives as float arrays (finite rows only)."""

    path: Path
    summary: dict
    objective_names: list[str]
    archive_F: np.ndarray           # (M, n) every non-dominated solution ever evaluated
    archive_X: np.ndarray           # (M, 2n) gains kp1..kpn, kd1..kdn
    found_at: np.ndarray            # (M,) int evaluation count at which each archive row was found
    population_F: np.ndarray        # (P, n) final population, diverged and non-finite rows removed
    history: pd.DataFrame | None
    n_evals: int
    counts: dict = field(default_factory=dict)   # dropped rows: archive_nonfinite, population_nonfinite, ...

    config: dict = field(default_factory=dict)   # the flattened .hydra/config.yaml (pooling.run_values)

    def get(self, key: str, default="?"):
        """A summary field, else a config key (``operators.mutation.range``)."""
        value = self.summary.get(key, self.config.get(key, default))
        return default if value is None else value

    @property
    def scenario(self) -> str:
        return str(self.get("scenario", "unknown"))

    @property
    def robot(self) -> str:
        return str(self.get("robot", "puma560"))

    @property
    def n_obj(self) -> int:
        return self.archive_F.shape[1]

    @property
    def seed(self):
        return self.get("seed", None)

    def group_key(self, factors=GROUP_FACTORS) -> tuple:
        return tuple(self.get(f) for f in factors)

    @property
    def wall_time(self) -> float | None:
        w = self.summary.get("wall_time")
        try:
            w = float(w)
        except (TypeError, ValueError):
            return None
        return w if np.isfinite(w) and w > 0 else None


def find_run_dirs(paths) -> list[Path]:
    """Every run folder at or below ``paths`` (sorted, unique): the index the sweep's job table, the
    resume check and ``python -m puma_bench.runs`` use too (:func:`puma_bench.run.results.find_runs`)."""
    return results.find_runs(paths)


def _error_message(d: Path) -> str | None:
    f = d / schema.ERROR
    if not f.is_file():
        return None
    try:
        err = results.read_json(f)
    except (OSError, ValueError) as exc:
        return f"error.json unreadable ({exc.__class__.__name__})"
    if not isinstance(err, dict):
        return str(err)[:300]
    msg = " ".join(str(err.get("message", "")).split())
    typ = err.get("type")
    text = f"{typ}: {msg}" if typ else msg
    return text[:300] if text else None


def load_run(d: Path) -> Run | Skipped:
    """Read one run folder; a :class:`Skipped` (never an exception) if it is not a usable complete run."""
    d = Path(d)
    err = _error_message(d)
    sfile = d / schema.SUMMARY
    if not sfile.is_file():
        return Skipped(
            d, "failed (error.json, no summary.json)" if err else "no summary.json (running, killed or failed)", err
        )
    try:
        summary = results.read_json(sfile)
    except (OSError, ValueError) as exc:
        return Skipped(d, f"summary.json unreadable ({exc.__class__.__name__})", err)
    if not isinstance(summary, dict):
        return Skipped(d, "summary.json is not an object", err)
    if summary.get("status") != "complete":
        return Skipped(d, f"status is {summary.get('status')!r}, not 'complete'", err)
    # sizes + SHA-256 of summary.json's files, tables against the schema; the tables it read are the ones used
    status, why, _, tables = results.read_verified(d)
    if status != "complete":
        return Skipped(d, f"corrupt: {why}" if status == "corrupt" else why, err)
    try:
        n_obj = summary.get("n_obj")
        n_obj = int(n_obj) if n_obj is not None else None
        # the verification read the tables for the summary's n_obj: the same tables, unless it gave none
        same = isinstance(summary.get("n_obj"), int)
        arch = tables[schema.ARCHIVE] if same else results.read_table(d, schema.ARCHIVE, n_obj)
        n_obj = sum(1 for c in arch.columns if c in schema.objective_names(len(arch.columns)))
        same = same and summary["n_obj"] == n_obj
        pop = tables[schema.POPULATION] if same else results.read_table(d, schema.POPULATION, n_obj)
        ocols = schema.objective_names(n_obj)
    except Exception as exc:  # noqa: BLE001 - any unreadable table makes the run unusable
        return Skipped(d, f"unreadable tables: {exc.__class__.__name__}: {' '.join(str(exc).split())[:200]}", err)
    n = len(ocols)
    counts: dict[str, int] = {}

    AF = arch[ocols].to_numpy(dtype=float)
    fa = pd.to_numeric(arch["found_at"], errors="coerce").to_numpy(dtype=float)
    ok = np.isfinite(AF).all(1) & np.isfinite(fa)
    counts["archive_nonfinite"] = int((~ok).sum())
    AX = arch[schema.variable_names(n)].to_numpy(dtype=float)[ok]
    AF, fa = AF[ok], fa[ok].astype(np.int64)

    PF = pop[ocols].to_numpy(dtype=float)
    ok = np.isfinite(PF).all(1)
    counts["population_nonfinite"] = int((~ok).sum())
    div = pop["diverged"].fillna(False).to_numpy(dtype=bool)
    counts["population_diverged"] = int((div & ok).sum())
    ok &= ~div
    PF = PF[ok]

    history = tables.get(schema.HISTORY) if same else None
    if history is None and (d / schema.HISTORY).is_file():
        try:
            history = results.read_table(d, schema.HISTORY, n)
        except Exception:  # noqa: BLE001
            history = None
            counts["history_unreadable"] = 1
    if history is not None:
        num = history.select_dtypes("number")
        counts["history_nonfinite_cells"] = int((~np.isfinite(num.to_numpy(dtype=float))).sum())

    n_evals = summary.get("n_evals")
    try:
        n_evals = int(n_evals)
    except (TypeError, ValueError):
        n_evals = None
    if not n_evals or n_evals <= 0:
        cand = [int(fa.max()) if len(fa) else 0]
        if history is not None and "n_evals" in history:
            cand.append(int(np.nanmax(history["n_evals"].to_numpy(dtype=float))))
        n_evals = max(cand)
    if n_evals <= 0:
        return Skipped(d, "no evaluation count (n_evals) in summary, history or archive", err)
    names = summary.get("objective_names")
    if not (isinstance(names, list) and len(names) == n):
        names = schema.objective_names(n)
    return Run(d, summary, [str(x) for x in names], AF, AX, fa, PF, history, n_evals, counts, run_values(d))


def load_runs(paths, table_min_runs: int = runs_table.MIN_RUNS) -> tuple[list[Run], list[Skipped]]:
    """All runs below ``paths``: (complete runs, skipped run folders). The unchanged runs of a sweep of at
    least ``table_min_runs`` runs come from its table (:mod:`.runs_table`), the others from their folders."""
    runs, skipped, first = [], [], {}
    for d, r in zip(dirs := find_run_dirs(paths), runs_table.load(dirs, load_run, Run, table_min_runs)):
        if not isinstance(r, Run):
            skipped.append(r)
            continue
        # the same config digest (seed included) is the same run, bit for bit: counted twice it would be a
        # pseudo-replicate and shrink every p-value (two arms of a study can list one job under two names)
        # ... and the same bits: a digest copied into another run's summary does not make it a duplicate
        digest, files = r.summary.get("config_digest"), r.summary.get("files") or {}
        key = (digest, str((files.get("archive.parquet") or {}).get("sha256"))) if isinstance(digest, str) else None
        if key is not None and key in first:
            skipped.append(Skipped(d, f"duplicate of {first[key]} (the same config and seed): counted once", None))
            continue
        if key is not None:
            first[key] = d
        runs.append(r)
    return runs, skipped
