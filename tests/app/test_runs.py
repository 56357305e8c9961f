"""``python -m puma_bench.runs``: the list of runs, from real Hydra runs (complete, failed, corrupt,
incomplete), its filters and its CSV."""

import csv
import subprocess
import sys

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


def parse(stdout):
    lines = stdout.splitlines()
    header = lines[0].split()
    assert header[:3] == ["experiment", "robot", "scenario"] and header[-1] == "folder"
    rows = [line.split() for line in lines[1:] if line and not line[0].isspace()]
    return {cells[-1]: dict(zip(header, cells)) for cells in rows if len(cells) == len(header)}


def test_every_run_is_listed_with_its_status(folders):
    root, sweep, single, killed, _ = folders
    proc = runs(root, "experiments/")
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
    proc = runs(root, "experiments", "status=complete,failed", "seed=1,2", "--csv", "out/runs.csv")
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
    for args, says in ((["colour=red"], "colour=red"), (["nowhere/"], "nowhere")):
        proc = runs(root, *args)
        assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and says in proc.stderr, proc.stderr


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
    old = os.stat(run / "summary.json").st_mtime_ns - 10 * results._SETTLED_NS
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
