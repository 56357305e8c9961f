"""puma_bench.report.runs_table: a sweep's runs read from its table are the runs its folders give, bit for bit,
and a run whose folder changed, a table that does not verify, or one of another sweep is never used."""

from __future__ import annotations

import os
import time

import numpy as np
import pandas as pd
import pytest

from puma_bench.report import runs_table
from puma_bench.report.loading import Run, Skipped, find_run_dirs, load_run, load_runs
from puma_bench.report.synthetic import random_front, write_run, write_sweep
from puma_bench.run import results


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PUMA_BENCH_CACHE_DIR", str(tmp_path / "cache"))


def _settle(folder, age_s=60.0):
    """Give every file below ``folder`` a modification time ``age_s`` ago (the table keeps settled runs only)."""
    t = time.time() - age_s
    for p in folder.rglob("*"):
        if p.is_file():
            os.utime(p, (t, t))


def _sweep(root):
    """Six complete runs (6 and 7 objectives, one without history), an incomplete and a failed one."""
    write_sweep(root, n_runs=4, archive=60, pop_size=8, n_gen=4)
    rng = np.random.default_rng(5)
    F = random_front(30, 7, rng, np.ones(7))
    write_run(root / "panda_seed=0", archive_F=F, population_F=F[:8], robot="panda", pop_size=8, n_gen=3, seed=0)
    write_run(root / "nohistory_seed=1", archive_F=F[:, :6], population_F=F[:5, :6], write_history=False,
              pop_size=5, n_gen=3, seed=1)
    write_run(root / "incomplete_seed=2", archive_F=F[:, :6], status=None, seed=2)
    write_run(root / "failed_seed=3", archive_F=F[:, :6], status=None, seed=3,
              error={"type": "RuntimeError", "message": "boom", "traceback": ""})
    _settle(root)
    return root


def _same(a, b):
    """Two loadings of one run folder are equal in every field, arrays bit for bit, history with its dtypes."""
    assert type(a) is type(b)
    if isinstance(a, Skipped):
        assert (a.path, a.reason, a.error) == (b.path, b.reason, b.error)
        return
    for f in ("path", "summary", "objective_names", "n_evals", "counts", "config"):
        assert getattr(a, f) == getattr(b, f), f
    for f in ("archive_F", "archive_X", "found_at", "population_F"):
        x, y = getattr(a, f), getattr(b, f)
        assert (x.dtype, x.shape) == (y.dtype, y.shape) and x.tobytes() == y.tobytes(), f
    if a.history is None:
        assert b.history is None
    else:
        pd.testing.assert_frame_equal(a.history, b.history, check_exact=True)


class _Counting:
    """load_run, counting the folders it was asked to read."""

    def __init__(self):
        self.read = []

    def __call__(self, d):
        self.read.append(d.name)
        return load_run(d)


def _load(root):
    counting = _Counting()
    dirs = find_run_dirs([root])
    return dirs, runs_table.load(dirs, counting, Run, min_runs=1), sorted(counting.read)


def test_the_table_gives_what_the_folders_give_and_is_read_instead_of_them(tmp_path):
    root = _sweep(tmp_path / "sweep")
    dirs, first, read = _load(root)
    assert len(read) == 8 and runs_table.table_path(root).is_file()
    fresh = [load_run(d) for d in dirs]
    for a, b in zip(fresh, first):
        _same(a, b)
    _, second, read = _load(root)
    assert read == ["failed_seed=3", "incomplete_seed=2"]   # only the runs that are not complete
    for a, b in zip(fresh, second):
        _same(a, b)
    assert any(r.history is None for r in second if isinstance(r, Run))
    assert {r.n_obj for r in second if isinstance(r, Run)} == {6, 7}
    nan_cells = [r.counts["history_nonfinite_cells"] for r in second if isinstance(r, Run) and r.history is not None]
    assert len(nan_cells) == 5
    # load_runs uses it too, below its threshold only when asked
    runs, skipped = load_runs([root], table_min_runs=1)
    assert len(runs) == 6 and len(skipped) == 2


