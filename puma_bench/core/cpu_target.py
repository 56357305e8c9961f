"""One CPU target for every process of the suite: the same config and seed give the same bits on any x86-64
host with AVX2 and FMA (x86-64-v3: Intel Haswell and later, AMD Zen and later), AVX-512 or not.

Why. Three libraries pick machine code by the host CPU, and each choice moves results by an ulp, which
ties in selection then turn into another run (the same config gave final / archive HV 0.4927 / 0.5279
on an AVX-512 host and 0.5046 / 0.5194 on an AVX2 host before this module):

* numba compiles the kernel for the host's CPU name and features (vector width, FMA contraction);
* numpy dispatches its SIMD loops to the widest the host has; its X86_V4 (AVX-512) loops of float64
  ``power``, ``exp``, ``log`` ... are other implementations than the X86_V3 ones (pymoo's operators use
  ``power``);
* OpenBLAS picks its kernels per CPU.

:func:`pin` (called by ``puma_bench/__init__.py``, before anything imports numpy or numba) fixes all three
to x86-64-v3, through the variables each library reads when it starts: ``NUMBA_CPU_NAME`` /
``NUMBA_CPU_FEATURES`` (numba's codegen), ``NPY_DISABLE_CPU_FEATURES`` (numpy's dispatch, read at its
import), ``OPENBLAS_CORETYPE``. They are set in ``os.environ``, so worker processes and Slurm jobs
started from the app inherit them. A variable the user has set is left as it is.

Where it cannot pin, it says so instead, in :func:`describe`, which every run's summary records
(``cpu_target``) and the study's report prints: a library already imported before ``puma_bench`` (numpy
in a notebook that imported it first), a host without x86-64-v3 (its code would not run there), or the
opt-out ``PUMA_BENCH_CPU_TARGET=host``: the host's own target, e.g. AVX-512 (512-bit vectors, ~10-20 %
faster kernel), which gives other bits.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

TARGET = "x86-64-v3"
# LLVM's feature names of the x86-64-v3 level (psABI): what the pinned code may use, nothing more
FEATURES = ("64bit", "cmov", "cx8", "cx16", "fxsr", "mmx", "sahf", "sse", "sse2", "sse3", "ssse3", "sse4.1",
            "sse4.2", "popcnt", "avx", "avx2", "bmi", "bmi2", "f16c", "fma", "lzcnt", "movbe", "xsave")
# the same level in /proc/cpuinfo's names (lzcnt is "abm", sse4.1 "sse4_1", ...): the host must have all
_CPUINFO = ("cmov", "cx8", "cx16", "fxsr", "mmx", "lahf_lm", "sse", "sse2", "pni", "ssse3", "sse4_1", "sse4_2",
            "popcnt", "avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave")
NUMPY_ABOVE = "X86_V4 AVX512_ICL AVX512_SPR"   # numpy's dispatch groups above x86-64-v3 (numpy >= 2.4 names)
OPENBLAS = "Haswell"                            # OpenBLAS's x86-64-v3 kernels
OPT_OUT = "PUMA_BENCH_CPU_TARGET"              # =host: the host's own target (other bits)

_PINNED = {"NUMBA_CPU_NAME": TARGET, "NUMBA_CPU_FEATURES": ",".join("+" + f for f in FEATURES),
           "NPY_DISABLE_CPU_FEATURES": NUMPY_ABOVE, "OPENBLAS_CORETYPE": OPENBLAS}
_why_not: list[str] = []   # what pin() could not do, for describe()


def host_has_target(cpuinfo: str | None = None) -> bool:
    """True if this host runs x86-64-v3 code: an x86-64 Linux whose /proc/cpuinfo lists every feature."""
    if cpuinfo is None:
        if platform.machine().lower() not in ("x86_64", "amd64") or not sys.platform.startswith("linux"):
            return False
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            return False
    flags = next((set(line.split(":", 1)[1].split()) for line in cpuinfo.splitlines()
                  if line.startswith("flags")), set())
    return set(_CPUINFO) <= flags


def pin() -> None:
    """Set the variables of :data:`_PINNED` that the user has not set, for the libraries not yet started."""
    _why_not.clear()
    if os.environ.get(OPT_OUT, "").strip().lower() == "host":
        _why_not.append(f"{OPT_OUT}=host")
        return
    if not host_has_target():
        _why_not.append(f"this host ({platform.machine()}) has no {TARGET}")
        return
    for module, names in (("numba", ("NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES")), ("numpy", ("NPY_DISABLE_CPU_FEATURES",
                                                                                      "OPENBLAS_CORETYPE"))):
        if module in sys.modules:   # it has read its variables already: what it does is described, not changed
            _why_not.append(f"{module} was imported before puma_bench")
            continue
        if module == "numba" and any(n in os.environ for n in names):   # the user's own target (a pair)
            _why_not.append("NUMBA_CPU_NAME / NUMBA_CPU_FEATURES set by the user")
            continue
        for name in names:
            os.environ.setdefault(name, _PINNED[name])


def numba_target() -> tuple[str, str]:
    """(CPU name, features) numba compiles for in this process (imports numba)."""
    from numba.core import registry

    _, name, features = registry.cpu_target.target_context.codegen().magic_tuple()
    return name, features


def numpy_above_target() -> list[str]:
    """numpy's dispatch groups above x86-64-v3 that are active in this process (empty when pinned)."""
    from numpy._core._multiarray_umath import __cpu_features__

    return [g for g in NUMPY_ABOVE.split() if __cpu_features__.get(g)]


def describe() -> str:
    """``x86-64-v3`` when numba's codegen and numpy's dispatch are the pinned ones; otherwise what they are,
    ending in ``(other bits)`` (recorded in every run's summary as ``cpu_target``)."""
    name, features = numba_target()
    numba_ok = name == TARGET and set(features.split(",")) == set(_PINNED["NUMBA_CPU_FEATURES"].split(","))
    above = numpy_above_target()
    if numba_ok and not above:
        return TARGET
    parts = [] if numba_ok else [f"numba {name}" + ("" if name != TARGET else " with other features")]
    if above:
        parts.append(f"numpy {' '.join(above)}")
    why = f"; {', '.join(_why_not)}" if _why_not else ""
    return f"{', '.join(parts) or TARGET} (other bits{why})"
