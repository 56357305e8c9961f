"""Issue 15, every case as a test: never lose or mix a user's data (real processes, files, signals).

1 a run deletes nothing it did not write; 2 one folder per run, one sweep per folder (OS lock);
3 complete means verified (sizes + SHA-256, tables against the schema) in resume, report and merge;
4 a full disk leaves no partial file under a final name; 5 every value checked up front;
6 no orphan workers after kill -9 of the parent; 7 the API's gains and thread checks.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from puma_bench.run import results
from puma_bench.run.results import read_summary, run_status

SMOKE = ["experiment=smoke"]


def app(args, cwd, timeout=300, **kw):
    return subprocess.run([sys.executable, "-m", "puma_bench", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, **kw)


def one_error_line(proc, code=2):
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == code, proc.stderr[-3000:]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr[-3000:]
    return lines[0]


def tree(path: Path) -> dict[str, str]:
    """Every file below ``path`` with its SHA-256 (what must stay unchanged)."""
    return {str(p.relative_to(path)): results.file_record(p)["sha256"] for p in sorted(path.rglob("*")) if p.is_file()}


def results_tree(path: Path) -> dict[str, str]:
    """:func:`tree` but the lock file (its content is the last holder's pid)."""
    return {k: v for k, v in tree(path).items() if Path(k).name != ".puma_bench.lock"}


def dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def runs_below(path: Path) -> list[Path]:
    return sorted(p.parent for p in path.rglob("summary.json"))


# --------------------------------------------------------------------------- 1 user's files


def test_1_run_refuses_a_folder_with_user_files_and_deletes_nothing(tmp_path):
    p = tmp_path / "p"
    p.mkdir()
    (p / ".env").write_text("s\n")
    (p / "demo.rrd").write_text("x\n")
    before = tree(p)
    line = one_error_line(app([*SMOKE, "hydra.run.dir=."], p))
    assert "hydra.run.dir=." in line and ".env" in line and "demo.rrd" in line
    assert tree(p) == before and sorted(x.name for x in p.iterdir()) == [".env", "demo.rrd"]   # not even .hydra


def test_1_a_run_removes_only_its_own_dead_temporaries(tmp_path):
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        keep = [".env", "demo.rrd", "x.tmp", ".history.parquet.123.tmp", f".a.{live.pid}.0123456789ab.puma_bench.tmp"]
        for name in keep:
            (tmp_path / name).write_text("mine\n")
        stale = tmp_path / f".run.rrd.{dead_pid()}.0123456789ab.puma_bench.tmp"
        stale.write_text("left by a killed run\n")
        results.clear_partial(tmp_path)
        assert sorted(x.name for x in tmp_path.iterdir()) == sorted(keep)
    finally:
        live.kill()
        live.wait()


# --------------------------------------------------------------------------- 2 shared folders


def test_2_two_runs_started_together_get_two_consistent_folders(tmp_path):
    procs = [subprocess.Popen([sys.executable, "-m", "puma_bench", *SMOKE, f"seed={s}", "output_root=out",
                               "print_every=0"],
                              cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for s in (1, 2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1][-2000:] for o in outs]
    runs = runs_below(tmp_path / "out")
    assert len(runs) == 2 and runs[0] != runs[1]
    for run in runs:
        overrides = (run / ".hydra" / "overrides.yaml").read_text()
        seed = read_summary(run)["seed"]
        assert f"seed={seed}" in overrides and run_status(run) == ("complete", "")
        assert pd.read_parquet(run / "history.parquet")["generation"].tolist() == [0, 1, 2, 3]


def test_2_second_sweep_on_a_locked_folder_exits_2_naming_the_holder(tmp_path):
    sweep = tmp_path / "sw"
    first = subprocess.Popen([sys.executable, "-m", "puma_bench", *SMOKE, "tracking=none", "seed=0..1", "n_gen=200",
                              f"hydra.sweep.dir={sweep}"], cwd=tmp_path, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while not ((sweep / ".puma_bench.lock").is_file() and (sweep / ".puma_bench.lock").read_text()):
            assert first.poll() is None and time.time() < deadline, first.stderr.read() if first.poll() else "slow"
            time.sleep(0.2)
        second = app([*SMOKE, "tracking=none", "seed=0..1", f"hydra.sweep.dir={sweep}"], tmp_path)
        line = one_error_line(second)
        assert f"pid {first.pid}" in line and "in use by another sweep" in line
    finally:
        first.kill()
        first.wait()
    assert first.returncode == -signal.SIGKILL


# --------------------------------------------------------------------------- 3 verified results


@pytest.fixture(scope="module")
def finished_sweep(tmp_path_factory):
    """A finished 4-job sweep (with recordings) and a pristine copy of it."""
    base = tmp_path_factory.mktemp("sweep")
    sweep = base / "sw"
    proc = app([*SMOKE, "seed=0..3", "print_every=0", f"hydra.sweep.dir={sweep}"], base, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    pristine = base / "pristine"
    shutil.copytree(sweep, pristine)
    return sweep, pristine


def _damage(sweep: Path) -> dict[str, Path]:
    jobs = {read_summary(r)["seed"]: r for r in runs_below(sweep)}
    h = jobs[0] / "history.parquet"
    h.write_bytes(h.read_bytes()[: h.stat().st_size // 2])               # truncated
    (jobs[1] / "population.parquet").write_bytes(b"")                     # emptied
    r = jobs[2] / "run.rrd"
    r.write_bytes(r.read_bytes()[: r.stat().st_size - 200])               # cut (no footer)
    a = pd.read_parquet(jobs[3] / "archive.parquet")
    a.loc[0, "iae2"] = -5.0                                               # a well-formed file holding a lie
    a.to_parquet(jobs[3] / "archive.parquet", index=False)
    return {"history": jobs[0], "population": jobs[1], "rrd": jobs[2], "archive": jobs[3]}


def test_3_summary_records_sizes_and_checksums(finished_sweep):
    sweep, _ = finished_sweep
    for run in runs_below(sweep):
        files = json.loads((run / "summary.json").read_text())["files"]
        assert sorted(files) == ["archive.parquet", "history.parquet", "population.parquet", "run.rrd", "run_best.rrd"]
        for name, rec in files.items():
            assert rec == results.file_record(run / name)
        assert run_status(run) == ("complete", "")


def test_3_complete_means_consistent_files_listed_and_labels_as_configured(finished_sweep, tmp_path):
    """A summary without its file list, or whose label (seed, operators) its .hydra/config.yaml contradicts:
    corrupt, with the reason; the listing and the report then leave the run out instead of relabelling it."""
    _, pristine = finished_sweep
    sweep = tmp_path / "sw"
    shutil.copytree(pristine, sweep)
    a, b, *_ = runs_below(sweep)
    s = json.loads((a / "summary.json").read_text())
    del s["files"]
    (a / "summary.json").write_text(json.dumps(s))
    s = json.loads((b / "summary.json").read_text())
    s["operators"] = "realvalued" if s["operators"] != "realvalued" else "sbx_pm"
    (b / "summary.json").write_text(json.dumps(s))
    assert run_status(a) == ("corrupt", "summary.json lists no files (their sizes and SHA-256): the run cannot be "
                                        "verified")
    status, reason = run_status(b)
    assert status == "corrupt" and reason.startswith(f"summary.json says operators={s['operators']!r}, the run's "
                                                     ".hydra/config.yaml"), reason
    assert read_summary(a) is None and read_summary(b) is None


def _rehashed(run: Path, table: str, df: pd.DataFrame) -> None:
    """``df`` written as the run's ``table`` and its size / SHA-256 put into the summary (a forger's care)."""
    df.to_parquet(run / table, index=False)
    s = json.loads((run / "summary.json").read_text())
    s["files"][table] = results.file_record(run / table)
    (run / "summary.json").write_text(json.dumps(s))


def test_3_tables_cut_or_swapped_and_rehashed_contradict_the_summary(finished_sweep, tmp_path):
    """Tables that match their recorded checksums but not the run: a population cut to one row, a history
    without its last generation, another run's history. Each is corrupt with the reason, not complete."""
    _, pristine = finished_sweep
    sweep = tmp_path / "sw"
    shutil.copytree(pristine, sweep)
    a, b, c, *_ = runs_below(sweep)
    _rehashed(a, "population.parquet", pd.read_parquet(a / "population.parquet").iloc[:1])
    _rehashed(b, "history.parquet", pd.read_parquet(b / "history.parquet").iloc[:-1])
    other = pd.read_parquet(a / "history.parquet")
    other["n_evals"] += 1   # another run's history (one more evaluation at every generation)
    _rehashed(c, "history.parquet", other)
    pop = json.loads((a / "summary.json").read_text())["pop_size"]
    assert run_status(a) == ("corrupt", f"population.parquet: 1 rows, the run's pop_size is {pop}")
    status, reason = run_status(b)
    assert status == "corrupt" and reason.startswith("summary.json says n_evals="), reason
    status, reason = run_status(c)
    assert status == "corrupt" and "the history's last row" in reason, reason
    assert [run_status(r)[0] for r in runs_below(pristine)] == ["complete"] * 4


def test_3_damaged_runs_are_corrupt_refused_by_merge_listed_by_report_recomputed_by_resume(finished_sweep, tmp_path):
    src, pristine = finished_sweep
    sweep = tmp_path / "sw"
    shutil.copytree(pristine, sweep)
    bad = _damage(sweep)
    for what, run in bad.items():
        status, reason = run_status(run)
        assert status == "corrupt", (what, reason)
        assert reason and read_summary(run) is None
    assert "run.rrd" in run_status(bad["rrd"])[1] and "history.parquet" in run_status(bad["history"])[1]

    merge = subprocess.run([sys.executable, "-m", "puma_bench.tracking.merge", str(sweep)], capture_output=True,
                           text=True, timeout=300)
    assert merge.returncode != 0 and "corrupt" in merge.stderr and bad["rrd"].name in merge.stderr, merge.stderr
    assert (
        not (sweep / "sweep.rrd").exists()
        or (sweep / "sweep.rrd").read_bytes() == (pristine / "sweep.rrd").read_bytes()
    )

    out = tmp_path / "r.md"
    rep = subprocess.run([sys.executable, "-m", "puma_bench.report", str(sweep), "--out", str(out), "--no-simulate"],
                         capture_output=True, text=True, timeout=600)
    assert rep.returncode == 0, rep.stderr[-3000:]
    text = out.read_text()
    for run in bad.values():   # named relative to the report (committed reports name no machine's paths)
        assert f"`{os.path.relpath(run, out.parent)}`" in text
    assert text.count("corrupt: ") >= 4

    resumed = app([*SMOKE, "seed=0..3", "print_every=0", f"hydra.sweep.dir={sweep}"], tmp_path, timeout=900)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert resumed.stdout.count("skipping") == 0 or all(str(r) not in l for r in bad.values()
                                                      for l in resumed.stdout.splitlines() if "skipping" in l)
    for run in bad.values():
        assert run_status(run) == ("complete", ""), run
        twin = pristine / run.name
        for table in results.TABLES:   # the recomputed run has the same bits as the untouched one
            pd.testing.assert_frame_equal(*(pd.read_parquet(d / table).drop(columns=["wall_time", "eval_time"],
                                                                             errors="ignore") for d in (run, twin)))


# --------------------------------------------------------------------------- 4 disk full


def _tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


def test_4_full_disk_leaves_no_partial_file_and_says_why_in_one_line(tmp_path):
    disk = tmp_path / "disk"
    if not _tmpfs(disk, "3m"):
        pytest.skip("cannot mount a tmpfs here (needs root and mount -t tmpfs); the fault is the real ENOSPC")
    try:
        sums, failed = {}, None
        for seed in range(12):
            proc = app([*SMOKE, f"seed={seed}", f"output_root={disk}", "print_every=0"], tmp_path)
            if proc.returncode != 0:
                failed = proc
                break
            sums = {r: tree(r) for r in runs_below(disk)}
        assert failed is not None, "3 MB never filled up"
        # ours is one line; rerun's own (Rust) logger may add its ERROR/WARN lines about the same write
        ours = [x for x in failed.stderr.splitlines() if "re_" not in x and "rerun" not in x.lower()]
        assert ours == [f"puma_bench: error: No space left on device: {ours[0].rsplit(': ', 1)[-1]}"], failed.stderr
        assert "Traceback" not in failed.stderr and failed.returncode == 1
        for run, files in sums.items():          # earlier runs intact, bit for bit
            assert tree(run) == files and run_status(run) == ("complete", "")
        new = [d for d in (disk / "smoke").iterdir() if d not in sums]
        assert len(new) == 1
        status, _ = run_status(new[0])
        assert status in ("failed", "incomplete")
        for name in (*results.TABLES, "run.rrd", "summary.json"):   # anything under a final name is whole
            f = new[0] / name
            if f.exists() and name.endswith(".parquet"):
                pd.read_parquet(f)
            if f.exists() and name == "run.rrd":
                from puma_bench.tracking.rerun_tracker import verify_recording

                verify_recording(f)
        assert not [f for f in new[0].iterdir() if f.name.endswith(results.TMP_SUFFIX)]
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


# --------------------------------------------------------------------------- 5 values up front


BAD = {
    "empty output_root": (["output_root="], "output_root"),
    "escaping experiment_name": (["experiment_name=../../escape"], "experiment_name"),
    "scatter objective 99": (["tracking.scatter_objectives=[1,2,99]"], "tracking.scatter_objectives"),
    "tracking.file outside": (["tracking.file=../x.rrd"], "tracking.file"),
    # a recording may never take a results file's name (it would overwrite or shadow it)
    "tracking.file a results file": (["tracking.file=history.parquet"], "tracking.file must be one file name ending "
                                                                         "in .rrd"),
    "two jobs in one folder": (["seed=0,1", "hydra.sweep.subdir=same", "hydra/launcher=basic"],
                               "hydra.sweep.subdir must give each of the 2 jobs its own folder"),
    "job folders outside the sweep": (["seed=0,1", "hydra.sweep.subdir=../../escape_${hydra.job.num}"],
                                      "hydra.sweep.subdir must stay inside the sweep folder"),
    "a user's folder as a job's": (["seed=0,1", "hydra.sweep.subdir=../../mine"],
                                   "hydra.sweep.subdir must stay inside the sweep folder"),
    "an algorithm key nothing reads": (["+algorithm.foo=1"], "unknown key 'algorithm.foo' (added with +; "
                                                              "algorithm=nsga2 has no such key)"),
    "a back-end key nothing reads": (["+backend.foo=1"], "unknown key 'backend.foo' (added with +; backend=pymoo"),
    "output under /proc": (["output_root=/proc/x"], "cannot make or write this folder"),
    "tracking.file the summary": (["tracking.file=summary.json"], "tracking.file must be one file name ending in .rrd"),
    "typo added with +": (["+pop_sise=10"], "did you mean pop_size"),
    "seed above 2^32-1": (["seed=99999999999999999999"], "seed must be an integer in [0, 4294967295]"),
    "seed range past 2^32-1": (["seed=4294967290..4294967296"], "seed must be an integer in [0, 4294967295]"),
    "a million seeds without --yes": (["seed=0..1000000"], "1000001 jobs"),
    "n_jobs=0": (["seed=0..1", "hydra/launcher=joblib", "hydra.launcher.n_jobs=0"], "hydra.launcher.n_jobs"),
    "app launcher n_jobs=0": (["seed=0..1", "hydra.launcher.n_jobs=0"], "hydra.launcher.n_jobs must be 'auto'"),
    "report compares nothing": (
        ["seed=0..1", "hydra.callbacks.sweep_outputs.compare=[]"],
        "hydra.callbacks.sweep_outputs.compare must be a non-empty list of distinct names",
    ),
    "report factor typo, one run": (
        ["hydra.callbacks.sweep_outputs.compare=[operatrs]"],
        "compare must be a non-empty list of distinct names out of backend, algorithm, "
        "operators, pop_size, n_gen or dotted config keys (e.g. operators.mutation.range), got ['operatrs']",
    ),
    "enabled tracker that records nothing": (
        ["tracking=none", "tracking.enabled=true"],
        "tracking.enabled: true needs a tracker that records (tracking=rerun or tracking=mlflow)",
    ),
    "scenario key typo": (
        ["+scenario.plant.paylod=1"],
        "unknown key 'scenario.plant.paylod': nothing reads it; did you mean payload?",
    ),
    # job folders named by their overrides: a value with a '/' would put one elsewhere (Hydra writes .hydra/
    # there before any job of ours runs); a swept key left out of the names would give two jobs one folder
    "a path value in a job's name": (["tracking=rerun", "tracking.url=a,../../../esc"],
                                     "and tracking.url=a,../../../esc holds a '../': its job folder would lie outside "
                                     "the sweep"),
    "a swept value ending in /.. in a job's name": (
        ["tracking=rerun", "tracking.url=x/..,a", "hydra.job.config.override_dirname.exclude_keys=[tracking]"],
        "and tracking.url=x/..,a holds a '../'"),
    "the job's log into a user's file": (["hydra.job_logging.handlers.file.filename=/tmp/user.log"],
                                         "hydra.job_logging.handlers.file.filename must be the run folder's log"),
    "a name separator with a path": (["seed=0,1", "hydra.job.config.override_dirname.kv_sep=/../../",
                                      "hydra.sweep.subdir=${hydra.job.override_dirname}"],
                                     "hydra.job.config.override_dirname.kv_sep must not hold a path separator"),
    "a swept key left out of the names, spelled ++": (
        ["++seed=0,1", "hydra.sweep.subdir=${hydra.job.override_dirname}",
         "hydra.job.config.override_dirname.exclude_keys=[seed]", "hydra/launcher=basic"],
        "the swept key seed is in hydra.job.config.override_dirname.exclude_keys"),
    "a subdir interpolating another key": (["seed=0,1", "hydra.sweep.subdir=${oc.env:PWD}/esc_${hydra.job.num}"],
                                           "hydra.sweep.subdir may interpolate only ${hydra.job.num} and"),
    "Hydra's config written elsewhere": (["hydra.output_subdir=../mine"], "hydra.output_subdir must be .hydra"),
    "the job's log written elsewhere": (["hydra.job.name=../x"], "hydra.job.name must be puma_bench"),
    "a Hydra key nothing reads, spelled ++": (["++hydra.foo=1"], "unknown key 'hydra.foo' (added with +)"),
    "a swept key left out of the job names": (
        ["seed=0,1", "hydra.sweep.subdir=${hydra.job.override_dirname}",
         "hydra.job.config.override_dirname.exclude_keys=[seed]", "hydra/launcher=basic"],
        "the swept key seed is in hydra.job.config.override_dirname.exclude_keys: jobs would share a folder"),
    # Hydra's own namespace: an addition to a fixed section is stored and read by nothing
    "a Hydra key nothing reads": (["+hydra.foo=1"], "unknown key 'hydra.foo' (added with +): hydra has no such key"),
    "a Hydra job key nothing reads": (["+hydra.job.foo=1"], "unknown key 'hydra.job.foo' (added with +)"),
    "a sweep of Hydra's settings": (["+hydra.sweeper.params.seed=0,1"],
                                    "Hydra's own settings cannot be swept; to sweep seed, write seed=0,1"),
    "a sweeper param as a sweep": (["hydra.sweeper.params.seed=range(0,2)"],
                                   "Hydra's own settings cannot be swept; to sweep seed, write seed=range(0,2) or "
                                   "quote the value: hydra.sweeper.params.seed='range(0,2)'"),
    "a sweeper param the experiment lacks": (["hydra.sweeper.params.seed=3"],
                                             "this experiment sweeps no seed by itself, so there is nothing to "
                                             "replace; sweep it directly: seed=3"),
    "another primary config": (["-cn", "mine"], "-cn: puma_bench runs its own config (conf/config.yaml)"),
    "another config path": (["--config-path=/tmp"], "--config-path: puma_bench runs its own config"),
    # sizes that need more memory than any machine here has free: refused before a folder exists
    "a population of ten million": (["pop_size=10000000"], "GiB of memory, more than the"),
    "a billion Monte-Carlo samples": (["archive_mc_samples=1000000000"], "GiB of memory, more than the"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_5_bad_value_one_line_exit_2_nothing_written(case, tmp_path):
    args, expect = BAD[case]
    proc = app([*SMOKE, "output_root=out", *args] if args[0] != "output_root=" else [*SMOKE, *args], tmp_path,
               timeout=120)
    line = one_error_line(proc)
    assert expect in line, line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("inherited", ["dead", "abc"])
def test_5_a_stale_parent_pid_in_the_environment_does_not_stop_the_workers(inherited, tmp_path):
    """PUMA_BENCH_PARENT_PID left in a copied environment (a dead pid, or garbage): the app's own pid replaces
    it, and both workers finish their jobs (they exited with code 70 when it was trusted)."""
    env = {**os.environ, "PUMA_BENCH_PARENT_PID": str(dead_pid()) if inherited == "dead" else inherited}
    proc = app([*SMOKE, "tracking=none", "seed=0,1", "output_root=out"], tmp_path, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert [read_summary(r)["status"] for r in runs_below(tmp_path / "out")] == ["complete", "complete"]


def test_5_a_study_without_a_baseline_family_is_refused_before_any_job(tmp_path):
    # (a mapping override merges into conf/config.yaml's: the family is deleted instead)
    proc = app(["experiment=study_smoke", "output_root=out", "~hydra.callbacks.sweep_outputs.baseline.operators"],
               tmp_path, timeout=120)
    assert "hydra.callbacks.sweep_outputs.baseline.operators is missing" in one_error_line(proc)
    assert list(tmp_path.iterdir()) == []


def test_5_sweep_dir_that_is_a_file_and_report_paths(tmp_path):
    f = tmp_path / "afile"
    f.write_text("mine\n")
    line = one_error_line(app([*SMOKE, "seed=0..1", f"hydra.sweep.dir={f}"], tmp_path, timeout=120))
    assert "hydra.sweep.dir" in line and "is a file" in line and f.read_text() == "mine\n"
    empty = tmp_path / "empty"
    empty.mkdir()
    rep = subprocess.run([sys.executable, "-m", "puma_bench.report", str(empty)], capture_output=True, text=True)
    assert "no run folders" in one_error_line(rep) and list(empty.iterdir()) == []


def test_5_report_out_under_a_file(finished_sweep, tmp_path):
    sweep, _ = finished_sweep
    f = tmp_path / "afile"
    f.write_text("mine\n")
    rep = subprocess.run([sys.executable, "-m", "puma_bench.report", str(sweep), "--out", str(f / "r.md")],
                         capture_output=True, text=True)
    assert "--out" in one_error_line(rep) and f.read_text() == "mine\n"


# --------------------------------------------------------------------------- 6 orphans


def _descendants(pid: int) -> set[int]:
    kids: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(d.name))
    out, todo = set(), [pid]
    while todo:
        for k in kids.get(todo.pop(), []):
            out.add(k)
            todo.append(k)
    return out


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _kill_9_leaves_none_alive(parent: subprocess.Popen, pids: set[int], wait: float = 10.0) -> bool:
    """SIGKILL ``parent``; True once none of ``pids`` is alive (within ``wait`` s), False otherwise."""
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.time() + wait
    while time.time() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.25)
    return not [p for p in pids if _alive(p)]


@pytest.mark.parametrize("launcher", [["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"], []],
                         ids=["joblib", "as typed"])
def test_6_kill_9_of_a_sweep_leaves_no_worker(tmp_path, launcher):
    sweep = tmp_path / "sw"
    parent = subprocess.Popen([sys.executable, "-m", "puma_bench", *SMOKE, "tracking=none", "seed=0..1", "n_gen=400",
                               *launcher, f"hydra.sweep.dir={sweep}"],
                              cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 180
    seen: set[int] = set()
    while time.time() < deadline and not list(sweep.glob("*/.hydra")):   # a worker is running a job
        seen |= _descendants(parent.pid)
        time.sleep(0.2)
    time.sleep(1.0)
    seen |= _descendants(parent.pid)
    assert seen, "no worker started"
    assert _kill_9_leaves_none_alive(parent, seen)


def test_6_kill_9_while_a_report_draws_leaves_no_figure_worker(tmp_path):
    """The report's figure workers (forked by puma_bench.report.figures.drawing) exit when the process that
    forked them is killed: none may outlive it holding an inherited lock (the sweep folder's)."""
    code = ("import os, sys, time\n"
            "from puma_bench.report import figures\n"
            "with figures.drawing(2) as used:\n"
            "    print(int(used), flush=True)\n"
            "    time.sleep(120)\n")
    parent = subprocess.Popen([sys.executable, "-c", code], cwd=tmp_path, stdout=subprocess.PIPE, text=True)
    used = parent.stdout.readline().strip()
    workers = _descendants(parent.pid)
    assert used == "1" and len(workers) >= 2, (used, workers)   # two workers (and the pool's own helpers)
    assert _kill_9_leaves_none_alive(parent, workers)


def test_6_a_killed_merge_leftover_is_removed_by_the_next_merge(finished_sweep, tmp_path):
    _, pristine = finished_sweep
    sweep = tmp_path / "sw"
    shutil.copytree(pristine, sweep)
    stale = sweep / f".sweep.rrd.{dead_pid()}.0123456789ab{results.TMP_SUFFIX}"
    stale.write_bytes(b"half a merge")
    mine = sweep / "notes.tmp"
    mine.write_text("mine\n")
    proc = subprocess.run([sys.executable, "-m", "puma_bench.tracking.merge", str(sweep)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert not stale.exists() and mine.read_text() == "mine\n"


# --------------------------------------------------------------------------- 7 API


@pytest.mark.parametrize("gains, what", [
    ([[1.0] * 12, [1.0] * 11], "ragged"),
    (["50"] * 12, "strings"),
    (np.ones(12, dtype=bool), "booleans"),
    (np.ones(12) + 1j, "complex"),
])
def test_7_gains_that_are_not_a_real_matrix(gains, what):
    from puma_bench.problem.problem import evaluate

    with pytest.raises(ValueError, match=what):
        evaluate(gains, "realistic", evaluator="pinocchio")


@pytest.mark.parametrize("n", [0, -3, True, 1.5])
def test_7_num_threads_below_one(n):
    from puma_bench.problem.problem import evaluate, reference_gains

    with pytest.raises(ValueError, match="num_threads must be an integer >= 1"):
        evaluate(reference_gains(), "paper", num_threads=n, allow_out_of_bounds=True)


def test_4_ctrl_c_ends_with_the_job_table_and_one_line(tmp_path):
    """SIGINT to the whole process group (what a terminal's Ctrl-C sends) in the middle of a sweep: the job
    table of what finished, one line on stderr, exit 130, no traceback, no worker left."""
    proc = subprocess.Popen([sys.executable, "-m", "puma_bench", *SMOKE, "tracking=none", "seed=0..3", "n_gen=400",
                             "output_root=out"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,
                            # a background child ignores SIGINT; a terminal's foreground job does not
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while not list(tmp_path.rglob("puma_bench.log")) and time.time() < deadline:   # the jobs have started
        time.sleep(0.2)
    time.sleep(2.0)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-2000:]
    (sweep,) = (tmp_path / "out" / "smoke").iterdir()   # the time-stamped folder it made: named to resume
    want = ("puma_bench: interrupted (Ctrl-C): finished jobs are kept; resume the rest with the same command and "
            f"hydra.sweep.dir=out/smoke/{sweep.name}")
    assert err.strip().splitlines() == [want], err[-2000:]
    assert "job  overrides" in out and "4 job(s)" in out
    time.sleep(1.0)
    with pytest.raises(ProcessLookupError):   # the group is gone: no worker outlived the call
        os.killpg(proc.pid, 0)


def test_5_config_dir_goes_through_validation_and_the_folder_check(tmp_path):
    """--config-dir DIR (a user's experiment in it): validated and claimed as any call. A user's folder as
    hydra.run.dir is refused and untouched; a bad value is one line with nothing written; DIR's own
    experiment runs."""
    mine = tmp_path / "mine"
    (mine / "experiment").mkdir(parents=True)
    (mine / "experiment" / "mine.yaml").write_text("# @package _global_\ndefaults:\n  - smoke\n  - _self_\n"
                                                   "pop_size: 6\n")
    user = tmp_path / "user"
    user.mkdir()
    (user / "summary.json").write_text('{"mine": 1}')
    (user / "error.json").write_text('{"e": 1}')
    line = one_error_line(app(["--config-dir", str(mine), "experiment=mine", "tracking=none", "hydra.run.dir=."],
                              user))
    assert "hydra.run.dir=. is not empty and not a puma_bench run folder" in line, line
    assert (user / "summary.json").read_text() == '{"mine": 1}' and (user / "error.json").read_text() == '{"e": 1}'
    work = tmp_path / "work"
    work.mkdir()
    line = one_error_line(app([f"--config-dir={mine}", "experiment=mine", "pop_size=1", "output_root=out"], work))
    assert line == "puma_bench: error: pop_size must be an integer >= 2, got 1" and list(work.iterdir()) == []
    proc = app(["-cd", str(mine), "experiment=mine", "tracking=none", "output_root=out"], work)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert [read_summary(r)["pop_size"] for r in runs_below(work / "out")] == [6]


def test_1_a_complete_run_is_never_overwritten_by_another_config(tmp_path):
    """A second single run of another config into an occupied hydra.run.dir, and a sweep of other overrides
    into a sweep folder with complete runs: one line each, before Hydra writes its .hydra/; every file kept.
    The same call again is a resume (skipped), as before."""
    first = app([*SMOKE, "tracking=none", "seed=1", "hydra.run.dir=R"], tmp_path)
    assert first.returncode == 0, first.stderr[-2000:]
    before = results_tree(tmp_path / "R")
    line = one_error_line(app([*SMOKE, "tracking=none", "seed=2", "hydra.run.dir=R"], tmp_path))
    assert line == ("puma_bench: error: hydra.run.dir=R holds a complete run of another config (experiment=smoke, "
                    "operators=realvalued, seed=1); choose a new folder (a run is never overwritten)"), line
    assert results_tree(tmp_path / "R") == before and read_summary(tmp_path / "R")["seed"] == 1
    again = app([*SMOKE, "tracking=none", "seed=1", "hydra.run.dir=R"], tmp_path)
    assert again.returncode == 0 and "skipping R: complete" in again.stdout, again.stderr[-2000:]
    kept = results_tree(tmp_path / "R")
    assert kept.pop("puma_bench.log") != before.pop("puma_bench.log") and kept == before   # the log says "skipping"

    sweep = app([*SMOKE, "tracking=none", "seed=0..1", "hydra.sweep.dir=S"], tmp_path)
    assert sweep.returncode == 0, sweep.stderr[-2000:]
    before = results_tree(tmp_path / "S")
    line = one_error_line(app([*SMOKE, "tracking=none", "seed=0..2", "hydra.sweep.dir=S"], tmp_path))
    assert line.startswith("puma_bench: error: hydra.sweep.dir=S holds 2 complete run(s) of another sweep (made "
                           "with the overrides experiment=smoke seed=range(0,2) tracking=none)"), line
    assert results_tree(tmp_path / "S") == before
    # how it runs is not what it computes: the same sweep on another launcher resumes it
    resumed = app([*SMOKE, "tracking=none", "seed=0..1", "hydra.sweep.dir=S", "hydra/launcher=basic"], tmp_path)
    assert resumed.returncode == 0 and resumed.stdout.count("complete (kept)") == 2, resumed.stderr[-2000:]


def test_1_a_single_run_holds_its_folder_before_hydra_writes(tmp_path):
    """The pre-flight locks a single run's folder: a second call while it is held exits 2 naming the holder,
    and the held folder's .hydra/ is not rewritten."""
    from puma_bench.run.folder_lock import FolderLock

    (tmp_path / "R").mkdir()
    with FolderLock(tmp_path / "R", "run"):
        line = one_error_line(app([*SMOKE, "tracking=none", "hydra.run.dir=R"], tmp_path))
    assert line.startswith("puma_bench: error: R is in use by another run (pid ") and "wait for it" in line, line
    assert sorted(p.name for p in (tmp_path / "R").iterdir()) == [".puma_bench.lock"]


def test_4_ctrl_c_while_the_configs_are_checked_is_one_line(tmp_path):
    """SIGINT during the validation of a long sweep (before any job): exit 130, one line, nothing written."""
    proc = subprocess.Popen([sys.executable, "-m", "puma_bench", *SMOKE, "tracking=none", "pop_size=range(8,100000)",
                             "--yes", "output_root=out"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    line = proc.stdout.readline()   # said once the check has run for a second
    assert line.startswith("validating the configs ..."), line
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-2000:]
    assert err.strip().splitlines() == ["puma_bench: interrupted (Ctrl-C) before any job started: nothing was run"]
    assert list(tmp_path.iterdir()) == []


def test_7_memory_check_from_the_sizes():
    """The estimate is linear in the sizes, and a run is refused only when it needs more than is free."""
    from puma_bench.app.config import (
        MEMORY_BASE_B,
        MEMORY_PER_INDIVIDUAL_B,
        MEMORY_PER_MC_SAMPLE_B,
        ConfigError,
        check_memory,
        memory_free,
        memory_needed,
    )

    cfg = {"pop_size": 1000, "archive_mc_samples": 10_000}
    assert memory_needed(cfg) == MEMORY_BASE_B + 1000 * MEMORY_PER_INDIVIDUAL_B + 10_000 * MEMORY_PER_MC_SAMPLE_B
    check_memory(cfg, free=memory_needed(cfg))
    with pytest.raises(ConfigError, match=r"pop_size=1000 with archive_mc_samples=10000 needs about 0\.4 GiB"):
        check_memory(cfg, free=memory_needed(cfg) - 1)
    assert 0 < memory_free() < float("inf")


def test_4_an_interrupt_that_a_library_turns_into_its_own_error_is_still_an_interrupt():
    """OmegaConf interrupted half-way through building a node fails in its clean-up and raises its own error
    from the KeyboardInterrupt: the app must say "interrupted", not print that error as the user's."""
    from omegaconf.errors import ConfigKeyError

    from puma_bench.app.cli import _interrupted

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise ConfigKeyError("'NoneType' object has no attribute '_invalidate_flags_cache'")  # noqa: B904
    except ConfigKeyError as err:
        assert _interrupted(err)
    assert not _interrupted(ConfigKeyError("a real error")) and _interrupted(KeyboardInterrupt())


def test_1_a_sweep_call_record_that_is_not_ours_is_ignored_not_a_traceback(tmp_path):
    """<sweep>/.sweep_call.json overwritten with something else (a list): the sweep runs as if it had none."""
    sweep = tmp_path / "S"
    sweep.mkdir()
    (sweep / "multirun.yaml").write_text("")
    (sweep / ".sweep_call.json").write_text("[1, 2]")
    proc = app([*SMOKE, "tracking=none", "seed=0..1", f"hydra.sweep.dir={sweep}"], tmp_path)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert json.loads((sweep / ".sweep_call.json").read_text())["overrides"] == [
        "experiment=smoke", "seed=range(0,2)", "tracking=none"]


def test_1_a_sweep_folder_refuses_another_config_dir(tmp_path):
    """--config-dir DIR: an edit of DIR's experiment changes the jobs as an edit of conf/ does: a sweep with
    complete runs refuses the call after it (one line, every file kept), naming the --config-dir."""
    mine = tmp_path / "mine"
    (mine / "experiment").mkdir(parents=True)
    exp = mine / "experiment" / "mine.yaml"
    exp.write_text("# @package _global_\ndefaults:\n  - smoke\n  - _self_\nn_gen: 2\n")
    given = ["--config-dir", str(mine), "experiment=mine", "tracking=none", "seed=0,1", "hydra.sweep.dir=S"]
    # and the same folder as a plain hydra.searchpath entry (Hydra reads it as file://), default launcher
    plain = ["experiment=mine", "tracking=none", "seed=0,1", "hydra.sweep.dir=P", f"hydra.searchpath=[{mine}]"]
    for call, sweep, n_gen in ((given, "S", 2), (plain, "P", 3)):
        assert app(call, tmp_path).returncode == 0
        before = results_tree(tmp_path / sweep)
        exp.write_text(exp.read_text().replace(f"n_gen: {n_gen}", f"n_gen: {n_gen + 1}"))
        line = one_error_line(app(call, tmp_path))
        assert "holds 2 complete run(s) of another sweep (made with other files in its --config-dir)" in line, line
        assert results_tree(tmp_path / sweep) == before


def test_1_job_folders_numbered_only_and_a_changed_working_folder(tmp_path):
    """hydra.sweep.subdir=${hydra.job.num} (what the refusals suggest) gives a complete sweep with its report;
    hydra.job.chdir=true runs a single run and a sweep in their own folders (the lock and the sweep folder are
    judged from where the call started)."""
    proc = app([*SMOKE, "tracking=none", "seed=0,1", "hydra.sweep.subdir=${hydra.job.num}", "hydra.sweep.dir=S"],
               tmp_path)
    assert proc.returncode == 0 and (tmp_path / "S" / "report.md").is_file(), proc.stderr[-2000:]
    assert [read_summary(tmp_path / "S" / n)["seed"] for n in ("0", "1")] == [0, 1]
    one = app([*SMOKE, "tracking=none", "hydra.job.chdir=true", "hydra.run.dir=R"], tmp_path)
    assert one.returncode == 0 and read_summary(tmp_path / "R") is not None, one.stderr[-2000:]
    two = app([*SMOKE, "tracking=none", "seed=0,1", "hydra.job.chdir=true", "hydra.sweep.dir=T"], tmp_path)
    assert two.returncode == 0 and len(runs_below(tmp_path / "T")) == 2, two.stderr[-2000:]