def test_a_changed_or_touched_run_is_read_from_its_folder(tmp_path):
    root = _sweep(tmp_path / "sweep")
    _load(root)
    run = root / "1_operators=sbx_pm,seed=0"
    F = random_front(40, 6, np.random.default_rng(9), np.ones(6))
    write_run(run, archive_F=F, population_F=F[:8], operators="sbx_pm", pop_size=8, n_gen=4, seed=0)
    _settle(run)
    dirs, out, read = _load(root)
    assert run.name in read
    changed = out[dirs.index(run)]
    assert changed.archive_F.tobytes() == load_run(run).archive_F.tobytes()
    assert np.array_equal(np.sort(changed.archive_F, 0), np.sort(F[np.isfinite(F).all(1)], 0))
    # the same bytes with another modification time: read again too
    t = time.time() - 30
    os.utime(run / "population.parquet", (t, t))
    _, _, read = _load(root)
    assert run.name in read and len(read) == 3
    _, _, read = _load(root)
    assert read == ["failed_seed=3", "incomplete_seed=2"]


def test_a_run_written_just_now_is_not_kept(tmp_path):
    root = _sweep(tmp_path / "sweep")
    write_run(root / "new_seed=9", archive_F=np.eye(6) + 1, seed=9, pop_size=6, n_gen=2)   # not settled
    _, _, read = _load(root)
    assert "new_seed=9" in read
    _, out, read = _load(root)
    assert "new_seed=9" in read and len(read) == 3
    _settle(root / "new_seed=9")
    _load(root)
    _, _, read = _load(root)
    assert read == ["failed_seed=3", "incomplete_seed=2"]


def test_a_corrupt_table_or_another_sweeps_table_is_never_used(tmp_path):
    root = _sweep(tmp_path / "sweep")
    dirs, _, _ = _load(root)
    path = runs_table.table_path(root)
    data = bytearray(path.read_bytes())
    i = len(data) // 2
    data[i] ^= 0xFF                 # one flipped byte in the arrays
    path.write_bytes(bytes(data))
    _, out, read = _load(root)
    assert len(read) == 8           # every run read from its folder
    for a, b in zip([load_run(d) for d in dirs], out):
        _same(a, b)
    _, _, read = _load(root)        # the table was written again, and verifies
    assert len(read) == 2
    # a copy of the sweep: another folder, so the table of the first is not its table
    other = _sweep(tmp_path / "other")
    runs_table.table_path(other).parent.mkdir(parents=True, exist_ok=True)
    runs_table.table_path(other).write_bytes(path.read_bytes())
    _, _, read = _load(other)
    assert len(read) == 8


def test_the_table_holds_only_its_sweeps_runs_and_old_tables_are_pruned(tmp_path, monkeypatch):
    root = _sweep(tmp_path / "sweep")
    _load(root)
    results.write_text("not a run", root / "notes.txt")   # the sweep folder itself is never written
    assert sorted(p.name for p in root.iterdir()) == sorted(
        ["multirun.yaml", "notes.txt", *(d.name for d in find_run_dirs([root]))])
    monkeypatch.setattr(runs_table, "KEEP", 2)
    for k in range(3):
        _load(_sweep(tmp_path / f"s{k}"))
    kept = sorted(p.name for p in runs_table.table_path(root).parent.iterdir())
    assert len(kept) == 2 and runs_table.table_path(tmp_path / "s2").name in kept
    assert runs_table.table_path(root).name not in kept


def test_runs_from_the_table_hold_writable_arrays_as_from_their_folders(tmp_path):
    root = _sweep(tmp_path / "sweep")
    _load(root)
    _, out, read = _load(root)
    assert len(read) == 2
    for r in out:
        if isinstance(r, Run):
            assert r.archive_F.flags.writeable and r.population_F.flags.writeable and r.found_at.flags.writeable
