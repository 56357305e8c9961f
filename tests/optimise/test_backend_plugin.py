"""docs/backend.md's example back end, installed as a real distribution, runs through the app."""

import json
import os
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = "randomsearch"


def example_files() -> dict[str, str]:
    """The code blocks of docs/backend.md whose first line is ``# file: <path>``."""
    text = (ROOT / "docs" / "backend.md").read_text()
    files = {}
    for block in re.findall(r"```[a-z]*\n(.*?)```", text, flags=re.S):
        m = re.match(r"# file: (\S+)\n", block)
        if m:
            files[m[1]] = block
    return files


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """The example's source tree, written from the page."""
    src = tmp_path_factory.mktemp("example_src")
    for rel, body in example_files().items():
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_text(body)
    return src


@pytest.fixture(scope="module")
def site(tmp_path_factory, source):
    """The example, built and pip-installed (wheel, dist-info, entry points) into a target folder."""
    pytest.importorskip("setuptools")
    src = source
    target = tmp_path_factory.mktemp("example_site")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(src)], check=True, capture_output=True, timeout=300)
    return target


def app(site: Path, tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    tmp_path.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-m", "puma_bench", *args, f"output_root={tmp_path}", "print_every=0"],
                          capture_output=True, text=True, cwd=tmp_path, env=env, timeout=600)


def test_the_page_has_the_whole_example():
    assert set(example_files()) == {"pyproject.toml", "pb_randomsearch/__init__.py",
                                    "pb_randomsearch/conf/__init__.py",
                                    "pb_randomsearch/conf/backend/randomsearch.yaml", "tests/test_contract.py"}


def test_installed_with_real_metadata(site):
    (dist,) = [d for d in metadata.distributions(path=[str(site)]) if d.metadata["Name"] == "pb-randomsearch"]
    eps = {(ep.group, ep.name): ep.value for ep in dist.entry_points}
    assert eps == {("puma_bench.backends", EXAMPLE): "pb_randomsearch:RandomSearch",
                   ("puma_bench.conf", EXAMPLE): "pb_randomsearch.conf"}
    assert (site / "pb_randomsearch" / "conf" / "backend" / f"{EXAMPLE}.yaml").is_file()


def test_example_runs_through_the_app_and_is_reproducible(site, tmp_path):
    runs = []
    for i in range(2):
        proc = app(site, tmp_path / f"r{i}", f"backend={EXAMPLE}", "experiment=smoke", "tracking=none")
        assert proc.returncode == 0, proc.stderr
        (summary_path,) = (tmp_path / f"r{i}").rglob("summary.json")
        runs.append(summary_path.parent)
    summary = json.loads((runs[0] / "summary.json").read_text())
    assert summary["backend"] == EXAMPLE and summary["status"] == "complete"
    assert summary["n_evals"] == 8 * 4    # smoke: pop 8, initial + 3 generations
    import pandas as pd

    for table in ("history.parquet", "population.parquet", "archive.parquet"):
        a, b = pd.read_parquet(runs[0] / table), pd.read_parquet(runs[1] / table)
        drop = [c for c in ("wall_time", "eval_time") if c in a]
        pd.testing.assert_frame_equal(a.drop(columns=drop), b.drop(columns=drop))
    assert list(pd.read_parquet(runs[0] / "history.parquet")["generation"]) == [0, 1, 2, 3]


def test_example_passes_the_backend_contract(site, source):
    """The page's contract test, run by pytest in the example's tree as its author would."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"],
                          capture_output=True, text=True, cwd=source, env=env, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert re.search(r"\d+ passed", proc.stdout) and "skipped" not in proc.stdout, proc.stdout[-500:]


def test_refusal_and_unknown_names_are_one_line(site, tmp_path):
    proc = app(site, tmp_path, f"backend={EXAMPLE}", "backend.population=all", "experiment=smoke")
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("puma_bench: error: backend.population must be one of elite, batch, "
                                   "got 'all'")
    assert not any(tmp_path.iterdir())   # refused before anything was written
    proc = app(site, tmp_path, "backend=nope", "experiment=smoke")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "allowed: deap, optuna, pymoo, random, randomsearch" in proc.stderr


def test_no_file_of_puma_bench_names_the_example():
    named = [p for p in (ROOT / "puma_bench").rglob("*") if p.is_file() and p.suffix in (".py", ".yaml", ".toml")
             and EXAMPLE in p.read_text(errors="replace")]
    named += [p for p in (ROOT / "conf").rglob("*.yaml") if EXAMPLE in p.read_text()]
    assert named == []
