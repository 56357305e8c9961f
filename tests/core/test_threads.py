"""num_threads: auto (puma_bench.core.threads) and the same bits whatever the thread count and launcher."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from puma_bench.core.threads import available_cores, resolve_num_threads
from puma_bench.dynamics import kernel
from puma_bench.model.scenario import load_scenario
from puma_bench.run.results import read_table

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


APP = {"_target_": "hydra_plugins.puma_bench_study.PoolLauncher", "n_jobs": "auto"}


@pytest.mark.parametrize("at_once, cores, expected", [(None, 4, 4), ("1", 4, 4), ("2", 4, 2), ("2", 2, 1), ("3", 2, 1)])
def test_auto_threads_under_the_app_launcher_share_the_cores(monkeypatch, at_once, cores, expected):
    from puma_bench.core.threads import JOBS_AT_ONCE

    if at_once is None:
        monkeypatch.delenv(JOBS_AT_ONCE, raising=False)
    else:
        monkeypatch.setenv(JOBS_AT_ONCE, at_once)
    assert resolve_num_threads("auto", APP, cores=cores) == expected


@pytest.mark.parametrize("n_jobs, batch, cores, expected", [
    ("auto", 10, 2, 2), ("auto", 1, 2, 1), ("auto", 3, 8, 3), (1, 10, 8, 1), (4, 10, 2, 4), (4, 2, 8, 2)])
def test_the_app_launcher_runs_n_jobs_at_once_at_most_one_per_job(n_jobs, batch, cores, expected):
    from puma_bench.app.launcher import jobs_at_once

    assert jobs_at_once(n_jobs, batch, cores=cores) == expected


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
    # pop 24 = 3 kernel blocks of 8, so that the basic launcher (all cores) really runs the threaded kernel
    cmd = [sys.executable, "-m", "puma_bench", "experiment=smoke", "pop_size=24", "seed=0..1", "tracking=none",
           f"output_root={tmp_path / 'out'}", f"hydra.sweep.dir={tmp_path / name}", *extra]
    proc = subprocess.run(
        cmd, capture_output=True, text=True, timeout=1800, cwd=tmp_path
    )  # generous: the machine may be shared
    assert proc.returncode == 0, proc.stderr[-3000:]
    return sorted(p.parent for p in (tmp_path / name).rglob("summary.json"))


def test_sweep_tables_identical_across_threads_and_launchers(tmp_path):
    # auto: the app's launcher, jobs side by side; basic: one after another, each on every core (the
    # threaded kernel); one: basic with one thread; joblib: Hydra's process pool
    runs = {"auto": _sweep(tmp_path, "auto"),
            "basic": _sweep(tmp_path, "basic", "hydra/launcher=basic"),
            "one": _sweep(tmp_path, "one", "hydra/launcher=basic", "num_threads=1"),
            "joblib": _sweep(tmp_path, "joblib", "hydra/launcher=joblib")}
    names = [p.name for p in runs["auto"]]
    assert len(names) == 2
    for variant in ("basic", "one", "joblib"):
        # the folder names differ by the num_threads override only
        assert len(runs[variant]) == 2
        for a, b in zip(runs["auto"], runs[variant]):
            for table in TABLES:
                x, y = read_table(a, table, 6), read_table(b, table, 6)
                cols = [c for c in x.columns if c not in TIMES]
                assert list(x.columns) == list(y.columns)
                assert x[cols].equals(y[cols]), f"{table} of {a.name} differs under {variant}"
    # and the comparison can fail: two seeds give different tables
    assert not read_table(runs["auto"][0], "population.parquet", 6).equals(
        read_table(runs["auto"][1], "population.parquet", 6)
    )


def test_the_app_launcher_sees_when_numbas_threading_layer_runs():
    # the launcher forks only while numba's threads are not running in the process (puma_bench.app.launcher);
    # in a fresh interpreter: not after importing the kernel and running it serially, but after a threaded call
    code = (
        "import numpy as np\n"
        "from puma_bench.dynamics import kernel\n"
        "from puma_bench.core.lifecycle import fork_is_safe\n"
        "from puma_bench.model.scenario import load_scenario\n"
        "sc = load_scenario('realistic')\n"
        "X = np.random.default_rng(0).uniform(sc.gain_lower, sc.gain_upper, (16, sc.n_var))\n"
        "kernel.closed_loop(sc, X, num_threads=1)\n"
        "before = fork_is_safe()\n"
        "kernel.closed_loop(sc, X, num_threads=2)\n"
        "print(before, fork_is_safe())\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == ["True", "False"]


def test_in_threads_keeps_the_order_and_raises_the_first_error():
    import threading

    from puma_bench.core.cores import in_threads

    names = in_threads(lambda i: (i * i, threading.current_thread().name), range(50))
    assert [v for v, _ in names] == [i * i for i in range(50)]
    if available_cores() > 1:   # one thread per core: the work really left the calling thread
        assert all(n.startswith("in_threads") for _, n in names)

    def boom(i):
        if i in (7, 30):
            raise ValueError(f"item {i}")
        return i

    with pytest.raises(ValueError, match="item 7"):
        in_threads(boom, range(40))
