"""The problem for any optimiser: docs/usage.md's "Bring your own optimiser" example runs and its runs
appear in a report; the three faces of the problem agree with puma_bench.evaluate."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import puma_bench
from puma_bench.run.results import read_summary

ROOT = Path(__file__).resolve().parents[2]


def readme_example() -> str:
    text = (ROOT / "docs" / "usage.md").read_text()
    section = text.split("## Bring your own optimiser", 1)[1]
    return re.search(r"```python\n(.*?)```", section, flags=re.S)[1]


def test_readme_example_runs_and_its_runs_appear_in_a_report(tmp_path):
    (tmp_path / "example.py").write_text(readme_example())
    proc = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    runs = sorted((tmp_path / "experiments" / "mine").iterdir())
    assert [r.name for r in runs] == ["0", "1", "2", "3", "4"]
    for seed, r in enumerate(runs):
        s = read_summary(r)                       # complete by the app's own test of completeness
        assert s is not None
        assert (s["algorithm"], s["seed"], s["backend"], s["pop_size"], s["n_gen"], s["n_evals"]) == (
            "my-es", seed, "own", 20, 10, 20 * 11)
        assert s["robot"] == "puma560" and s["scenario"] == "realistic"
        assert np.isfinite(s["final_hv"]) and 0 < s["final_hv"] <= s["final_archive_hv"] + 4 * s["final_archive_hv_se"]
    proc = subprocess.run([sys.executable, "-m", "puma_bench.report", "experiments/mine", "--out", "report.md"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    # the report and its appendices (each problem's detail names the groups)
    report = "\n".join(p.read_text() for p in sorted(tmp_path.glob("report*.md")))
    assert "my-es" in report
    assert "skipped" not in report.lower() or "0 skipped" in report.lower()
    csv = (tmp_path / "report.csv").read_text() if (tmp_path / "report.csv").exists() else report
    assert "my-es" in csv


def test_the_same_seed_writes_the_same_tables(tmp_path):
    import pandas as pd

    problem = puma_bench.tuning_problem(scenario="ideal", evaluator="pinocchio")
    for name in ("a", "b"):
        rng = np.random.default_rng(7)
        run = problem.recorder(tmp_path / name, algorithm="random", seed=7)
        for _ in range(3):
            X = rng.uniform(problem.xl, problem.xu, (6, problem.n_var))
            run.generation(X, *run.evaluate(X))
        run.finish()
    for table in ("history.parquet", "population.parquet", "archive.parquet"):
        a, b = pd.read_parquet(tmp_path / "a" / table), pd.read_parquet(tmp_path / "b" / table)
        times = [c for c in ("wall_time", "eval_time") if c in a]
        pd.testing.assert_frame_equal(a.drop(columns=times), b.drop(columns=times))
    archive = pd.read_parquet(tmp_path / "a" / "archive.parquet")
    assert len(archive) >= 1 and archive["found_at"].between(1, 18).all()   # evaluation counts 1..18


def test_three_faces_of_the_problem_agree():
    problem = puma_bench.tuning_problem(robot="puma560", scenario="ideal", evaluator="pinocchio")
    assert problem.variable_names[:2] == ["kp1", "kp2"] and problem.objective_names[-1] == "iae6"
    assert (problem.n_var, problem.n_obj) == (12, 6)
    X = np.random.default_rng(0).uniform(problem.xl, problem.xu, (4, 12))
    expected = puma_bench.evaluate(X, "ideal", evaluator="pinocchio")
    np.testing.assert_array_equal(problem(X), expected)
    out = problem.pymoo().evaluate(X, return_as_dictionary=True)
    np.testing.assert_array_equal(out["F"], expected)

    optuna = pytest.importorskip("optuna")
    # a trial whose suggestions are the first gain vector: the objective's values are its IAE
    trial = optuna.trial.FixedTrial(dict(zip(problem.variable_names, X[0])))
    assert problem.optuna_objective()(trial) == tuple(expected[0])


def test_recorder_refuses_a_generation_without_evaluations(tmp_path):
    problem = puma_bench.tuning_problem(scenario="ideal", evaluator="pinocchio")
    run = problem.recorder(tmp_path / "r", algorithm="x", seed=0)
    with pytest.raises(ValueError, match="nothing was evaluated through the recorder"):
        run.generation(np.full((1, 12), 50.0), np.zeros((1, 6)), np.zeros(1, bool))
    with pytest.raises(ValueError, match="no generation was reported"):
        run.finish()
    assert not (tmp_path / "r" / "summary.json").exists()


def test_summary_is_json_without_nan(tmp_path):
    problem = puma_bench.tuning_problem(scenario="ideal", evaluator="pinocchio")
    run = problem.recorder(tmp_path / "r", algorithm="x", seed=0)
    X = np.full((2, 12), 50.0)
    run.generation(X, *run.evaluate(X))
    summary = run.finish()
    written = json.loads((tmp_path / "r" / "summary.json").read_text())
    files = written.pop("files")   # the writer adds each table's size and SHA-256 (puma_bench.run.results)
    assert set(files) >= {"population.parquet", "archive.parquet"}
    assert written == json.loads(json.dumps(summary))


def test_recorder_never_clears_a_users_folder_and_is_one_writer_at_a_time(tmp_path):
    """A user's summary.json / error.json or any other file: refused in one line, untouched; a second
    recorder on a folder in use: refused, naming the holder; a complete recorded run: refused, kept."""
    from puma_bench.run.folder_lock import FolderError

    problem = puma_bench.tuning_problem(scenario="ideal", evaluator="pinocchio")
    user = tmp_path / "mine"
    user.mkdir()
    (user / "summary.json").write_text('{"mine": 1}')
    (user / "error.json").write_text('{"x": 2}')
    with pytest.raises(FolderError, match="is not empty and not a recorded run .holds summary.json, error.json"):
        problem.recorder(user, algorithm="x", seed=0)
    assert (user / "summary.json").read_text() == '{"mine": 1}' and (user / "error.json").read_text() == '{"x": 2}'
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "thesis.md").write_text("mine")
    with pytest.raises(FolderError, match="holds thesis.md"):
        problem.recorder(tmp_path / "notes", algorithm="x", seed=0)
    a = problem.recorder(tmp_path / "r", algorithm="a", seed=0)
    with pytest.raises(FolderError, match=r"is in use by another recorder \(pid \d+ on "):
        problem.recorder(tmp_path / "r", algorithm="b", seed=1)
    X = np.full((2, 12), 50.0)
    a.generation(X, *a.evaluate(X))
    a.finish()
    kept = (tmp_path / "r" / "summary.json").read_bytes()
    with pytest.raises(FolderError, match="holds a complete recorded run; give the recorder a new folder"):
        problem.recorder(tmp_path / "r", algorithm="b", seed=1)   # a complete run is never overwritten
    assert (tmp_path / "r" / "summary.json").read_bytes() == kept and read_summary(tmp_path / "r")["seed"] == 0
    # a recorder that let its folder go cannot write it any more (another may have since)
    c = problem.recorder(tmp_path / "c", algorithm="c", seed=2)
    c.generation(X, *c.evaluate(X))
    c.close()
    with pytest.raises(ValueError, match="the recorder was closed and no longer holds"):
        c.finish()
    assert not (tmp_path / "c" / "summary.json").exists()
