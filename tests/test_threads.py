"""num_threads: auto (puma_bench.threads) and the same bits whatever the thread count and launcher."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from puma_bench import kernel
from puma_bench.results import read_table
from puma_bench.scenario import load_scenario
from puma_bench.threads import available_cores, resolve_num_threads

BASIC = {"_target_": "hydra._internal.core_plugins.basic_launcher.BasicLauncher"}
JOBLIB = {"_target_": "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher", "n_jobs": -1}
SLURM = {"_target_": "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher", "cpus_per_task": 3}


@pytest.mark.parametrize("launcher, cores, expected", [
    (None, 4, 4), (BASIC, 4, 4), (BASIC, 1, 1),                 # one job at a time: every core
    (JOBLIB, 4, 1), ({**JOBLIB, "n_jobs": 2}, 4, 2),            # n_jobs at once share the cores
    ({**JOBLIB, "n_jobs": -2}, 4, 1), ({**JOBLIB, "n_jobs": -3}, 4, 2), ({**JOBLIB, "n_jobs": 8}, 4, 1),
    (SLURM, 64, 3), ({"_target_": "some.other.Launcher"}, 8, 1),
])
def test_auto_threads_follow_the_launcher(launcher, cores, expected):
    assert resolve_num_threads("auto", launcher, cores=cores) == expected


def test_explicit_threads_are_kept_and_cores_are_the_affinity():
    assert resolve_num_threads(3, JOBLIB, cores=2) == 3
    assert resolve_num_threads("auto", None) == available_cores() >= 1


def test_kernel_bits_do_not_depend_on_the_thread_count():
    sc = load_scenario("realistic")
    X = np.random.default_rng(7).uniform(sc.gain_lower, sc.gain_upper, (37, sc.n_var))  # 5 blocks, a partial one
    one = kernel.closed_loop(sc, X, num_threads=1)
    for k in (2, 3):
        other = kernel.closed_loop(sc, X, num_threads=k)
        np.testing.assert_array_equal(other.iae, one.iae)
        np.testing.assert_array_equal(other.diverged, one.diverged)


TABLES = ("history.parquet", "population.parquet", "archive.parquet")
TIMES = ("wall_time", "eval_time")   # seconds measured on the clock: the only columns allowed to differ


def _sweep(tmp_path: Path, name: str, *extra: str) -> list[Path]:
    # pop 24 = 3 kernel blocks of 8, so that the default (all cores) really runs the threaded kernel
    cmd = [sys.executable, "-m", "puma_bench", "experiment=smoke", "pop_size=24", "seed=0..1", "tracking=none",
           f"output_root={tmp_path / 'out'}", f"hydra.sweep.dir={tmp_path / name}", *extra]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, cwd=tmp_path)   # generous: the machine may be shared
    assert proc.returncode == 0, proc.stderr[-3000:]
    return sorted(p.parent for p in (tmp_path / name).rglob("summary.json"))


def test_sweep_tables_identical_across_threads_and_launchers(tmp_path):
    runs = {"auto": _sweep(tmp_path, "auto"),
            "one": _sweep(tmp_path, "one", "num_threads=1"),
            "joblib": _sweep(tmp_path, "joblib", "hydra/launcher=joblib")}
    names = [p.name for p in runs["auto"]]
    assert len(names) == 2
    for variant in ("one", "joblib"):
        # the folder names differ by the num_threads override only
        assert len(runs[variant]) == 2
        for a, b in zip(runs["auto"], runs[variant]):
            for table in TABLES:
                x, y = read_table(a, table, 6), read_table(b, table, 6)
                cols = [c for c in x.columns if c not in TIMES]
                assert list(x.columns) == list(y.columns)
                assert x[cols].equals(y[cols]), f"{table} of {a.name} differs under {variant}"
    # and the comparison can fail: two seeds give different tables
    assert not read_table(runs["auto"][0], "population.parquet", 6).equals(read_table(runs["auto"][1], "population.parquet", 6))
