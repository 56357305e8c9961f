"""Nothing happens that the user did not ask for: no file written at import, validation builds and
compiles nothing, and a first run says that it compiles the kernel before it does. Each check runs
in a fresh interpreter (``sys.modules`` and the numba cache start empty)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

# the default's named reference controller (resolved when a run needs it) and an explicit reference point
# both load as data; the list replaces realistic's mapping, so the key is deleted first
EXPLICIT_REF = ("~scenario.hv_reference", "+scenario.hv_reference=[40,50,70,0.02,50,0.001]")


def fresh(code: str, tmp_path, **env) -> subprocess.CompletedProcess:
    full = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "XDG_CONFIG_HOME": str(tmp_path / "xdg"),
            **env}
    (tmp_path / "numba").mkdir(exist_ok=True)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=full,
                          cwd=tmp_path)


def test_importing_the_app_writes_nothing_and_keeps_the_umask(tmp_path):
    proc = fresh("import os; before = os.umask(0o022); os.umask(before); import puma_bench.app.cli, "
                 "puma_bench.run.results, puma_bench.run.run; after = os.umask(0); print(before == after)", tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "True"
    assert not (tmp_path / "xdg").exists()          # rerun's analytics.json is written by main(), not import


@pytest.mark.parametrize("scenario", ["realistic", "explicit"])
def test_loading_a_scenario_imports_neither_numba_nor_the_kernel(tmp_path, scenario):
    load = ('load_scenario("realistic")' if scenario == "realistic" else
            'load_scenario({**load_group("scenario", "realistic"), "hv_reference": [1.0] * 6})')
    proc = fresh(
        "import sys; from puma_bench import load_scenario; from puma_bench.core.paths import load_group; "
        f"{load}; print(sorted(m for m in ('numba', 'puma_bench.dynamics.kernel') if m in sys.modules))",
        tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_the_pre_flight_imports_no_report_stack(tmp_path):
    """A single run's pre-flight checks a report path with report.manifest: that must not import the report's
    pandas-scipy-matplotlib stack (about 1 s of every call); ``build_report`` still imports on first use."""
    proc = fresh("import sys; import puma_bench.app.preflight; heavy = ('matplotlib', 'scipy.stats', "
                 "'puma_bench.report.markdown'); print(sorted(m for m in heavy if m in sys.modules)); "
                 "from puma_bench.report import build_report; print(build_report.__module__)", tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split("\n")[:2] == ["[]", "puma_bench.report.markdown"]


def app(tmp_path, *args) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "puma_bench", f"output_root={tmp_path / 'out'}", *args], capture_output=True,
        text=True, timeout=600, cwd=tmp_path,
        env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "XDG_CONFIG_HOME": str(tmp_path / "xdg")})


@pytest.mark.parametrize("extra", [[], list(EXPLICIT_REF)])
def test_a_bad_value_is_refused_before_anything_is_built_or_written(tmp_path, extra):
    (tmp_path / "numba").mkdir()
    proc = app(tmp_path, "tracking.scatter_objectives=[1,2,99]", *extra)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("puma_bench: error: tracking.scatter_objectives"), proc.stderr
    assert "1..6" in lines[0]
    assert not (tmp_path / "out").exists() and not (tmp_path / "xdg").exists()
    assert not any((tmp_path / "numba").iterdir())      # nothing compiled, numba not even imported


@pytest.mark.parametrize("extra", [[], list(EXPLICIT_REF)])
def test_a_first_run_says_it_compiles_before_it_does(tmp_path, extra):
    (tmp_path / "numba").mkdir()
    proc = app(tmp_path, "experiment=smoke", "tracking=none", "n_gen=1", *extra)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = proc.stdout
    assert "compiling the simulation kernel (first run only)" in out
    assert out.index("compiling the simulation kernel") < out.index("gen    0/")


def test_a_first_sweep_compiles_the_kernel_once_before_its_workers_start(tmp_path):
    # the app's launcher compiles in the parent, before the fork; its two workers load it from the cache
    (tmp_path / "numba").mkdir()
    proc = app(tmp_path, "experiment=smoke", "tracking=none", "n_gen=1", "seed=0..1", "hydra.launcher.n_jobs=2")
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = proc.stdout
    assert "Launching 2 jobs locally, 2 at a time" in out + proc.stderr
    assert out.count("compiling the simulation kernel (first run only)") == 1, out
    first_gen = min(out.index("[0] gen    0/"), out.index("[1] gen    0/"))
    assert out.index("compiling the simulation kernel") < first_gen
    assert any((tmp_path / "numba").rglob("*_closed_loop_serial*.nbi"))   # in the cache the workers read
