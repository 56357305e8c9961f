"""List what has been run: ``python -m puma_bench.runs [folders...] [key=value ...] [--csv FILE]``.

One row per run folder below the folders (default ``experiments``): experiment, the key config
(robot, scenario, backend, algorithm, operators, pop_size, n_gen), seed, status (complete, failed,
incomplete, corrupt; :func:`puma_bench.run.results.run_status`), final and archive HV, wall time (s) and
the folder. ``key=value`` keeps the rows whose column equals the value (``key=a,b``: any of them),
e.g. ``status=failed`` or ``operators=sbx_pm seed=0``. Runs are read only through
:mod:`puma_bench.run.results`; the sweep's closing table (:mod:`puma_bench.app.callbacks`) is built here too.

Scanning folders, not a database: the summaries are small JSON files written once per run, a listing
of a few thousand runs reads in about a second, and a database would be a second copy to keep in step
with the folders (killed runs, copies, deletions).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import math
import os
import sys
from pathlib import Path
from typing import Any

from puma_bench.core.cores import in_threads
from puma_bench.core.provenance import git_commit
from puma_bench.run import results

from .console import shown

#: the columns of the listing, in order
COLUMNS = ("experiment", "robot", "scenario", "backend", "algorithm", "operators", "pop_size", "n_gen", "seed",
           "status", "final_hv", "archive_hv", "wall_time", "folder")
_SUMMARY_KEYS = {"final_hv": "final_hv", "archive_hv": "final_archive_hv", "wall_time": "wall_time"}


def _from_config(cfg: dict | None) -> dict[str, Any]:
    """The key settings from Hydra's saved config (runs without a summary)."""
    if not cfg:
        return {}

    def name(key):
        section = cfg.get(key)
        return section.get("name") if isinstance(section, dict) else section

    return {"experiment": cfg.get("experiment_name"), "robot": name("robot"), "scenario": name("scenario"),
            "backend": name("backend"), "algorithm": name("algorithm"), "operators": name("operators"),
            "pop_size": cfg.get("pop_size"), "n_gen": cfg.get("n_gen"), "seed": cfg.get("seed")}


def run_row(run_dir: Path) -> dict[str, Any]:
    """One run's row (COLUMNS, plus ``reason`` and ``path``); missing values are None, never NaN."""
    status, reason, summary = results.status_and_summary(run_dir)   # verified once (sizes, SHA-256, schema)
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(_from_config(results.read_run_config(run_dir)))
    if summary is not None:
        row.update({k: summary.get(k) for k in ("experiment", "robot", "scenario", "backend", "algorithm",
                                                "operators", "pop_size", "n_gen", "seed")})
        for col, key in _SUMMARY_KEYS.items():
            value = summary.get(key)
            row[col] = float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None
    row.update(status=status, reason=reason, folder=shown(run_dir), path=Path(run_dir))
    return row


def index(paths) -> list[dict[str, Any]]:
    """The rows of every run folder at or below ``paths`` (sorted by folder), read on one thread per core
    (checking a run is mostly hashing and reading parquet, which release the GIL)."""
    return in_threads(run_row, results.find_runs(paths))


def index_digest(paths) -> str:
    """A digest of what the run folders below ``paths`` hold (each top-level file's name, size and
    modification time) and of the code (git commit): equal digests mean a report or merged recording
    made from them is still current. Costs a stat per file, not a read."""
    h = hashlib.sha256(str(git_commit(mark_dirty=True)).encode())
    for d in results.find_runs(paths):
        for f in sorted(p for p in d.iterdir() if p.is_file()):
            st = f.stat()
            h.update(f"{d}/{f.name}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def parse_filters(items: list[str]) -> dict[str, set[str]]:
    """``key=value`` (``key=a,b``: any of them) -> {key: values}; ValueError naming the key and the allowed keys."""
    out: dict[str, set[str]] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in COLUMNS:
            raise ValueError(f"filter {item!r}: write key=value with key one of {', '.join(COLUMNS)}")
        out.setdefault(key, set()).update(value.split(","))
    return out


def _text(value: Any, col: str) -> str:
    if value is None:
        return "-"
    if col in ("final_hv", "archive_hv"):
        return f"{value:.4f}"
    if col == "wall_time":
        return f"{value:.1f}"
    return str(value)


def select(rows: list[dict[str, Any]], filters: dict[str, set[str]]) -> list[dict[str, Any]]:
    return [r for r in rows if all(_text(r[k], k) in v or str(r[k]) in v for k, v in filters.items())]


def format_table(rows: list[dict[str, Any]], columns=COLUMNS, headers: dict[str, str] | None = None) -> str:
    """Plain aligned text (numbers right-aligned), one line per row under a header line."""
    headers = headers or {}
    cells = [[_text(r.get(c), c) for c in columns] for r in rows]
    names = [headers.get(c, c) for c in columns]
    widths = [max([len(n)] + [len(row[i]) for row in cells]) for i, n in enumerate(names)]
    right = {"pop_size", "n_gen", "seed", "final_hv", "archive_hv", "wall_time", "job"}

    def line(values):
        return "  ".join(v.rjust(w) if c in right else v.ljust(w)
                         for v, w, c in zip(values, widths, columns)).rstrip()

    return "\n".join([line(names)] + [line(row) for row in cells])


def write_csv(rows: list[dict[str, Any]], path: Path) -> Path:
    """The same rows as a CSV file (COLUMNS plus ``reason``; empty cells for missing values)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*COLUMNS, "reason"])
        for r in rows:
            w.writerow(["" if r[c] is None else r[c] for c in COLUMNS] + [r["reason"]])
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m puma_bench.runs", description=__doc__.split("\n\n")[0],
                                 epilog="filters: key=value with key one of " + ", ".join(COLUMNS))
    ap.add_argument("items", nargs="*", help="run or sweep folders (default: experiments) and key=value filters")
    ap.add_argument("--csv", metavar="FILE", help="also write the rows to FILE as CSV")
    args = ap.parse_args(argv)
    filters_in = [a for a in args.items if "=" in a and not os.path.exists(a)]
    folders = [a for a in args.items if a not in filters_in] or ["experiments"]
    try:
        filters = parse_filters(filters_in)
        rows = select(index(folders), filters)
    except (ValueError, FileNotFoundError) as err:
        print(f"puma_bench.runs: error: {err}", file=sys.stderr)
        return 2
    if rows:
        print(format_table(rows))
    counts = {s: sum(r["status"] == s for r in rows) for s in ("complete", "failed", "incomplete", "corrupt")}
    print(f"{len(rows)} run(s): " + ", ".join(f"{n} {s}" for s, n in counts.items()))
    for r in rows:
        if r["status"] in ("failed", "corrupt"):
            print(f"  {r['folder']}: {r['status']}: {r['reason']}")
    if args.csv:
        print(f"csv: {shown(write_csv(rows, Path(args.csv)))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
