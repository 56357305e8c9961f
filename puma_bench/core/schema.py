"""The results files of one run, defined once: table names, their columns and dtypes, summary keys.

``experiments/README.md`` documents these files in prose; ``tests/core/test_schema.py`` checks that text
against this module. The writer and the reader of the files (:mod:`puma_bench.run.results`) take every
name and dtype from here, and so does every other place that builds a column name (the run, the
report, the trackers, the synthetic runs of the tests).
"""

from __future__ import annotations

from pathlib import Path

HISTORY = "history.parquet"
POPULATION = "population.parquet"
ARCHIVE = "archive.parquet"
SUMMARY = "summary.json"
ERROR = "error.json"
TABLES = (HISTORY, POPULATION, ARCHIVE)
SWEEP = "multirun.yaml"   # a sweep folder's own record (Hydra's)


def folder_kind(folder) -> str | None:
    """``"run"`` for a run folder (its ``.hydra/`` or summary.json), ``"sweep"`` for a sweep folder (its
    multirun.yaml), else None: the folders whose files are another writer's, which a file the suite writes
    (an export, a report) must not be put inside at any depth."""
    folder = Path(folder)
    if (folder / ".hydra").is_dir() or (folder / SUMMARY).is_file():
        return "run"
    return "sweep" if (folder / SWEEP).is_file() else None


def variable_names(n_joints: int) -> list[str]:
    """Decision variables: kp1..kpn, kd1..kdn (the PD gains, 1/s^2 and 1/s)."""
    return [f"kp{j}" for j in range(1, n_joints + 1)] + [f"kd{j}" for j in range(1, n_joints + 1)]


def objective_names(n_joints: int) -> list[str]:
    """Objectives: iae1..iaen, the per-joint integrated absolute tracking errors (rad)."""
    return [f"iae{j}" for j in range(1, n_joints + 1)]


# Per table: (column or template with {j} for j = 1..n, dtype), in file order.
_HISTORY = (("generation", "int64"), ("n_evals", "int64"), ("hv", "float64"), ("archive_hv", "float64"),
            ("archive_hv_se", "float64"), ("archive_size", "int64"), ("n_diverged", "int64"),
            ("wall_time", "float64"), ("eval_time", "float64"),
            ("iae{j}_min", "float64"), ("iae{j}_median", "float64"))
_POPULATION = (("kp{j}", "float64"), ("kd{j}", "float64"), ("iae{j}", "float64"), ("nondominated", "bool"),
               ("diverged", "bool"), ("rank", "int64"))
_ARCHIVE = (("kp{j}", "float64"), ("kd{j}", "float64"), ("iae{j}", "float64"), ("found_at", "int64"),
            ("dominated_at", "int64"), ("final", "bool"))
TEMPLATES = {HISTORY: _HISTORY, POPULATION: _POPULATION, ARCHIVE: _ARCHIVE}

#: keys every complete summary.json holds (a run may add more, e.g. ``config_digest``)
SUMMARY_KEYS = ("status", "seed", "experiment", "scenario", "robot", "algorithm", "operators", "backend",
                "evaluator", "pop_size", "n_gen", "n_evals", "final_hv", "final_archive_hv",
                "final_archive_hv_se", "archive_size", "hv_reference", "n_obj", "objective_names",
                "variable_names", "wall_time", "eval_time", "tracking_time", "n_diverged_total",
                "best_compromise", "versions", "git_commit", "command", "platform")


def columns(table: str, n_joints: int) -> dict[str, str]:
    """{column: dtype} of ``table`` (one of :data:`TABLES`) for ``n_joints`` joints, in file order.

    History interleaves per objective (iae1_min, iae1_median, iae2_min, ...), as the run writes it."""
    out: dict[str, str] = {}
    per_j = [(t, d) for t, d in TEMPLATES[table] if "{j}" in t]
    for t, d in TEMPLATES[table]:
        if "{j}" not in t:
            out[t] = d
        elif table == HISTORY:
            if t == per_j[0][0]:
                for j in range(1, n_joints + 1):
                    out.update({tt.format(j=j): dd for tt, dd in per_j})
        else:
            out.update({t.format(j=j): d for j in range(1, n_joints + 1)})
    return out
