"""``python -m puma_bench.runs``: the list of runs, from real Hydra runs (complete, failed, corrupt,
incomplete), its filters and its CSV."""

import csv
import json
import os
import subprocess
import sys

import pandas as pd
import pytest

from puma_bench.run.results import read_summary

SMOKE = ["experiment=smoke", "tracking=none"]


def app(tmp_path, *args, check=True):
    proc = subprocess.run([sys.executable, "-m", "puma_bench", *SMOKE, *args], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)
    if check:
        assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def runs(tmp_path, *args):
    return subprocess.run([sys.executable, "-m", "puma_bench.runs", *args], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """experiments/: a 3-job sweep whose job 1 fails (a folder stands where its summary.json goes), a
    complete single run made corrupt by truncating its archive, and a killed run (Hydra's config only)."""
    root = tmp_path_factory.mktemp("runs")
    sweep = root / "experiments" / "smoke" / "sweep"
    (sweep / "1_experiment=smoke,seed=1,tracking=none" / "summary.json").mkdir(parents=True)
    (sweep / "multirun.yaml").write_text("")   # a sweep folder (a foreign non-empty one is refused up front)
    proc = app(root, "seed=0..2", f"hydra.sweep.dir={sweep}", check=False)
    assert proc.returncode != 0
    single = root / "experiments" / "smoke" / "single"
    app(root, "seed=7", "pop_size=12", f"hydra.run.dir={single}")
    data = (single / "archive.parquet").read_bytes()
    (single / "archive.parquet").write_bytes(data[: len(data) // 2])     # the test's own file: a torn copy
    killed = root / "experiments" / "smoke" / "killed"
    (killed / ".hydra").mkdir(parents=True)
    (killed / ".hydra" / "config.yaml").write_bytes((single / ".hydra" / "config.yaml").read_bytes())
    return root, sweep, single, killed, proc


#: the columns of the first tests' tables, the folder in full (--width 0)
ALL = ["--columns", "experiment,robot,scenario,backend,algorithm,operators,pop_size,n_gen,seed,status,final_hv,"
       "archive_hv,wall_time,folder", "--width", "0"]


def parse(stdout):
    """{folder: {column: cell}} of a printed table (the lines from its header up to the counts)."""
    lines = [line for line in stdout.splitlines() if not line.startswith("runs below ")]
    header = lines[0].split()
    rows = [line.split() for line in lines[1:] if line and not line[0].isspace()]
    return {cells[-1]: dict(zip(header, cells)) for cells in rows if len(cells) == len(header)}


def test_every_run_is_listed_with_its_status(folders):
    root, sweep, single, killed, _ = folders
    proc = runs(root, "experiments/", *ALL)
    assert proc.returncode == 0, proc.stderr
    rows = parse(proc.stdout)
    job = {p.name.split("_")[0]: p for p in sweep.iterdir() if p.is_dir()}
    rel = {k: str(p.relative_to(root)) for k, p in job.items()}
    assert set(rows) == {rel["0"], rel["1"], rel["2"], "experiments/smoke/single", "experiments/smoke/killed"}
    assert rows[rel["0"]]["status"] == "complete" and rows[rel["2"]]["status"] == "complete"
    assert rows[rel["1"]]["status"] == "failed"
    assert rows["experiments/smoke/single"]["status"] == "corrupt"
    assert rows["experiments/smoke/killed"]["status"] == "incomplete"
    # the values are the summaries' (complete runs) or Hydra's config (the others)
    s0 = read_summary(job["0"])
    r0 = rows[rel["0"]]
    assert (r0["experiment"], r0["robot"], r0["scenario"], r0["backend"], r0["algorithm"], r0["operators"]) == \
        ("smoke", "puma560", "realistic", "pymoo", "nsga2", "realvalued")
    assert (r0["pop_size"], r0["n_gen"], r0["seed"]) == ("8", "3", "0")
    assert r0["final_hv"] == f"{s0['final_hv']:.4f}" and r0["archive_hv"] == f"{s0['final_archive_hv']:.4f}"
    assert rows[rel["1"]]["seed"] == "1" and rows[rel["1"]]["final_hv"] == "-"
    assert rows["experiments/smoke/single"]["seed"] == "7" and rows["experiments/smoke/single"]["pop_size"] == "12"
    assert "5 run(s): 2 complete, 1 failed, 1 incomplete, 1 corrupt" in proc.stdout
    assert "IsADirectoryError" in proc.stdout and "archive.parquet" in proc.stdout


def test_filters_and_csv(folders):
    root, sweep, *_ = folders
    proc = runs(root, "experiments", "status=complete,failed", "seed=1,2", "--csv", "out/runs.csv", *ALL)
    assert proc.returncode == 0, proc.stderr
    rows = parse(proc.stdout)
    assert sorted((r["seed"], r["status"]) for r in rows.values()) == [("1", "failed"), ("2", "complete")]
    with open(root / "out" / "runs.csv") as fh:
        table = list(csv.DictReader(fh))
    assert sorted((r["seed"], r["status"]) for r in table) == [("1", "failed"), ("2", "complete")]
    done = next(r for r in table if r["status"] == "complete")
    summary = read_summary(root / done["folder"])
    assert float(done["final_hv"]) == summary["final_hv"] and float(done["wall_time"]) == summary["wall_time"]
    failed = next(r for r in table if r["status"] == "failed")
    assert failed["final_hv"] == "" and "IsADirectoryError" in failed["reason"]


def test_a_bad_filter_or_folder_is_one_line_and_status_2(folders):
    root, *_ = folders
    for args, says in ((["colour=red"], "colour=red"), (["nowhere/"], "nowhere"), (["seed>x"], "seed>x"),
                       (["--sort", "colour"], "colour"), (["--columns", "seed,colour"], "colour")):
        proc = runs(root, *args)
        assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and says in proc.stderr, proc.stderr


def test_an_export_never_lands_on_a_run_file(folders):
    """--csv / --json onto a run's summary.json, a folder, a results file name or into a run folder: one line,
    status 2, nothing written or changed."""
    root, sweep, *_ = folders
    run = next(p.parent for p in sorted(root.rglob("summary.json")))
    before = {p: p.read_bytes() for p in [*run.rglob("*"), *sweep.glob("*")] if p.is_file()}
    (root / "link.csv").unlink(missing_ok=True)
    (root / "link.csv").symlink_to(run / "summary.json")   # an export through a link lands on its target
    for args, says in ((["--csv", str(run / "summary.json")], "summary.json is the name of a run's results file"),
                       (["--csv", str(run)], "is a folder"),
                       (["--json", "history.parquet"], "history.parquet is the name of a run's results file"),
                       (["--csv", str(run / "table.csv")], "is inside the run folder"),
                       (["--csv", str(run / ".hydra" / "config.yaml")], f"is inside the run folder {run}"),
                       (["--json", str(sweep / ".sweep_call.json")], f"is inside the sweep folder {sweep}, whose files "
                                                                     "are the suite's"),
                       (["--csv", "link.csv"], "summary.json is the name of a run's results file")):   # a link to one
        proc = runs(root, *args)
        assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [
            f"puma_bench.runs: error: {proc.stderr.strip().split('error: ', 1)[1]}"] and says in proc.stderr, \
            proc.stderr
        assert proc.stdout == ""
    assert {p: p.read_bytes() for p in [*run.rglob("*"), *sweep.glob("*")] if p.is_file()} == before
    # a hard link to a run's file (no link to see): the export replaces the name, the run's file is untouched
    hard = root / "hard.csv"
    hard.unlink(missing_ok=True)
    os.link(run / "summary.json", hard)
    assert runs(root, "--csv", "hard.csv").returncode == 0
    assert {p: p.read_bytes() for p in [*run.rglob("*"), *sweep.glob("*")] if p.is_file()} == before
    assert "status" in next(csv.reader(hard.read_text().splitlines()))   # the export, under the link's name


def test_the_failed_sweep_ends_with_its_job_table(folders):
    *_, proc = folders
    tail = proc.stdout.strip().splitlines()
    assert tail[-1].startswith("no merged recording or report")
    table = [line for line in tail if line.lstrip()[:1].isdigit()]
    assert [line.split()[0] for line in table] == ["0", "1", "2"]
    assert "failed: IsADirectoryError" in table[1] and table[0].rstrip().endswith("complete")


def test_a_verified_folder_is_verified_again_only_when_a_file_changes(tmp_path, monkeypatch):
    """results._status remembers a complete verification by the folder's file identities (name,
    inode, size, time), once its files are settled; any change is verified in full again."""
    import os

    import numpy as np

    from puma_bench.report.synthetic import write_run
    from puma_bench.run import results

    run = write_run(tmp_path / "r", archive_F=np.array([[1.0, 2.0], [2.0, 1.0]]))
    calls = []
    verify = results._verify
    monkeypatch.setattr(results, "_verify", lambda d: calls.append(d) or verify(d))
    assert results.run_status(run) == ("complete", "")
    assert results.run_status(run) == ("complete", "") and len(calls) == 2   # just written: not settled, not kept
    old = os.stat(run / "summary.json").st_mtime_ns - 10 * results.SETTLED_NS
    for f in run.iterdir():
        if f.is_file():
            os.utime(f, ns=(old, old))
    calls.clear()
    s1 = results.read_summary(run)
    s1["status"] = "changed by the caller"
    assert results.read_summary(run)["status"] == "complete" and len(calls) == 1   # the second from memory, a copy
    data = (run / "archive.parquet").read_bytes()
    (run / "archive.parquet").write_bytes(data[:100] + bytes([data[100] ^ 0xFF]) + data[101:])   # same size, in place
    status, reason = results.run_status(run)
    assert status == "corrupt" and "archive.parquet" in reason and len(calls) == 2


def test_the_default_table_shows_what_varies_and_fits_100_columns(folders):
    root, *_ = folders
    proc = runs(root, "experiments")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "runs below experiments/smoke/"
    assert lines[1].split() == ["seed", "pop_size", "status", "final_hv", "archive_hv", "wall_time", "folder"]
    assert "same in every run: experiment=smoke robot=puma560 scenario=realistic backend=pymoo" in proc.stdout
    table = lines[: lines.index(next(line for line in lines if line.startswith("same in every run")))]
    assert len(table) == 7 and max(len(line) for line in table) <= 100   # header, 5 runs
    assert {line.split()[-1] for line in table[2:]} >= {"single", "killed"}   # below the common parent


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """A real Hydra multirun over a key that is not one of the report's factors, 2 x 2 jobs."""
    root = tmp_path_factory.mktemp("swept")
    sweep = root / "experiments" / "smoke" / "range"
    proc = app(root, "operators.mutation.range=0.05,0.2", "seed=0..1", f"hydra.sweep.dir={sweep}", check=False)
    return root, sweep, proc


def test_a_swept_key_is_a_column_with_comparison_filters_and_sort(swept):
    """issue 29 item 3's check: the sweep's key is a column; ``final_hv>0.1 --sort final_hv`` ascending (the
    issue's 0.5 was on the former HV scale; on the textbook PD's box a smoke run's final HV is 0.03-0.18)."""
    root, sweep, _ = swept
    proc = runs(root, str(sweep.relative_to(root)), "final_hv>0.1", "--sort", "final_hv")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "runs below experiments/smoke/range/" and max(map(len, lines[:5])) <= 100
    assert lines[1].split()[:2] == ["operators.mutation.range", "seed"]
    summaries = {p.name: read_summary(p) for p in sweep.iterdir() if (p / "summary.json").is_file()}
    want = sorted((s["final_hv"], float(name.split("range=")[1].split(",")[0]), s["seed"])
                  for name, s in summaries.items() if s["final_hv"] > 0.1)
    got = [(float(c[3]), float(c[0]), int(c[1])) for c in (line.split() for line in lines[2:2 + len(want)])]
    assert [(round(h, 4), r, s) for h, r, s in want] == got and len(want) >= 2
    # descending, and comparisons on the swept key and the seed
    desc = runs(root, str(sweep), "--sort", "final_hv", "--desc", "--json", "-")
    hvs = [r["final_hv"] for r in json.loads(desc.stdout)]
    assert hvs == sorted(hvs, reverse=True)
    for flt, keep in (("operators.mutation.range>=0.1", {0.2}), ("operators.mutation.range<0.1", {0.05}),
                      ("operators.mutation.range!=0.2", {0.05}), ("operators.mutation.range=0.05,0.2", {0.05, 0.2})):
        out = json.loads(runs(root, str(sweep), flt, "seed<=0", "--json", "-").stdout)
        assert {r["operators.mutation.range"] for r in out} == keep and {r["seed"] for r in out} == {0}, flt
    best = max(s["final_hv"] for s in summaries.values())
    top = json.loads(runs(root, str(sweep), f"final_hv>={best}", "--json", "-").stdout)
    assert [r["final_hv"] for r in top] == [best]


def test_csv_json_and_load_hold_every_column(swept):
    root, sweep, _ = swept
    proc = runs(root, str(sweep), "--csv", "out/t.csv", "--json", "out/t.json")
    assert proc.returncode == 0, proc.stderr
    assert "csv: out/t.csv" in proc.stdout and "json: out/t.json" in proc.stdout
    with open(root / "out" / "t.csv") as fh:
        table = list(csv.DictReader(fh))
    records = json.loads((root / "out" / "t.json").read_text())
    from puma_bench.runs import load

    df = load(sweep)
    columns = ["experiment", "robot", "scenario", "backend", "algorithm", "operators", "pop_size", "n_gen", "seed",
               "status", "final_hv", "archive_hv", "wall_time", "folder", "operators.mutation.range", "reason"]
    assert list(table[0]) == columns and list(records[0]) == columns and list(df.columns) == columns
    assert len(df) == len(table) == len(records) == 4
    for r, (_, d) in zip(records, df.iterrows()):
        summary = read_summary(sweep / r["folder"].split("/")[-1])
        assert r["final_hv"] == d["final_hv"] == summary["final_hv"] and r["seed"] == d["seed"] == summary["seed"]
        assert r["operators.mutation.range"] == d["operators.mutation.range"]
    assert sorted(df["operators.mutation.range"]) == [0.05, 0.05, 0.2, 0.2]
    picked = load(sweep, "operators.mutation.range=0.2", sort="final_hv", desc=True)
    assert list(picked["final_hv"]) == sorted(df.loc[df["operators.mutation.range"] == 0.2, "final_hv"], reverse=True)
    with pytest.raises(ValueError, match="unknown key 'colour'"):
        load(sweep, "colour=red")


def test_a_sweep_over_a_key_the_report_does_not_compare_says_what_happened(swept):
    """issue 29 item 2: no Python warning, no "a job did not finish"; the app asks the report to compare the
    swept key, and the report compares its levels (any config key is a factor of a report)."""
    root, sweep, proc = swept
    out = proc.stdout + proc.stderr
    assert "Warning" not in out and "did not finish" not in out
    assert "4 job(s), 4 complete" in proc.stdout
    last = proc.stdout.strip().splitlines()[-1]
    assert proc.returncode == 0, out[-2000:]
    assert last.startswith(f"report: {sweep.relative_to(root)}/report.md") and (sweep / "report.md").is_file()
    assert "## The answer: how do the operators.mutation.range levels compare?" in (sweep / "report.md").read_text()
    tests = pd.read_csv(sweep / "report_tests.csv", index_col="row")
    assert set(zip(tests.level_a.astype(str), tests.level_b.astype(str))) == {("0.05", "0.2")}
    assert len(tests) == 4 and set(tests.family) == {"operators.mutation.range"}


def test_the_usage_pages_load_example_runs(swept, tmp_path):
    """docs/usage.md's ``load`` example, on a copy of the sweep where the example looks for it."""
    import re
    import shutil
    from pathlib import Path

    _, sweep, _ = swept
    text = (Path(__file__).resolve().parents[2] / "docs" / "usage.md").read_text()
    example = re.search(r"```python\n(.*?)```", text.split("## Listing runs", 1)[1], flags=re.S)[1]
    shutil.copytree(sweep, tmp_path / "experiments" / "realvalued")
    proc = subprocess.run([sys.executable, "-c", example], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].split() == ["count", "mean", "max"] and lines[1].strip() == "operators.mutation.range"
    # the runs above the example's threshold, counted per range from their summaries
    kept: dict = {}
    for p in sweep.iterdir():
        if (p / "summary.json").is_file() and read_summary(p)["final_hv"] > 0.1:
            r = float(p.name.split("range=")[1].split(",")[0])
            kept[r] = kept.get(r, 0) + 1
    assert kept and [line.split()[:2] for line in lines[2:]] == [[f"{r:.2f}", str(n)] for r, n in sorted(kept.items())]


def test_keys_that_vary_with_their_group_are_left_to_the_files():
    """operators=realvalued,sbx_pm changes every operators.* key: the table shows the choice (and a key a
    call set), the files every key."""
    from puma_bench.app.runs import COLUMNS, columns_of, default_columns, varying_columns

    def row(operators, config, set_keys):
        return {**dict.fromkeys(COLUMNS), "operators": operators, "seed": 0, "config": config, "set": set_keys}

    rows = [row("realvalued", {"operators.name": "realvalued", "operators.crossover.d": 0.25, "tracking.name": "none",
                               "tracking.file": None, "pop_size": 8}, ["operators", "tracking"]),
            row("sbx_pm", {"operators.name": "sbx_pm", "operators.crossover.eta": 15, "tracking.name": "rerun",
                           "tracking.file": "run.rrd", "pop_size": 8}, ["operators", "operators.crossover.eta"])]
    varying = varying_columns(rows)
    assert varying == ["operators", "operators.crossover.eta", "operators.crossover.d", "tracking.file",
                       "tracking.name"]
    assert default_columns(rows, varying) == ["operators", "operators.crossover.eta", "tracking.name", "seed", "status",
                                              "final_hv", "archive_hv", "wall_time", "folder"]
    assert columns_of(rows, varying)[len(COLUMNS):] == ["operators.crossover.eta", "operators.crossover.d",
                                                        "tracking.file", "tracking.name", "reason"]
