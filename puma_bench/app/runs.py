"""List what has been run: ``python -m puma_bench.runs [folders...] [filters...] [--sort KEYS [--desc]]
[--columns KEYS] [--csv FILE] [--json FILE]``, and the same table for Python: :func:`load`.

One row per run folder below the folders (default ``experiments``). Its columns: the key config
(:data:`COLUMNS`: experiment, robot, scenario, backend, algorithm, operators, pop_size, n_gen, seed),
the status (complete, failed, incomplete, corrupt; :func:`puma_bench.run.results.run_status`), final
and archive HV (in [0, 1]), wall time (s), the folder, and **every config key that varies among the
listed runs** (``operators.mutation.range`` after a sweep over it), read from each run's saved config
(``.hydra/config.yaml``; the keys the call set, ``.hydra/overrides.yaml``, come first).

Filters ``KEY<OP>VALUE`` with OP one of ``= != < <= > >=`` (``final_hv>0.9``, ``seed<5``,
``status=failed``; ``key=a,b``: any of them, ``key!=a,b``: none of them); KEY is a column or any key
of the runs' configs. ``--sort KEY[,KEY...]`` orders the rows (numbers as numbers, missing values
last), ``--desc`` reverses the order. The printed table fits ``--width`` columns (100): the varying
keys first, then seed, status, HVs, time and the folder, below the folders' common parent (cut with
``…`` when too long); ``--columns`` chooses them. ``--csv FILE`` / ``--json FILE`` (``-``: standard
output instead of the table) write every column of every row. Runs are read only through
:mod:`puma_bench.run.results`; the sweep's closing table (:mod:`puma_bench.app.callbacks`) is built here too.

Scanning folders, not a database: the summaries are small JSON files written once per run, a listing
of a few thousand runs reads in about a second, and a database would be a second copy to keep in step
with the folders (killed runs, copies, deletions).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import os
import re
import sys
import textwrap
from pathlib import Path
from typing import Any

import pandas as pd  # results imports it anyway (the runs' tables)
import yaml

from puma_bench.core import flat, schema
from puma_bench.core.cores import in_threads
from puma_bench.core.provenance import git_commit
from puma_bench.run import results

from .console import shown
from .folders import JOB_LOG

#: the fixed columns of every listing, in order (the varying config keys come after them in a file)
COLUMNS = ("experiment", "robot", "scenario", "backend", "algorithm", "operators", "pop_size", "n_gen", "seed",
           "status", "final_hv", "archive_hv", "wall_time", "folder")
_KEY_COLUMNS = COLUMNS[:9]
_SUMMARY_KEYS = {"final_hv": "final_hv", "archive_hv": "final_archive_hv", "wall_time": "wall_time"}
# config keys that a fixed column already shows: not repeated as varying keys
_SHOWN_AS = {"experiment_name": "experiment", "seed": "seed", "pop_size": "pop_size", "n_gen": "n_gen",
             **{f"{g}.name": g for g in ("robot", "scenario", "backend", "algorithm", "operators")}}
#: the printed table's columns after the varying keys (seed first, unless it is one of them)
_TAIL = ("seed", "status", "final_hv", "archive_hv", "wall_time", "folder")
_NUMERIC = {"pop_size", "n_gen", "seed", "final_hv", "archive_hv", "wall_time", "job"}
WIDTH = 100   # the printed table's default width (characters): a terminal's, where users read it
_FILTER = re.compile(r"^(?P<key>[A-Za-z_][\w.@-]*?)(?P<op>>=|<=|!=|=|>|<)(?P<value>.*)$")
_ORDER_OPS = {">": lambda a, b: a > b, "<": lambda a, b: a < b, ">=": lambda a, b: a >= b,
              "<=": lambda a, b: a <= b}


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


def flatten(cfg: Any) -> dict[str, Any]:
    """{dotted key: value} of a nested config (:func:`puma_bench.core.flat.flatten`); a list is one value,
    its JSON text, as a column cell."""
    return {k: json.dumps(v) if isinstance(v, list) else v for k, v in flat.flatten(cfg).items()}


def _overrides(run_dir: Path) -> list[str]:
    """The keys the run's call set (``.hydra/overrides.yaml``, ``+``/``~`` stripped), in the call's order."""
    try:
        with open(Path(run_dir) / ".hydra" / "overrides.yaml") as fh:
            items = yaml.safe_load(fh)
    except (OSError, yaml.YAMLError):
        return []
    return [str(i).split("=", 1)[0].lstrip("+~") for i in items] if isinstance(items, list) else []


def run_row(run_dir: Path) -> dict[str, Any]:
    """One run's row (COLUMNS, plus ``reason``, ``path``, ``config``: its flattened saved config, and
    ``set``: the keys its call set); missing values are None, never NaN."""
    status, reason, summary = results.status_and_summary(run_dir)   # verified once (sizes, SHA-256, schema)
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    cfg = results.read_run_config(run_dir)
    row.update(_from_config(cfg))
    if summary is not None:
        row.update({k: summary.get(k) for k in _KEY_COLUMNS})
        for col, key in _SUMMARY_KEYS.items():
            value = summary.get(key)
            row[col] = float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None
    row.update(status=status, reason=reason, folder=shown(run_dir), path=Path(run_dir),
               config=flatten(cfg or {}), set=_overrides(run_dir))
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
        # not the job's log: a resume appends its "skipping" line, which changes no result
        for f in sorted(p for p in d.iterdir() if p.is_file() and p.name != JOB_LOG):
            st = f.stat()
            h.update(f"{d}/{f.name}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def varying_keys(rows: list[dict[str, Any]]) -> list[str]:
    """The config keys whose value differs among ``rows`` (a key missing from a run counts as a value),
    those the calls set first (in the calls' order), then the others sorted; keys a fixed column shows
    (``seed``, ``operators.name``, ...) left out."""
    keys = set().union(*(r["config"] for r in rows))
    values: dict[str, set[str]] = {k: set() for k in keys}
    for r in rows:
        for key in keys:
            values[key].add(repr(r["config"].get(key)))
    varying = {k for k, v in values.items() if len(v) > 1 and k not in _SHOWN_AS}
    first = list(dict.fromkeys(k for r in rows for k in r["set"] if k in varying))
    return first + sorted(varying - set(first))


def with_keys(rows: list[dict[str, Any]], keys) -> list[dict[str, Any]]:
    """The rows with a column per config key in ``keys`` (None where a run's config lacks it)."""
    return [{**r, **{k: r["config"].get(k) for k in keys if k not in COLUMNS}} for r in rows]


def columns_of(rows: list[dict[str, Any]], varying: list[str] | None = None) -> list[str]:
    """Every column of a file or data frame: COLUMNS, the varying config keys (``varying``, default
    :func:`varying_keys` of ``rows``), ``reason``."""
    return [*COLUMNS, *(k for k in (varying_keys(rows) if varying is None else varying) if k not in COLUMNS),
            "reason"]


def varying_columns(rows: list[dict[str, Any]]) -> list[str]:
    """The key columns (:data:`COLUMNS`' experiment ... seed) whose value differs among ``rows``, then
    :func:`varying_keys`: what the printed table shows first."""
    return [c for c in _KEY_COLUMNS if len({repr(r[c]) for r in rows}) > 1] + varying_keys(rows)


def default_columns(rows: list[dict[str, Any]], varying: list[str] | None = None) -> list[str]:
    """The printed table's columns: what varies (``varying``, default :func:`varying_columns` of ``rows``),
    the keys the calls set first, then :data:`_TAIL`. Constant key columns are said once below the
    table instead (:func:`_constant_lines`)."""
    varying = varying_columns(rows) if varying is None else varying
    set_keys = list(dict.fromkeys(k for r in rows for k in r["set"]))
    # a key that differs because its group or the experiment does (operators.crossover.d beside
    # operators=sbx_pm,realvalued) is left to --columns / --csv / --json, unless a call set it
    # (a group's choice: its key column, or its ``name`` key, e.g. tracking.name; shown, its other keys not)
    choices = {k for k in varying if k in _KEY_COLUMNS or (k.count(".") == 1 and k.endswith(".name"))}
    groups = {k.split(".")[0] for k in choices}
    shown = [k for k in varying if k in choices or k in set_keys
             or ("experiment" not in groups and k.split(".")[0] not in groups)]
    ordered = [k for k in set_keys if k in shown]
    ordered += [k for k in shown if k not in ordered]
    return ordered + [c for c in _TAIL if c not in ordered]


def parse_filters(items: list[str]) -> list[tuple[str, str, list[str], str]]:
    """``KEY<OP>VALUE`` items -> [(key, op, values, item)] (``a,b``: several values for ``=`` and ``!=``);
    ValueError on a malformed item. The keys are checked against the rows by :func:`check_keys`."""
    out = []
    for item in items:
        m = _FILTER.match(item)
        if not m or not m["value"]:
            raise ValueError(f"filter {item!r}: write KEY<OP>VALUE with OP one of = != < <= > >= "
                             f"(e.g. final_hv>0.9, seed<5, status=failed)")
        key, op, value = m["key"], m["op"], m["value"]
        if op in _ORDER_OPS and _number(value) is None:
            raise ValueError(f"filter {item!r}: {op} compares numbers, got {value!r}")
        out.append((key, op, value.split(",") if op in ("=", "!=") else [value], item))
    return out


def check_keys(keys, rows: list[dict[str, Any]], what: str) -> None:
    """ValueError (one line naming the key and the allowed keys) unless every key is a column or a key
    of a listed run's config."""
    known = set(COLUMNS) | {"reason"} | set().union(*(r["config"] for r in rows)) if rows else set(COLUMNS)
    for key in keys:
        if key not in known:
            allowed = [*COLUMNS, *(k for k in varying_keys(rows) if k not in COLUMNS)]
            raise ValueError(f"{what}: unknown key {key!r}; allowed: {', '.join(allowed)}, or any key of the "
                             f"runs' .hydra/config.yaml")


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or value is None:
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _equal(cell: Any, text: str, col: str) -> bool:
    if str(cell) == text or _text(cell, col) == text:
        return True
    a, b = _number(cell), _number(text)
    return a is not None and b is not None and a == b


def _passes(cell: Any, op: str, values: list[str], col: str) -> bool:
    if cell is None:
        return False   # a missing value (a failed run's HV) passes no filter, as in SQL
    if op == "=":
        return any(_equal(cell, v, col) for v in values)
    if op == "!=":
        return not any(_equal(cell, v, col) for v in values)
    a = _number(cell)
    return a is not None and _ORDER_OPS[op](a, float(values[0]))


def select(rows: list[dict[str, Any]], filters) -> list[dict[str, Any]]:
    """The rows that pass every filter of :func:`parse_filters`."""
    return [r for r in rows if all(_passes(_cell(r, k), op, v, k) for k, op, v, _ in filters)]


def _cell(row: dict[str, Any], key: str) -> Any:
    return row[key] if key in row and key != "config" else row["config"].get(key)


def sort_rows(rows: list[dict[str, Any]], keys: list[str], desc: bool = False) -> list[dict[str, Any]]:
    """Rows ordered by ``keys`` (numbers as numbers, text as text), missing values last either way."""
    def order(value):
        n = _number(value)
        return (0, n, "") if n is not None else (1, 0.0, str(value))

    out = list(rows)
    for key in reversed(keys):   # stable sorts, last key first
        present = [r for r in out if _cell(r, key) is not None]
        present.sort(key=lambda r: order(_cell(r, key)), reverse=desc)
        out = present + [r for r in out if _cell(r, key) is None]
    return out


def _text(value: Any, col: str) -> str:
    if value is None:
        return "-"
    if col in ("final_hv", "archive_hv"):
        return f"{value:.4f}"
    if col == "wall_time":
        return f"{value:.1f}"
    return str(value)


def format_table(rows: list[dict[str, Any]], columns=COLUMNS, headers: dict[str, str] | None = None,
                 width: int | None = None) -> str:
    """Plain aligned text (numbers right-aligned), one line per row under a header line. ``width``
    (characters): the last column (the folder) is cut to fit, ``…`` marking the cut."""
    headers = headers or {}
    cells = [[_text(_cell(r, c), c) for c in columns] for r in rows]
    names = [headers.get(c, c) for c in columns]
    widths = [max([len(n)] + [len(row[i]) for row in cells]) for i, n in enumerate(names)]
    if width and columns and sum(widths) + 2 * (len(widths) - 1) > width:
        room = max(len(names[-1]), 8, width - sum(widths[:-1]) - 2 * (len(widths) - 1))
        for row in cells:
            if len(row[-1]) > room:
                row[-1] = row[-1][: room - 1] + "…"
        widths[-1] = min(widths[-1], room)
    right = {c for c in columns if c in _NUMERIC or all(_number(_cell(r, c)) is not None
                                                        for r in rows if _cell(r, c) is not None)}

    def line(values):
        return "  ".join(v.rjust(w) if c in right else v.ljust(w)
                         for v, w, c in zip(values, widths, columns)).rstrip()

    return "\n".join([line(names)] + [line(row) for row in cells])


def _cell_out(value: Any) -> Any:
    return str(value) if isinstance(value, Path) else value


def write_csv(rows: list[dict[str, Any]], path, columns=None) -> Path | None:
    """The rows as CSV (``columns``, default :func:`columns_of`; empty cells for missing values) into
    ``path``, or standard output for ``-`` (then None)."""
    columns = columns or columns_of(rows)

    def write(fh) -> None:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:
            w.writerow(["" if _cell(r, c) is None else _cell_out(_cell(r, c)) for c in columns])

    if str(path) == "-":
        write(sys.stdout)
        return None
    _write_new(path, write)
    return Path(path)


def write_json(rows: list[dict[str, Any]], path, columns=None) -> Path | None:
    """The rows as a JSON list of objects (``columns``, default :func:`columns_of`; null for missing)."""
    columns = columns or columns_of(rows)
    text = json.dumps([{c: _cell_out(_cell(r, c)) for c in columns} for r in rows], indent=1) + "\n"
    if str(path) == "-":
        sys.stdout.write(text)
        return None
    _write_new(path, lambda fh: fh.write(text))
    return Path(path)


def _write_new(path, write) -> None:
    """``write(fh)`` into ``path`` through a temporary name and a rename (results.write_atomic): a file that
    shares its inode with another (a hard link into a run folder) is replaced, never truncated in place."""
    def to(tmp):
        with open(tmp, "w", newline="") as fh:
            write(fh)

    results.write_atomic(Path(path), to)


def check_export(path: str, flag: str) -> None:
    """ValueError (one line) unless ``path`` may take the --csv / --json export: not a folder, not a results
    file's name, not inside a run or sweep folder at any depth (the export would overwrite or sit among their
    files: a run's ``.hydra/``, a sweep's report or call record)."""
    if path == "-":
        return
    p = Path(path).resolve()   # a link is judged by where it points: the file written is its target
    if p.is_dir():
        raise ValueError(f"--{flag} {path} is a folder; give a file path")
    if p.name in {results.SUMMARY, results.ERROR, "multirun.yaml", *results.TABLES} or p.suffix in (".rrd",
                                                                                                   ".parquet"):
        raise ValueError(f"--{flag} {path}: {p.name} is the name of a run's results file; give another file name")
    for folder in (p.parent, *p.parent.parents):   # any level: a run's .hydra/, a sweep's own files
        kind = schema.folder_kind(folder)
        if kind == "run":
            raise ValueError(f"--{flag} {path} is inside the run folder {folder}; write the export elsewhere")
        if kind == "sweep":
            raise ValueError(f"--{flag} {path} is inside the sweep folder {folder}, whose files are the suite's; "
                             "write the export elsewhere")


def load(folder="experiments", *filters: str, sort: str | None = None, desc: bool = False):
    """The run table of every run folder at or below ``folder`` (a path or a list of them) as a
    ``pandas.DataFrame``: one row per run, every column of the listing (:func:`columns_of`: the fixed
    columns, each config key that varies among the runs, ``reason``; missing values NaN/None), in
    folder order. ``filters`` and ``sort`` as on the command line (``load("experiments/x",
    "final_hv>0.5", sort="final_hv")``). HVs in [0, 1], ``wall_time`` in s. ValueError naming an
    unknown key; FileNotFoundError for a missing folder."""
    rows, varying = _query(folder if isinstance(folder, (list, tuple)) else [folder], list(filters),
                           sort.split(",") if sort else [], desc)
    columns = columns_of(rows, varying)
    return pd.DataFrame([{c: _cell_out(_cell(r, c)) for c in columns} for r in rows], columns=columns)


def _query(folders, filter_items: list[str], sort: list[str], desc: bool) -> tuple[list[dict[str, Any]], list[str]]:
    """The rows that pass the filters, sorted, and what varies among all the folders' runs
    (:func:`varying_columns`: the columns, so that a filter does not remove the column it filters on)."""
    filters = parse_filters(filter_items)   # the syntax, before anything is read
    rows = index(folders)
    for key, _, _, item in filters:
        check_keys([key], rows, f"filter {item!r}")
    check_keys(sort, rows, "--sort")
    return sort_rows(select(rows, filters), sort, desc), varying_columns(rows)


def _constant_lines(rows: list[dict[str, Any]], shown_cols, width: int) -> list[str]:
    same = [f"{c}={rows[0][c]}" for c in _KEY_COLUMNS if c not in shown_cols
            and rows[0][c] is not None and len({repr(r[c]) for r in rows}) == 1]
    if not same:
        return []
    return textwrap.wrap("same in every run: " + " ".join(same), width or 10**6, subsequent_indent="  ",
                         break_long_words=False, break_on_hyphens=False)


def _common_parent(rows: list[dict[str, Any]]) -> Path | None:
    """The deepest folder holding every listed run (not a run itself), or None."""
    paths = [Path(r["path"]).absolute() for r in rows]
    common = Path(os.path.commonpath(paths)) if paths else None
    if common is not None and common in paths:
        common = common.parent
    return common


def print_listing(rows: list[dict[str, Any]], columns: list[str] | None, width: int, varying: list[str]) -> None:
    """The table (or only the counts when no run passes), what is the same in every run, the
    counts per status and why each failed or corrupt run is so."""
    chosen = columns or default_columns(rows, varying)
    if rows:
        parent = _common_parent(rows)
        listed = rows
        if parent is not None and "folder" in chosen and not columns:
            print(f"runs below {shown(parent)}/")
            listed = [{**r, "folder": str(Path(r["path"]).absolute().relative_to(parent))} for r in rows]
        print(format_table(listed, chosen, width=width))
        for line in [] if columns else _constant_lines(rows, chosen, width):
            print(line)
        more = [k for k in varying if k not in chosen]
        if more and not columns:
            note = f"{len(more)} more varying key(s) (--columns, --csv, --json): " + ", ".join(more)
            print(note if len(note) <= width or not width else note[: width - 1] + "…")
    counts = {s: sum(r["status"] == s for r in rows) for s in ("complete", "failed", "incomplete", "corrupt")}
    print(f"{len(rows)} run(s): " + ", ".join(f"{n} {s}" for s, n in counts.items()))
    for r in rows:
        if r["status"] in ("failed", "corrupt"):
            print(f"  {r['folder']}: {r['status']}: {r['reason']}")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m puma_bench.runs", description=__doc__.split("\n\n")[0],
                                 epilog="filters: KEY<OP>VALUE, OP one of = != < <= > >= (quote them in a "
                                        "shell: 'final_hv>0.9'); KEY: " + ", ".join(COLUMNS)
                                        + ", or any key of the runs' configs")
    ap.add_argument("items", nargs="*", help="run or sweep folders (default: experiments) and filters")
    ap.add_argument("--sort", metavar="KEYS", help="order the rows by these comma-separated keys (ascending)")
    ap.add_argument("--desc", action="store_true", help="with --sort: descending")
    ap.add_argument("--columns", metavar="KEYS", help="print these comma-separated columns (default: what "
                                                      "varies, then seed, status, HVs, time, folder)")
    ap.add_argument("--width", type=int, default=WIDTH, help=f"cut the table's folder to fit (0: never) [{WIDTH}]")
    ap.add_argument("--csv", metavar="FILE", help="also write every column to FILE as CSV ('-': standard output)")
    ap.add_argument("--json", metavar="FILE", help="also write every column to FILE as JSON ('-': standard output)")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    filters_in = [a for a in args.items if _FILTER.match(a) and not os.path.exists(a)]
    folders = [a for a in args.items if a not in filters_in] or ["experiments"]
    columns = [c for c in args.columns.split(",") if c] if args.columns else None
    try:
        for flag in ("csv", "json"):   # before anything is read or written
            if getattr(args, flag):
                check_export(getattr(args, flag), flag)
        rows, varying = _query(folders, filters_in, args.sort.split(",") if args.sort else [], args.desc)
        if columns:
            check_keys(columns, rows, "--columns")
    except (ValueError, FileNotFoundError) as err:
        print(f"puma_bench.runs: error: {err}", file=sys.stderr)
        return 2
    everything = with_keys(rows, varying)
    to_stdout = "-" in (args.csv, args.json)
    if not to_stdout:
        print_listing(with_keys(rows, (columns or []) + varying), columns, args.width, varying)
    for flag, write in (("csv", write_csv), ("json", write_json)):
        target = getattr(args, flag)
        if target:
            every = columns_of(rows, varying)
            written = write(everything, target, every + [c for c in columns or [] if c not in every])
            if written is not None and not to_stdout:
                print(f"{flag}: {shown(written)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
