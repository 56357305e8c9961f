"""The cluster path: a sweep through ``hydra/launcher=submitit_slurm`` on a real single-node Slurm
that this module starts itself (``tests/app/slurm_cluster.py``; skipped with the reason where Slurm,
munge or root is missing).

One module-scoped cluster; the tests run in order: a 4-job sweep (complete runs, the same tables
as the basic launcher), its resume (finished jobs skipped, nothing rewritten), and ``scancel`` of a
running job (only temporary files left under the job's folder; a resume recomputes it), then the
study's machinery (``experiment=study_smoke`` at one seed, 18 jobs) through ``hydra/launcher=puma_bench_slurm``
in batches of 7 (three arrays) of tasks that each run 3 jobs.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from puma_bench.run.results import TABLES, read_summary

sys.path.insert(0, str(Path(__file__).resolve().parent))
import slurm_cluster  # noqa: E402
from test_app import SMOKE, assert_same_results, run_app, runs_below  # noqa: E402

REASON = slurm_cluster.why_not()
pytestmark = pytest.mark.skipif(REASON is not None, reason=f"no single-node Slurm here: {REASON}")

KILL_WAIT = 5  # s between scancel's SIGTERM and its SIGKILL on the test cluster
SLURM = ["hydra/launcher=submitit_slurm", "hydra.launcher.partition=debug", "hydra.launcher.cpus_per_task=1",
         "hydra.launcher.timeout_min=15", "hydra.launcher.mem_gb=null"]
# the test cluster has no accounting database: sacct fails on every poll, and submitit logs that twice
QUIET = {"SUBMITIT_LOG_LEVEL": "ERROR"}


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    root = tmp_path_factory.mktemp("slurm")
    t0 = time.monotonic()
    with slurm_cluster.single_node_slurm(root, kill_wait=KILL_WAIT) as env:
        print(f"single-node Slurm up in {time.monotonic() - t0:.1f} s")
        yield env


def squeue(env) -> list[tuple[str, str]]:
    out = subprocess.run(["squeue", "-h", "-r", "-o", "%i %T"], env=env, capture_output=True, text=True, check=True)
    return [tuple(line.split()) for line in out.stdout.splitlines() if line.strip()]


def test_sweep_on_slurm_matches_the_basic_launcher_and_resumes(cluster, tmp_path):
    t0 = time.monotonic()
    sweep = tmp_path / "slurm"
    args = [*SMOKE, "seed=0..3", f"hydra.sweep.dir={sweep}"]
    proc = run_app([*args, *SLURM], tmp_path, env={**cluster, **QUIET}, timeout=900)
    assert "Bypassing sacct" not in proc.stdout + proc.stderr  # quieted by SUBMITIT_LOG_LEVEL
    runs = runs_below(sweep)
    assert len(runs) == 4 and sorted(read_summary(r)["seed"] for r in runs) == [0, 1, 2, 3]
    assert (sweep / "report.md").is_file()
    logs = sorted((sweep / ".submitit").rglob("*_log.out"))
    assert len(logs) == 4, logs                       # four array tasks ran under Slurm
    basic = tmp_path / "basic"
    run_app([*SMOKE, "seed=0..3", f"hydra.sweep.dir={basic}"], tmp_path)
    ref = runs_below(basic)
    assert [p.name for p in ref] == [p.name for p in runs]
    for a, b in zip(ref, runs):
        assert_same_results(a, b)
    # resume: every job is skipped, nothing rewritten
    stamps = {p: p.stat().st_mtime_ns for r in runs for p in [r / "summary.json", *(r / t for t in TABLES)]}
    run_app([*args, *SLURM], tmp_path, env={**cluster, **QUIET}, timeout=900)
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    skipped = [p for p in (sweep / ".submitit").rglob("*_log.out") if "skipping" in p.read_text()]
    assert len(skipped) == 4, [p.read_text()[-500:] for p in (sweep / ".submitit").rglob("*_log.out")]
    print(f"slurm sweep + basic + resume: {time.monotonic() - t0:.1f} s")


def test_scancel_of_a_running_job_leaves_no_half_written_file(cluster, tmp_path):
    sweep = tmp_path / "cancel"
    # job 0 is long (the victim: 1500 generations, long enough to be running when cancelled; of 4 individuals, so
    # that its recomputation by the resume is short), job 1 short; tracking on: run.rrd is streamed into a temp
    # file the whole run, the likeliest half-written file
    args = ["--multirun", "experiment=smoke", "pop_size=4", "n_gen=1500,2", "seed=5", "print_every=10",
            f"hydra.sweep.dir={sweep}"]
    cmd = [sys.executable, "-m", "puma_bench", f"output_root={tmp_path / 'out'}", *args, *SLURM]
    app = subprocess.Popen(cmd, cwd=tmp_path, env=cluster, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 600
        while True:  # until the long task runs and has started writing its recording
            jobs = dict(squeue(cluster))
            victim = next((j for j in jobs if j.endswith("_0")), None)
            started = [p for p in sweep.glob("0_*/.run.rrd.*.tmp")]
            if victim and jobs[victim] == "RUNNING" and started:
                break
            assert app.poll() is None, app.stdout.read()
            assert time.monotonic() < deadline, f"the job did not start: {jobs}"
            time.sleep(0.5)
        time.sleep(2.0)  # well inside the run: generations are being logged
        t_cancel = time.monotonic()
        subprocess.run(["scancel", victim], env=cluster, check=True)
        while victim in dict(squeue(cluster)):
            assert time.monotonic() - t_cancel < KILL_WAIT + 60, "scancel did not end the job"
            time.sleep(0.2)
        gone_after = time.monotonic() - t_cancel
        # the short task finishes; the launcher then waits on the cancelled one (without sacct it
        # cannot tell the job is gone), so the app is stopped here as a user would with Ctrl-C
        while not list(sweep.glob("1_*/summary.json")):
            assert time.monotonic() - t_cancel < 600, "the short job did not finish"
            time.sleep(1)
    finally:
        if app.poll() is None:
            app.terminate()
        app.wait(timeout=60)
    print(f"scancel: job gone from the queue {gone_after:.1f} s after scancel (KillWait {KILL_WAIT} s)")
    (killed,) = sweep.glob("0_*")
    (done,) = sweep.glob("1_*")
    # what the killed job left: hydra's .hydra/ folder, its log and files under temporary names only
    names = {p.name for p in killed.iterdir() if p.is_file()}
    assert not names & {"summary.json", "run.rrd", *TABLES}, names
    assert names and all(n.endswith((".tmp", ".log")) or n == ".puma_bench.lock" for n in names), names
    err = next((sweep / ".submitit").rglob(f"{victim}_*log.err")).read_text()
    assert "Bypassing signal SIGTERM" in err  # submitit ignores SIGTERM; Slurm's SIGKILL ends the job
    assert gone_after < KILL_WAIT + 30
    # resume recomputes the killed job only
    before = (done / "summary.json").stat().st_mtime_ns
    proc = run_app([*args, *SLURM], tmp_path, env=cluster, timeout=900)
    assert (done / "summary.json").stat().st_mtime_ns == before
    assert read_summary(killed)["n_gen"] == 1500, proc.stdout[-2000:]
    assert not list(killed.glob(".*.tmp"))
    assert len(pd.read_parquet(killed / "history.parquet")) == 1501


def test_study_smoke_on_slurm_in_batches_of_grouped_tasks(cluster, tmp_path):
    """The study's sweeper on Slurm: its 18 jobs of one seed in batches of at most 7 (one array each: 3 arrays),
    3 jobs per array task (``hydra/launcher=puma_bench_slurm``): every run complete, each in its own folder, the
    report."""
    t0 = time.monotonic()
    sweep = tmp_path / "study"
    grouped = ["hydra/launcher=puma_bench_slurm", *SLURM[1:], "hydra.launcher.group_size=3"]
    one_seed = ["hydra.sweeper.params.seed='range(0,1)'", "hydra.sweeper.arms.random.seed='range(0,1)'"]
    proc = run_app(["experiment=study_smoke", *one_seed, "hydra.sweeper.max_batch_size=7", f"hydra.sweep.dir={sweep}",
                    *grouped], tmp_path, env={**cluster, **QUIET}, timeout=1200)
    runs = runs_below(sweep)
    assert len(runs) == 18 and all(read_summary(r) is not None for r in runs), proc.stdout[-2000:]
    assert (sweep / "report.md").is_file()
    logs = sorted((sweep / ".submitit").rglob("*_log.out"))
    arrays = {p.name.split("_")[0] for p in logs}
    assert len(arrays) == 3, logs                     # 7 + 7 + 4 jobs: three Slurm arrays
    assert len(logs) == 3 + 3 + 2, logs               # groups of 3: 3 + 3 + 2 array tasks
    assert sum("done: final HV" in p.read_text() for p in logs) == 8   # each task ran its jobs
    # the same bits as a local run of the same jobs (two of the grid's, by the study's own launcher), into
    # folders of the same names (the study's folders are named by the job's overrides)
    local = tmp_path / "local"
    run_app(["experiment=study_smoke", f"hydra.sweep.dir={local}",
             "hydra.sweeper.arms.manyobj=null", "hydra.sweeper.arms.random=null",   # the grid arm only,
             "operators=sbx_pm", "pop_size=8", "n_gen=1,2", "seed=0"], tmp_path)      # at these values
    ref = runs_below(local)
    assert len(ref) == 2
    for a in ref:
        assert_same_results(a, sweep / a.name)
    print(f"study_smoke on slurm, 3 arrays of grouped tasks: {time.monotonic() - t0:.1f} s")
