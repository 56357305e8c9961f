"""``python -m puma_bench.study <folder> --verify K`` (puma_bench.run.verify): runs of a real sweep re-run bit
for bit; a run made on another CPU target (numba's ``generic`` x86-64, no FMA: what another machine's
compiler would give) is recorded as "(other bits)" and found to differ, value for value."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from puma_bench.core import cpu_target
from puma_bench.run import results
from puma_bench.run.verify import table_difference

pytestmark = pytest.mark.skipif(not cpu_target.host_has_target(), reason="this host has no x86-64-v3 (AVX2 + FMA)")


def _sweep(folder: Path, seeds: str, **env) -> list[Path]:
    full = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_CPU", "PUMA_BENCH_CPU"))} | env
    proc = subprocess.run([sys.executable, "-m", "puma_bench", "experiment=smoke", "tracking=none", f"seed={seeds}",
                           f"hydra.sweep.dir={folder}", "print_every=0"], capture_output=True, text=True, env=full,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return results.find_runs([folder])


def _verify(folder: Path, k: int) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "puma_bench.study", str(folder), "--verify", str(k)],
                          capture_output=True, text=True, timeout=600)


def test_verify_rerun_is_bit_identical_and_another_target_is_not(tmp_path):
    runs = _sweep(tmp_path / "pinned", "0,1")
    assert [results.read_summary(r)["cpu_target"] for r in runs] == ["x86-64-v3"] * 2
    footer = "".join(p.read_text() for p in (tmp_path / "pinned").glob("report*.md"))
    assert "CPU target of the runs' arithmetic" in footer and "AVX2 and FMA): `x86-64-v3`." in footer
    proc = _verify(tmp_path / "pinned", 5)                       # more than there are: all of them
    assert proc.returncode == 0, proc.stderr
    assert [ln.split()[0] for ln in proc.stdout.splitlines()[:-1]] == ["identical"] * 2
    assert "2 of 2 re-run runs bit-identical" in proc.stdout

    other = _sweep(tmp_path / "generic", "0,1", NUMBA_CPU_NAME="generic")
    assert results.read_summary(other[0])["cpu_target"].startswith("numba generic (other bits")
    proc = _verify(tmp_path / "generic", 1)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert proc.stdout.startswith("differs ") and "0 of 1 re-run runs bit-identical" in proc.stdout
    assert "column iae" in proc.stdout or "column kp" in proc.stdout or "column hv" in proc.stdout, proc.stdout


def test_table_difference_is_exact():
    a = pd.DataFrame({"x": [1.0, 2.0], "y": [0.1, 0.2]})
    assert table_difference(a, a.copy()) is None
    b = a.copy()
    b.loc[1, "y"] = 0.2 + 2 ** -55                               # the last bit of one cell
    assert table_difference(a, b) == "column y, row 1: 0.2 vs 0.20000000000000004"
    assert table_difference(a, a[["y", "x"]]) == "columns ['x', 'y'] vs ['y', 'x']"
    assert table_difference(a, a.iloc[:1]) == "rows 2 vs 1"


def test_verify_refuses_a_bad_count(tmp_path):
    (tmp_path / "multirun.yaml").write_text("{}\n")
    proc = _verify(tmp_path, 0)
    assert proc.returncode == 2 and "--verify must be a positive number of runs, got 0" in proc.stderr
