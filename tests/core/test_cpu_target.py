"""One CPU target on every host (puma_bench.core.cpu_target): ``import puma_bench`` in a fresh interpreter pins
numba's codegen, numpy's dispatch and OpenBLAS to x86-64-v3, leaves a variable the user set as it is, and
says "(other bits)" with the reason whenever it could not pin."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from puma_bench.core import cpu_target

VARS = ("NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE", cpu_target.OPT_OUT)
CODE = """
import json, os, sys
{before}
import puma_bench
from puma_bench.core import cpu_target
print(json.dumps({{"env": {{k: os.environ.get(k) for k in {vars!r}}}, "describe": cpu_target.describe(),
                  "numba": cpu_target.numba_target(), "numpy_above": cpu_target.numpy_above_target()}}))
"""
needs_target = pytest.mark.skipif(not cpu_target.host_has_target(), reason="this host has no x86-64-v3 (AVX2 + FMA)")


def _fresh(before: str = "", **env) -> dict:
    full = {k: v for k, v in os.environ.items() if k not in VARS} | env
    proc = subprocess.run([sys.executable, "-c", CODE.format(before=before, vars=VARS)], capture_output=True,
                          text=True, env=full, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_host_has_target_reads_every_feature_of_the_level():
    full = "flags\t\t: fpu " + " ".join(cpu_target._CPUINFO) + " avx512f\n"
    assert cpu_target.host_has_target(full)
    assert not cpu_target.host_has_target(full.replace(" avx2 ", " "))    # an AVX-only host (Sandy Bridge)
    assert not cpu_target.host_has_target(full.replace(" fma ", " "))
    assert not cpu_target.host_has_target("processor : 0\n")              # no flags line


@needs_target
def test_import_pins_numba_numpy_and_openblas():
    r = _fresh()
    assert r["env"]["NUMBA_CPU_NAME"] == "x86-64-v3" and "+avx2" in r["env"]["NUMBA_CPU_FEATURES"].split(",")
    assert "+avx512f" not in r["env"]["NUMBA_CPU_FEATURES"].split(",")
    assert r["env"]["NPY_DISABLE_CPU_FEATURES"] == "X86_V4 AVX512_ICL AVX512_SPR"
    assert r["env"]["OPENBLAS_CORETYPE"] == "Haswell"
    assert r["numba"][0] == "x86-64-v3" and r["numpy_above"] == []     # what the libraries do, not only the env
    assert r["describe"] == "x86-64-v3"


def test_opt_out_and_the_users_own_target_say_other_bits():
    host = _fresh(**{cpu_target.OPT_OUT: "host"})
    assert host["env"]["NUMBA_CPU_NAME"] is None and host["numba"][0] != "x86-64-v3"
    assert host["describe"].endswith(f"(other bits; {cpu_target.OPT_OUT}=host)"), host["describe"]
    generic = _fresh(NUMBA_CPU_NAME="generic")
    assert generic["numba"][0] == "generic" and generic["env"]["NUMBA_CPU_FEATURES"] is None   # the pair left alone
    assert generic["describe"].startswith("numba generic (other bits; NUMBA_CPU_NAME"), generic["describe"]


@needs_target
def test_numpy_imported_first_is_described_not_changed():
    r = _fresh(before="import numpy")
    assert r["env"]["NPY_DISABLE_CPU_FEATURES"] is None      # numpy read its variables before puma_bench ran
    assert r["numba"][0] == "x86-64-v3"                       # numba had not started: still pinned
    assert r["describe"] == ("x86-64-v3" if not r["numpy_above"] else
                             f"numpy {' '.join(r['numpy_above'])} (other bits; numpy was imported before puma_bench)")
