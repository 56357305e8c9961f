"""The Hydra app end to end, through the real command in a temporary directory."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from puma_bench.run.results import read_summary

SMOKE = ["experiment=smoke", "tracking=none"]


def run_app(args, tmp_path, check=True, timeout=300, **kw):
    cmd = [sys.executable, "-m", "puma_bench", f"output_root={tmp_path / 'out'}", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=tmp_path, **kw)
    if check:
        assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def runs_below(path: Path) -> list[Path]:
    return sorted(p.parent for p in path.rglob("summary.json"))


def assert_same_results(a: Path, b: Path):
    pa, pb = pd.read_parquet(a / "population.parquet"), pd.read_parquet(b / "population.parquet")
    pd.testing.assert_frame_equal(pa, pb)
    ha, hb = pd.read_parquet(a / "history.parquet"), pd.read_parquet(b / "history.parquet")
    cols = [c for c in ha.columns if c not in ("wall_time", "eval_time")]
    pd.testing.assert_frame_equal(ha[cols], hb[cols])
    pd.testing.assert_frame_equal(pd.read_parquet(a / "archive.parquet"), pd.read_parquet(b / "archive.parquet"))


def test_single_run_writes_every_file_and_prints_progress(tmp_path):
    proc = run_app([*SMOKE, "seed=3"], tmp_path)
    assert "warning" not in proc.stderr.lower(), proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert sum(line.startswith("gen ") for line in lines) == 4        # initial population + 3 generations
    assert lines[-1].startswith("done: final HV") and "results in" in lines[-1]
    (run,) = runs_below(tmp_path / "out")
    assert run.parent.name == "smoke"
    summary = read_summary(run)
    assert summary["seed"] == 3 and summary["pop_size"] == 8 and summary["n_gen"] == 3
    assert summary["n_evals"] == 8 * 4 and summary["scenario"] == "realistic" and summary["operators"] == "realvalued"
    assert 0 < summary["final_hv"] < 1 and summary["versions"]["pin"]
    hist = pd.read_parquet(run / "history.parquet")
    assert hist["generation"].tolist() == [0, 1, 2, 3]
    assert hist["n_evals"].tolist() == [8, 16, 24, 32]
    assert {"hv", "archive_hv", "n_diverged", "wall_time", "iae1_min", "iae6_median"} <= set(hist.columns)
    assert hist["archive_hv"].is_monotonic_increasing
    pop = pd.read_parquet(run / "population.parquet")
    assert list(pop.columns[:18]) == [f"kp{j}" for j in range(1, 7)] + [f"kd{j}" for j in range(1, 7)] + \
        [f"iae{j}" for j in range(1, 7)]
    assert len(pop) == 8 and pop["nondominated"].any()
    arc = pd.read_parquet(run / "archive.parquet")
    assert arc["found_at"].between(1, 32).all()
    assert (run / ".hydra" / "config.yaml").is_file()
    assert not list(run.glob("*.tmp")) and not list(run.glob(".*.tmp"))


def test_seed_range_multirun_as_typed_basic_and_joblib_give_identical_results(tmp_path):
    # as typed: the app's launcher (puma_bench.app.launcher), two jobs at once in forked workers
    typed = run_app([*SMOKE, "seed=0..1", "hydra.launcher.n_jobs=2", "hydra.sweep.dir=" + str(tmp_path / "typed")],
                    tmp_path)
    assert "Launching 2 jobs locally, 2 at a time" in typed.stdout + typed.stderr
    basic = run_app([*SMOKE, "seed=0..1", "hydra/launcher=basic", "hydra.sweep.dir=" + str(tmp_path / "basic")],
                    tmp_path)
    joblib = run_app([*SMOKE, "seed=0..1", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
                      "hydra.sweep.dir=" + str(tmp_path / "joblib")], tmp_path)
    for proc in (typed, basic, joblib):
        assert "warning" not in proc.stderr.lower(), proc.stderr[-2000:]
        # every line of a job says which job it is, whichever launcher interleaves them
        job_lines = [line for line in proc.stdout.splitlines() if "gen " in line or line.startswith(("[0]", "[1]"))]
        assert sum(line.startswith("[0] gen ") for line in job_lines) == 4, proc.stdout
        assert sum(line.startswith("[1] gen ") for line in job_lines) == 4, proc.stdout
        assert all(line.startswith(("[0] ", "[1] ")) for line in job_lines), proc.stdout
        assert "[1] done: final HV" in proc.stdout and f"results in {tmp_path}" not in proc.stdout  # paths relative
        # no line printed twice (a buffer a forked worker inherited would be): every non-empty line is
        # unique, job lines included (each carries its job id and generation)
        printed = [line for line in proc.stdout.splitlines() if line.strip() and line.strip() != "..."]
        assert len(printed) == len(set(printed)), proc.stdout
    a = runs_below(tmp_path / "typed")
    assert [read_summary(p)["seed"] for p in a] == [0, 1]
    for other in ("basic", "joblib"):
        b = runs_below(tmp_path / other)
        assert [p.name for p in a] == [p.name for p in b] and len(a) == 2
        for x, y in zip(a, b):
            assert_same_results(x, y)
    with pytest.raises(AssertionError):
        assert_same_results(a[0], a[1])          # different seeds differ


def test_the_app_launcher_forks_again_for_a_second_batch_after_its_warm_up(tmp_path):
    """Two batches of two jobs, tracking on: the second fork comes after the first batch's warm-up thread
    (the report's imports) has been joined, so it cannot inherit an import in progress; at the end the
    report's figure workers are forked before the merge's thread starts, and both finish."""
    proc = run_app(["experiment=smoke", "seed=0..3", "hydra.launcher.n_jobs=2", "hydra.sweeper.max_batch_size=2",
                    "hydra.sweep.dir=" + str(tmp_path / "s")], tmp_path, timeout=600)
    assert (tmp_path / "s" / "sweep.rrd").is_file() and "warning" not in proc.stderr.lower(), proc.stderr[-2000:]
    assert (proc.stdout + proc.stderr).count("Launching 2 jobs locally, 2 at a time") == 2, proc.stdout
    assert [read_summary(p)["seed"] for p in runs_below(tmp_path / "s")] == [0, 1, 2, 3]
    timing = [line for line in (tmp_path / "s" / "report.md").read_text().splitlines() if "Report time" in line]
    from puma_bench.core.cores import available_cores

    assert ("waiting for the figure workers" in timing[0]) == (available_cores() > 1), timing


def test_submitit_local_launcher_gives_the_same_results(tmp_path):
    basic = tmp_path / "basic"
    run_app([*SMOKE, "seed=0..1", f"hydra.sweep.dir={basic}"], tmp_path)
    proc = run_app([*SMOKE, "seed=0..1", "hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10",
                    f"hydra.sweep.dir={tmp_path / 'submitit'}"], tmp_path)
    assert "warning" not in proc.stderr.lower(), proc.stderr[-2000:]
    a, b = runs_below(basic), runs_below(tmp_path / "submitit")
    assert [p.name for p in a] == [p.name for p in b] and len(b) == 2
    for x, y in zip(a, b):
        assert_same_results(x, y)


def test_integer_ranges_combine_with_hydra_sweeps(tmp_path):
    proc = run_app([*SMOKE, "n_gen=1", "pop_size=8..9", "seed=range(0,4,2)", "hydra.sweep.dir=" + str(tmp_path / "s")],
                   tmp_path)
    got = sorted((read_summary(p)["pop_size"], read_summary(p)["seed"]) for p in runs_below(tmp_path / "s"))
    assert got == [(8, 0), (8, 2), (9, 0), (9, 2)], proc.stdout


def test_a_comma_list_sweeps_without_multirun_as_typed(tmp_path):
    """The issue's command, exactly as typed (output below the test's working directory)."""
    proc = subprocess.run([sys.executable, "-m", "puma_bench", "experiment=smoke", "pop_size=8,12", "n_gen=2,3"],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = sorted((read_summary(p)["pop_size"], read_summary(p)["n_gen"]) for p in runs_below(tmp_path / "experiments"))
    assert got == [(8, 2), (8, 3), (12, 2), (12, 3)]
    (sweep,) = {p.parent for p in runs_below(tmp_path / "experiments")}
    assert (sweep / "sweep.rrd").is_file() and (sweep / "report.md").is_file()
    # the console ends with the jobs' table and where the recording and the report are (relative paths)
    lines = proc.stdout.strip().splitlines()
    rel = sweep.relative_to(tmp_path)
    assert lines[-2].startswith(f"merged recording: {rel / 'sweep.rrd'} (") and lines[-1].startswith(
        f"report: {rel / 'report.md'} ("
    )
    head = next(i for i, line in enumerate(lines) if line.startswith("job  overrides"))
    assert lines[head].split() == ["job", "overrides", "final", "HV", "archive", "HV", "time", "(s)", "status"]
    table = lines[head + 1: head + 5]
    for num, line in enumerate(table):
        job = next(p for p in runs_below(sweep) if p.name.startswith(f"{num}_"))
        s = read_summary(job)
        cells = line.split()
        assert cells == [str(num), job.name.partition("_")[2], f"{s['final_hv']:.4f}", f"{s['final_archive_hv']:.4f}",
                         f"{s['wall_time']:.1f}", "complete"], line
    assert lines[head - 1] == f"sweep {rel}: 4 job(s), 4 complete"


def test_resume_of_a_finished_sweep_skips_every_step(tmp_path):
    sweep = tmp_path / "s"
    run_app(["experiment=smoke", "seed=0..1", f"hydra.sweep.dir={sweep}"], tmp_path)
    before = {p: p.stat().st_mtime_ns for p in sweep.rglob("*") if p.is_file() and ".hydra" not in p.parts}
    again = run_app(["experiment=smoke", "seed=0..1", f"hydra.sweep.dir={sweep}"], tmp_path)
    assert again.stdout.count("skipping") == 2 and "nothing to run" in again.stdout
    assert "validating" not in again.stdout and "Launching" not in again.stderr + again.stdout
    assert "sweep.rrd (up to date)" in again.stdout and "report.md (up to date)" in again.stdout
    assert again.stdout.count("complete (kept)") == 2
    after = {p: p.stat().st_mtime_ns for p in sweep.rglob("*") if p.is_file() and ".hydra" not in p.parts}
    changed = sorted(str(p.relative_to(sweep)) for p in after if before.get(p) != after[p])
    assert changed == [], changed     # not even Hydra's multirun.yaml: nothing was launched
    # a changed run (its summary rewritten) makes the report and the recording stale again
    first = runs_below(sweep)[0]
    (first / "summary.json").write_text((first / "summary.json").read_text())
    third = run_app(["experiment=smoke", "seed=0..1", f"hydra.sweep.dir={sweep}"], tmp_path)
    assert "up to date" not in third.stdout and "nothing to run" not in third.stdout
    assert third.stdout.count("skipping") == 2


def test_help_is_short_and_names_every_group_option(tmp_path):
    from puma_bench.core.paths import conf_dir, group_options

    proc = run_app(["--help"], tmp_path)
    lines = proc.stdout.splitlines()
    assert len(lines) < 80, len(lines)
    # conf/hydra holds the app's sweeper config: Hydra's own group, listed by --hydra-help
    for group in sorted(p.name for p in conf_dir().iterdir()
                        if p.is_dir() and not p.name.startswith("_") and p.name != "hydra"):
        (line,) = [line for line in lines if line.startswith(f"{group}: ")]
        assert set(group_options(group)) <= set(line.split(": ", 1)[1].split(", ")), (group, line)
    for key in ("seed", "pop_size", "n_gen", "evaluator", "num_threads", "output_root", "archive_mc_samples",
                "print_every", "experiment_name"):
        assert any(line.split()[:1] == [key] for line in lines), key
    assert "--cfg job" in proc.stdout and "pop_size=8,12 n_gen=2,3" in proc.stdout
    assert "kp1" not in proc.stdout and "dh:" not in proc.stdout      # the config itself stays behind --cfg job


def test_brackets_and_quotes_are_one_value_and_a_sweep_cannot_be_shown(tmp_path):
    proc = run_app([*SMOKE, "experiment_name='a,b'", "robot.torque_limits=[1,2,3,4,5,6]", "--cfg", "job"], tmp_path)
    assert "experiment_name: a,b" in proc.stdout and "- 1" in proc.stdout
    proc = run_app([*SMOKE, "pop_size=8,12", "--cfg", "job"], tmp_path, check=False)
    assert proc.returncode == 2 and "give a single value" in proc.stderr and len(proc.stderr.splitlines()) == 1


def test_cfg_job_and_help_still_work(tmp_path):
    proc = run_app(["experiment=paper", "--cfg", "job"], tmp_path)
    assert "pop_size: 2" in proc.stdout and "n_gen: 3" in proc.stdout and "name: paper" in proc.stdout
    proc = run_app(["--help"], tmp_path)
    assert "experiment: compare, paper, realvalued, sbx_pm, smoke, study, study_smoke, suite" in proc.stdout
    assert "robot: panda, puma560, ur10, ur5, z1" in proc.stdout
    assert not (tmp_path / "out").exists()


def test_paper_experiment_prints_elapsed_time(tmp_path):
    proc = run_app(["experiment=paper", "tracking=none"], tmp_path)
    assert "elapsed time" in proc.stdout and "0.3341 s" in proc.stdout
    (run,) = runs_below(tmp_path / "out")
    s = read_summary(run)
    assert s["scenario"] == "paper" and s["pop_size"] == 2 and s["n_evals"] == 2 * 4


@pytest.mark.parametrize("args, key", [
    (["pop_size=1"], "pop_size must be an integer >= 2"),
    (["n_gen=0"], "n_gen must be an integer >= 1"),
    (["scenario.gains.margin=0.5"], "scenario.gains.margin"),
    (["scenario.plant.payload=-1"], "scenario.plant.payload"),
    (["seed=5..2"], "seed=5..2"),
    (["seed=1.."], "malformed range"),
    (["backend=deap", "pop_size=10"], "multiple of 4"),
    (["backend=deap", "algorithm=moead"], "not available in backend=deap"),
    (["seed=0..3", "pop_size=1"], "pop_size"),
    (["backend=pymoo,deap", "pop_size=8,10"], "multiple of 4"),     # only the combination (deap, 10) is bad
    (["scenario.n_samples=abc"], "scenario.n_samples"),
    (["robot.torque_limits=[1,2]"], "robot.torque_limits"),
    (["seed=0..1", "--cfg", "job"], "give a single value"),
])
def test_bad_values_give_one_clear_line_and_write_nothing(tmp_path, args, key):
    proc = run_app([*SMOKE, *args], tmp_path, check=False)
    assert proc.returncode != 0
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and key in err[0] and err[0].startswith("puma_bench: error:"), proc.stderr
    assert not (tmp_path / "out").exists()


def test_unknown_group_option_gives_hydras_message(tmp_path):
    proc = run_app([*SMOKE, "scenario=marsrover"], tmp_path, check=False)
    assert proc.returncode == 2 and proc.stderr.startswith("puma_bench: error: ")
    assert "marsrover" in proc.stderr and "ideal" in proc.stderr      # Hydra lists the available options
    assert not (tmp_path / "out").exists()


def test_failed_run_leaves_error_file_and_others_intact(tmp_path):
    # a real run-time failure: job 1 cannot write its summary because a folder stands in its place
    sweep = tmp_path / "s"
    blocked = sweep / "1_experiment=smoke,seed=1,tracking=none" / "summary.json"
    blocked.mkdir(parents=True)
    (sweep / "multirun.yaml").write_text("")   # a sweep folder (a foreign non-empty one is refused up front)
    proc = run_app([*SMOKE, "seed=0..2", f"hydra.sweep.dir={sweep}"], tmp_path, check=False)
    assert proc.returncode != 0
    runs = sorted(p for p in sweep.iterdir() if p.is_dir())
    assert [p.name.split("_")[0] for p in runs] == ["0", "1", "2"]     # Hydra runs every job, then raises
    assert read_summary(runs[0])["seed"] == 0 and read_summary(runs[2])["seed"] == 2   # the others are intact
    assert "IsADirectoryError" in proc.stderr
    err = json.loads((runs[1] / "error.json").read_text())
    assert err["type"] == "IsADirectoryError" and "summary.json" in err["message"]
    assert "Traceback" in err["traceback"]
    assert read_summary(runs[1]) is None


def test_resume_recomputes_a_job_whose_config_changed(tmp_path):
    sweep = tmp_path / "s"
    run_app([*SMOKE, "seed=0..1", f"hydra.sweep.dir={sweep}"], tmp_path)
    again = run_app([*SMOKE, "seed=0..1", f"hydra.sweep.dir={sweep}"], tmp_path)
    assert again.stdout.count("skipping") == 2
    # a job whose summary was made with another config (an edited experiment file, say) keeps its
    # folder name but must not be skipped
    first = runs_below(sweep)[0]
    summary = json.loads((first / "summary.json").read_text())
    summary["config_digest"] = "0" * 64
    (first / "summary.json").write_text(json.dumps(summary))
    third = run_app([*SMOKE, "seed=0..1", f"hydra.sweep.dir={sweep}"], tmp_path)
    assert third.stdout.count("skipping") == 1 and third.stdout.count("recomputing") == 1
    assert read_summary(first)["config_digest"] != "0" * 64


def test_auto_reference_point_follows_every_setting_of_a_sweep(tmp_path):
    sweep = tmp_path / "s"
    proc = run_app(
        [*SMOKE, "n_gen=1", "robot.trajectories.all_joints.duration=1.0,1.5", "-m", f"hydra.sweep.dir={sweep}"],
        tmp_path, check=False,
    )
    # a report that cannot compare the swept key says so last, with exit 1 (puma_bench.app.callbacks)
    last = proc.stdout.strip().splitlines()[-1]
    assert proc.returncode == 0 or (proc.returncode == 1 and last.startswith(
        "no report: this sweep varied robot.trajectories.all_joints.duration, and the report refused")), last
    refs = {read_summary(p)["command"]: read_summary(p)["hv_reference"] for p in runs_below(sweep)}
    assert len(refs) == 2 and len({tuple(r) for r in refs.values()}) == 2, refs


def test_killed_sweep_resumes_to_the_same_results(tmp_path):
    # runs of two lengths: runs of one length in a lockstep group end together (and the two groups at about
    # the same time), so with one length the kill after the first summary could find all four written
    args = [*SMOKE, "seed=0..1", "n_gen=4,40", "pop_size=16"]
    reference = tmp_path / "reference"
    run_app([*args, f"hydra.sweep.dir={reference}"], tmp_path)
    sweep = tmp_path / "killed"
    cmd = [sys.executable, "-m", "puma_bench", f"output_root={tmp_path / 'out'}", *args, f"hydra.sweep.dir={sweep}"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(sweep.rglob("summary.json"))) < 1:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = len(list(sweep.rglob("summary.json")))
    assert 1 <= done_before < 4
    again = run_app([*args, f"hydra.sweep.dir={sweep}"], tmp_path)
    assert again.stdout.count("skipping") == done_before
    a, b = runs_below(reference), runs_below(sweep)
    assert [p.name for p in a] == [p.name for p in b] and len(b) == 4
    for x, y in zip(a, b):
        assert_same_results(x, y)
