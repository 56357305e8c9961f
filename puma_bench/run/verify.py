"""Re-run finished runs and compare them bit for bit: ``python -m puma_bench.study <folder> --verify K``.

A run is re-run from the config Hydra saved in its folder (``.hydra/config.yaml``), without trackers, into a
scratch folder, and its tables are compared with the recorded ones value for value (``==`` on every
cell, no tolerance), timings aside (history's ``wall_time`` and ``eval_time``), and the summary's results
(``n_evals``, ``final_hv``, ``final_archive_hv``, ``archive_size``, ``best_compromise``). The recorded files are
only read, each against its checksum first (:func:`puma_bench.run.results.run_status`). The K runs are re-run
together in lockstep (:mod:`puma_bench.run.lockstep`), whose results are those of each run alone.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from puma_bench.core import schema
from puma_bench.core.cores import in_threads
from puma_bench.core.threads import available_cores

from . import results
from .lockstep import Member, problem_key, run_batch, shared_evaluate

TIMINGS = ("wall_time", "eval_time")   # history's columns that measure the machine, not the run
SUMMARY_RESULTS = ("n_evals", "final_hv", "final_archive_hv", "archive_size", "best_compromise")


def table_difference(recorded, rerun) -> str | None:
    """None if the two tables hold the same columns and the same values (NaN never equals); else what differs."""
    if list(recorded.columns) != list(rerun.columns):
        return f"columns {list(recorded.columns)} vs {list(rerun.columns)}"
    if len(recorded) != len(rerun):
        return f"rows {len(recorded)} vs {len(rerun)}"
    for col in recorded.columns:
        a, b = recorded[col].to_numpy(), rerun[col].to_numpy()
        if not np.array_equal(a, b):
            i = int(np.flatnonzero(a != b)[0])
            return f"column {col}, row {i}: {a[i].item()!r} vs {b[i].item()!r}"
    return None


def compare_runs(recorded: Path, rerun: Path, n_joints: int) -> list[str]:
    """What differs between two run folders' tables and summaries (empty: bit-identical, timings aside)."""
    out = []
    for table in schema.TABLES:
        a, b = results.read_table(recorded, table, n_joints), results.read_table(rerun, table, n_joints)
        if table == schema.HISTORY:
            a, b = a.drop(columns=list(TIMINGS)), b.drop(columns=list(TIMINGS))
        if (diff := table_difference(a, b)) is not None:
            out.append(f"{table}: {diff}")
    sa, sb = results.read_summary(recorded) or {}, results.read_summary(rerun) or {}
    out += [f"summary {k}: {sa.get(k)!r} vs {sb.get(k)!r}" for k in SUMMARY_RESULTS if sa.get(k) != sb.get(k)]
    return out


def rerun(run_dirs: Sequence[Path], scratch: Path) -> list[tuple[str, list[str]]]:
    """Re-run each of ``run_dirs`` into ``scratch / <its index>``, all in lockstep (runs of one problem
    simulated together, :mod:`puma_bench.run.lockstep`: the same bits as one by one, on every core): for each,
    (``identical`` | ``differs`` | ``skipped``, what differs or why). The first error a re-run raised is raised."""
    from .run import execute  # pandas, numba, pymoo: only when a run is re-run

    out: list = [None] * len(run_dirs)
    members, first = [], {}
    for n, run_dir in enumerate(run_dirs):
        status, why = results.run_status(run_dir)
        if status != "complete":
            out[n] = ("skipped", [f"{status}: {why}"])
            continue
        cfg = results.read_run_config(run_dir)
        if cfg is None:
            out[n] = ("skipped", ["no .hydra/config.yaml (a run recorded outside the app) to re-run"])
            continue
        cfg["num_threads"] = available_cores()   # the kernel's results do not depend on the thread count
        key = problem_key(cfg)
        first.setdefault(key, cfg)
        members.append((n, Member(key, lambda evaluate, cfg=cfg, n=n: execute(
            cfg, scratch / str(n), trackers=[], say=None, evaluate=evaluate))))
    run_batch([m for _, m in members], lambda key: shared_evaluate(first[key]))
    for n, m in members:
        if m.error is not None:
            raise m.error
        diffs = compare_runs(run_dirs[n], scratch / str(n), int((results.read_summary(run_dirs[n]) or {})["n_obj"]))
        out[n] = ("differs" if diffs else "identical", diffs)
    return out


def verify(folder: Path, k: int, *, seed: int = 0, say: Callable[[str], None] = print,
           runs: Sequence[Path] | None = None) -> tuple[int, int]:
    """Re-run ``k`` complete runs of ``folder`` drawn at random (``seed``) and say how each compares;
    returns (bit-identical, re-run)."""
    listed = results.find_runs([folder]) if runs is None else list(runs)
    found = [p for p, (status, _) in zip(listed, in_threads(results.run_status, listed)) if status == "complete"]
    if not found:
        raise ValueError(f"--verify: no complete run in {folder}")
    pick = sorted(np.random.default_rng(seed).choice(len(found), size=min(k, len(found)), replace=False))
    same = done = 0
    with tempfile.TemporaryDirectory(prefix="puma_bench_verify_") as tmp:
        for i, (verdict, notes) in zip(pick, rerun([found[i] for i in pick], Path(tmp))):
            done += verdict != "skipped"
            same += verdict == "identical"
            say(f"{verdict:<9} {found[i]}" + (f": {'; '.join(notes[:3])}" if notes else ""))
    say(f"{same} of {done} re-run runs bit-identical (tables and results; timings aside)"
        + (f", {len(pick) - done} skipped" if done < len(pick) else ""))
    return same, done
