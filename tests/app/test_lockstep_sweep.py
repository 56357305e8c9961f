"""A sweep as typed runs its jobs in lockstep groups (hydra.launcher.lockstep, puma_bench.app.gathering):
every run's tables are the same bits as with one job after another and as under Hydra's basic launcher,
each run keeps its own folder, recording and log, and its log holds its own lines only."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from puma_bench.run import results
from puma_bench.run.verify import compare_runs

SMOKE = ["experiment=smoke", "seed=0..3", "print_every=1"]


def _sweep(folder: Path, *args: str) -> tuple[subprocess.CompletedProcess, list[Path]]:
    proc = subprocess.run([sys.executable, "-m", "puma_bench", *SMOKE, f"hydra.sweep.dir={folder}", *args],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc, results.find_runs([folder])


def test_lockstep_groups_give_the_bits_of_one_job_after_another(tmp_path):
    _, grouped = _sweep(tmp_path / "lockstep", "hydra.launcher.n_jobs=1")      # one group of 4, in-process
    _, pooled = _sweep(tmp_path / "pool", "tracking=none")                    # 2 workers x 1 group of 2
    _, single = _sweep(tmp_path / "one_by_one", "tracking=none", "hydra.launcher.lockstep=1")
    _, basic = _sweep(tmp_path / "basic", "tracking=none", "hydra/launcher=basic")
    assert len(grouped) == len(pooled) == len(single) == len(basic) == 4
    for runs in (grouped, pooled, single):
        for a, b in zip(runs, basic):
            assert a.name.split(",")[:2] == b.name.split(",")[:2] and compare_runs(a, b, 6) == [], a
    for a, b in zip(pooled, single):   # a group's .hydra/ files (puma_bench.app.lean_job) are Hydra's run_job's
        for name in ("config.yaml", "overrides.yaml"):
            assert (a / ".hydra" / name).read_bytes() == (b / ".hydra" / name).read_bytes(), (a, name)
    for k, run in enumerate(grouped):                      # its own recording and its own lines
        assert (run / "run.rrd").stat().st_size > 0
        log = (run / "puma_bench.log").read_text()
        assert "done: final HV" in log and f"seed={k}" in run.name
        summary = results.read_summary(run)
        assert f"final HV {summary['final_hv']:.4f}" in log and log.count("done: final HV") == 1
        assert log.count("gen    3/3") == 1, log            # the run's own progress lines, once
    assert (tmp_path / "lockstep" / "sweep.rrd").is_file()


def test_lockstep_setting_is_checked(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "puma_bench", *SMOKE, f"hydra.sweep.dir={tmp_path / 's'}",
                           "tracking=none", "hydra.launcher.lockstep=0"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 2 and proc.stderr.strip().count("\n") == 0, proc.stderr   # one line
    assert "hydra.launcher.lockstep must be 'auto' (groups of up to 16) or an integer >= 1" in proc.stderr
    assert not (tmp_path / "s").exists()                                                  # nothing written


def test_a_locked_folder_stops_the_group_there_as_the_basic_launcher_does(tmp_path):
    """A resumed sweep whose job 2 folder is held by another process: jobs 0 and 1 (prepared before it) run
    and complete, job 2 is refused in one line naming the holder, job 3 never starts; exit 2."""
    from puma_bench.app.folders import FolderLock

    sweep = tmp_path / "sweep"
    call = [sys.executable, "-m", "puma_bench", *SMOKE, "tracking=none", "hydra.launcher.n_jobs=1",
            f"hydra.sweep.dir={sweep}"]
    assert subprocess.run(call, capture_output=True, text=True, timeout=600).returncode == 0
    runs = results.find_runs([sweep])
    for run in runs:                                   # as if the sweep had been killed: every run to do again
        (run / results.SUMMARY).unlink()
    lock = FolderLock(runs[2], "run").acquire()
    try:
        proc = subprocess.run(call, capture_output=True, text=True, timeout=600)
    finally:
        lock.release()
    assert proc.returncode == 2, proc.stderr[-2000:]
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("puma_bench: error:")]
    assert len(errors) == 1 and str(os.getpid()) in errors[0], proc.stderr
    assert [results.run_status(r)[0] == "complete" for r in runs] == [True, True, False, False]
    assert "[0] done: final HV" in proc.stdout and "[1] done: final HV" in proc.stdout
    assert "[3] " not in proc.stdout                      # job 3 never started
