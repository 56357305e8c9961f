"""The suite's fast evaluator: the whole closed loop of :mod:`puma_bench.dynamics.simulation`, compiled with numba.

Same algorithm and stage order as :func:`puma_bench.dynamics.simulation.closed_loop` (quintic reference,
computed-torque law = RNEA of the controller's model, zero-order hold or continuous control; for the
digital controller its sample (encoder quantisation, measured or backward-difference velocity) and
its hold buffer of ``delay_periods`` <= ``MAX_DELAY`` periods and the drive's torque-rate limit;
torque saturation, smoothed friction,
plant forward dynamics = ABA, fixed-step RK4 with ``substeps`` per sample, IAE at t_k = k dt,
divergence detection and parking), for serial chains of revolute joints.
Results equal the Pinocchio path to rounding (~1e-11 relative IAE, FMA contraction included).

Layout. The batch is padded to a multiple of ``LANES`` = 8 individuals (padding lanes repeat the
last row); each block of 8 is simulated together and every per-joint quantity of a block is one
contiguous row of 8 doubles in a single scratch vector ``W`` (index ``(slot * NF + field) * LANES +
lane``, ~37 kB for 6 joints: fits L1). The innermost loops run over the 8 lanes with straight-line,
branch-free bodies, which LLVM turns into 4-wide AVX2 (or 8-wide AVX-512) instructions. The dynamics
are written in the world frame (Pinocchio's formulation): RNEA forward/backward and ABA's three
passes without spatial transforms between links. numba has no vectorisable sin/cos/tanh, so the
kernel has its own (Cephes polynomials, within 1-2 ulp of numpy; see ``sincos_batch``).

What it takes for numba/LLVM to vectorise the lane loops (each measured; without any one of them
the kernel runs scalar at ~1,200 sims/s instead of ~6,000-7,500 on one core):
* scratch indices are cast to unsigned (``W[_u(...)]``): signed indices get negative-index
  wraparound selects, which hide that the 8 lanes are consecutive addresses;
* helpers are inlined at the numba level (``inline="always"``), and nothing in a lane loop indexes
  a tuple with a loop variable (explicit ``_setN``/``_getN`` helpers instead of ``for k in range``);
* the model table is read into tuples *before* each lane loop (``_joint_table``): loads from a
  second array inside it might alias the scratch stores;
* LLVM's SLP vectoriser, which numba turns off by default, is switched on while the kernel's
  entry points compile (``_slp_vectorize``; process-global numba state is restored afterwards);
* ``error_model="numpy"`` (no ZeroDivisionError branches) and ``fastmath={"contract"}``: only FMA
  contraction, no reassociation or finite-math assumptions (NaN/inf detection stays exact); it
  moves results by ~1e-11 relative and is ~20% faster.

Threads. ``closed_loop(..., num_threads=k)`` with k > 1 runs the blocks in a ``prange`` loop
(``numba.set_num_threads(k)``, restored afterwards; compiled on first use); k = 1 uses a separate
serial entry point (no threading layer).

Compilation. Every entry point is ``@njit(cache=True)``: the first run compiles (cold ~12 s for the
serial kernel on these machines, see ``python -m puma_bench.bench --only compile``) and writes the
machine code to numba's cache, in a folder of its CPU target (:mod:`puma_bench.core.numba_cache`:
``<base>/puma_bench-<cpu>-<hash>/``, so that cluster nodes of different CPUs sharing a file system never
share an index), ``<base>`` being ``puma_bench/dynamics/__pycache__/`` next to this file (or, if that is
not writable, a per-user directory such as ``~/.cache/numba``); set ``NUMBA_CACHE_DIR`` to put it
elsewhere (the repo's .gitignore lists ``.numba_cache/``). Later processes load it in ~0.3 s.
``is_compiled_cached()`` tells whether the serial kernel is in the cache (so a CLI can print
"compiling the simulation kernel (first run only)"), ``warmup()`` compiles (or loads) it and
returns the seconds it took.

CPU target. The kernel is compiled for x86-64-v3 (AVX2 + FMA, 256-bit vectors) on every x86-64 host,
AVX-512 or not, so that its bits do not depend on the host (:mod:`puma_bench.core.cpu_target`, which
also pins numpy's and OpenBLAS's dispatch). AVX-512 (512-bit vectors, measured ~10-20% faster on an
AVX-512 Xeon) is an opt-in that gives other bits: ``PUMA_BENCH_CPU_TARGET=host`` compiles for the host
(each CPU target has its own cache folder, so both variants coexist; the results agree to ~1e-11
relative, and every summary records which one made it).

numba is imported here, by the dominance kernel (:mod:`puma_bench.indicators.dominance`) and by
:mod:`puma_bench.core.numba_cache`; :mod:`puma_bench.problem.problem` imports this module lazily.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from typing import NamedTuple

import numba
import numpy as np
import pinocchio as pin
from numba import prange

from puma_bench.core.numba_cache import njit  # numba.njit, one cache folder per CPU target
from puma_bench.model.robots import puma560
from puma_bench.model.scenario import Scenario

from .simulation import SimResult

LANES = 8  # individuals per block (one row of 8 doubles per quantity)
L = LANES
_u = np.uint64  # scratch indices are cast to unsigned: no negative-index wraparound code, so LLVM sees
               # consecutive addresses across the 8 lanes and can vectorise them

_JIT = dict(cache=True, error_model="numpy", boundscheck=False, fastmath={"contract"})
_INL = dict(_JIT, inline="always")  # small helpers, inlined in numba IR: the lane loops are call-free


@contextmanager
def _slp_vectorize():
    """numba disables LLVM's SLP vectoriser by default (NUMBA_SLP_VECTORIZE=0); the lane loops are
    fully unrolled by LLVM, so they need it. Switched on only while the kernel's entry points run
    (i.e. while they compile), so other numba code in the process is not affected."""
    old = numba.config.SLP_VECTORIZE
    numba.config.SLP_VECTORIZE = 1
    try:
        yield
    finally:
        numba.config.SLP_VECTORIZE = old

# ----------------------------------------------------------------------------------------------
# Model tables: one row of NT numbers per joint
# ----------------------------------------------------------------------------------------------
T_ROT = 0      # 9: rotation of the joint frame in its parent (row-major), at q = 0
T_POS = 9      # 3: joint origin in the parent frame
T_AXIS = 12    # 3: unit rotation axis in the joint frame
T_MASS = 15    # 1: body mass
T_COM = 16     # 3: centre of mass in the joint frame
T_INER = 19    # 9: rotational inertia about the COM in the joint frame (row-major)
T_ARM = 28     # 1: armature (reflected rotor inertia)
NT = 29

_REVOLUTE = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


class Tables(NamedTuple):
    """What the kernel needs of a pinocchio.Model: ``joints`` (n, NT), ``gravity`` (6,) [angular, linear]."""

    joints: np.ndarray
    gravity: np.ndarray


def _joint_axis(joint) -> tuple | None:
    name = joint.shortname()
    if name in _REVOLUTE:
        return _REVOLUTE[name]
    if name == "JointModelRevoluteUnaligned":
        axis = np.asarray(joint.extract().axis, dtype=float)
        return tuple(axis / np.linalg.norm(axis))
    return None


def unsupported_reason(model: pin.Model) -> str | None:
    """Why the kernel cannot simulate ``model`` (None if it can)."""
    n = model.njoints - 1
    if n < 1:
        return "the model has no joints"
    if model.nq != model.nv or model.nv != n:
        return f"nq = {model.nq}, nv = {model.nv} for {n} joints (only 1-dof revolute joints are supported)"
    for i in range(1, model.njoints):
        joint = model.joints[i]
        if _joint_axis(joint) is None:
            return (
                f"joint {model.names[i]!r} is a {joint.shortname()} (only revolute joints RX/RY/RZ/RevoluteUnaligned)"
            )
        if model.parents[i] != i - 1:
            return f"joint {model.names[i]!r} has parent {model.parents[i]} (only serial chains, parent of i = i-1)"
        if joint.idx_q != i - 1 or joint.idx_v != i - 1:
            return f"joint {model.names[i]!r} is not stored in joint order"
    return None


def supports(scenario: Scenario) -> bool:
    """True if the kernel can simulate the scenario (both models serial revolute chains of equal length)."""
    return _scenario_reason(scenario) is None


def _scenario_reason(sc: Scenario) -> str | None:
    for what, model in [("controller", sc.controller_model)] + [("plant", m) for m in sc.plant_models]:
        reason = unsupported_reason(model)
        if reason is not None:
            return f"{what} model: {reason}"
    if any(sc.controller_model.nv != m.nv for m in sc.plant_models):
        return "plant and controller models have different numbers of joints"
    if sc.delay_periods > MAX_DELAY:
        return f"delay_periods = {sc.delay_periods} > {MAX_DELAY} (the kernel's hold buffer)"
    return None


def extract_tables(model: pin.Model) -> Tables:
    """Joint placements, axes, body inertias, armature and gravity of a supported ``model``."""
    reason = unsupported_reason(model)
    if reason is not None:
        raise ValueError(f"the numba kernel does not support this model: {reason}")
    n = model.nv
    tab = np.zeros((n, NT))
    for j in range(n):
        M = model.jointPlacements[j + 1]
        Y = model.inertias[j + 1]
        tab[j, T_ROT:T_ROT + 9] = np.asarray(M.rotation).ravel()
        tab[j, T_POS:T_POS + 3] = M.translation
        tab[j, T_AXIS:T_AXIS + 3] = _joint_axis(model.joints[j + 1])
        tab[j, T_MASS] = Y.mass
        tab[j, T_COM:T_COM + 3] = Y.lever
        tab[j, T_INER:T_INER + 9] = np.asarray(Y.inertia).ravel()
        tab[j, T_ARM] = model.armature[j]
    g = model.gravity
    return Tables(tab, np.r_[np.asarray(g.angular), np.asarray(g.linear)].astype(float))


# ----------------------------------------------------------------------------------------------
# Vectorisable elementary functions (Cephes)
# ----------------------------------------------------------------------------------------------
_TWO_OVER_PI = 0.63661977236758134308
_PIO2_1 = 1.57079625129699707031       # pi/2 in three parts (Cephes DP1..DP3 times 2)
_PIO2_2 = 7.54978941586159635336e-08
_PIO2_3 = 5.39030285815811905290e-15
_S0, _S1, _S2 = 1.58962301576546568060e-10, -2.50507477628578072866e-8, 2.75573136213857245213e-6
_S3, _S4, _S5 = -1.98412698295895385996e-4, 8.33333333332211858878e-3, -1.66666666666666307295e-1
_C0, _C1, _C2 = -1.13585365213876817300e-11, 2.08757008419747316778e-9, -2.75573141792967388112e-7
_C3, _C4, _C5 = 2.48015872888517045348e-5, -1.38888888888730564116e-3, 4.16666666666665929218e-2


@njit(**_INL)
def _sincos(x):
    """(sin x, cos x) without branches: x = k pi/2 + r, |r| <= pi/4, quadrant selected arithmetically.

    Accurate to ~1 ulp for |x| < 1e5 (Cody-Waite reduction); the state is bounded by q_max."""
    k = np.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    z = r * r
    sr = r + r * z * (((((_S0 * z + _S1) * z + _S2) * z + _S3) * z + _S4) * z + _S5)
    cr = 1.0 - 0.5 * z + z * z * (((((_C0 * z + _C1) * z + _C2) * z + _C3) * z + _C4) * z + _C5)
    quad = k - 4.0 * np.floor(k * 0.25)          # 0, 1, 2, 3
    odd = (quad == 1.0) | (quad == 3.0)
    s = cr if odd else sr
    c = sr if odd else cr
    s = -s if quad >= 2.0 else s
    c = -c if (quad == 1.0) | (quad == 2.0) else c
    return s, c


_LN2_HI, _LN2_LO = 6.93145751953125e-1, 1.42860682030941723212e-6
_EP0, _EP1, _EP2 = 1.26177193074810590878e-4, 3.02994407707441961300e-2, 9.99999999999999999910e-1
_EQ0, _EQ1, _EQ2, _EQ3 = 3.00198505138664455042e-6, 2.52448340349684104192e-3, 2.27265548208155028766e-1, 2.0
_TP0, _TP1, _TP2 = -9.64399179425052238628e-1, -9.92877231001918586564e1, -1.61468768441708447952e3
_TQ0, _TQ1, _TQ2 = 1.12811678491632931402e2, 2.23548839060100448583e3, 4.84406305325125486048e3
_POW2_NEG = 2.0 ** -np.arange(64, dtype=float)  # 2^-k, k = 0..63


@njit(**_INL)
def _tanh(x):
    """tanh without branches: Cephes rational for |x| < 0.625, 1 - 2/(exp(2|x|) + 1) otherwise.

    exp(-y) = 2^-k exp(-r) with y = k ln2 + r, k from a table (y is clamped to 40: tanh = 1 there)."""
    ax = abs(x)
    z = x * x
    small = x + x * z * ((_TP0 * z + _TP1) * z + _TP2) / (((z + _TQ0) * z + _TQ1) * z + _TQ2)
    y = 2.0 * ax
    y = y if y < 40.0 else 40.0                 # also NaN -> 40 (a valid table index)
    k = np.floor(y * 1.4426950408889634 + 0.5)
    r = (y - k * _LN2_HI) - k * _LN2_LO          # |r| <= ln2 / 2
    rr = r * r
    px = r * ((_EP0 * rr + _EP1) * rr + _EP2)
    em = 1.0 - 2.0 * px / (((_EQ0 * rr + _EQ1) * rr + _EQ2) * rr + _EQ3 + px)   # exp(-r)
    e = em * _POW2_NEG[np.int64(k)]            # exp(-2|x|)
    big = 1.0 - 2.0 * e / (1.0 + e)
    big = big if x >= 0.0 else -big
    out = small if ax < 0.625 else big
    return out if x == x else x               # NaN in, NaN out


@njit(**_JIT)
def _elementary_batch(x, s, c, t):
    for i in range(x.shape[0]):
        s[i], c[i] = _sincos(x[i])
        t[i] = _tanh(x[i])


def sincos_batch(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's (sin, cos, tanh) of a 1-d array (for tests)."""
    x = np.ascontiguousarray(x, dtype=float)
    s, c, t = np.empty_like(x), np.empty_like(x), np.empty_like(x)
    with _slp_vectorize():
        _elementary_batch(x, s, c, t)
    return s, c, t


# ----------------------------------------------------------------------------------------------
# Small vector helpers on tuples (inlined by LLVM; they keep the lane loops readable)
# ----------------------------------------------------------------------------------------------
@njit(**_INL)
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(**_INL)
def _matmul(A, B):
    return (A[0] * B[0] + A[1] * B[3] + A[2] * B[6], A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
            A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
            A[3] * B[0] + A[4] * B[3] + A[5] * B[6], A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
            A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
            A[6] * B[0] + A[7] * B[3] + A[8] * B[6], A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
            A[6] * B[2] + A[7] * B[5] + A[8] * B[8])


@njit(**_INL)
def _matvec(A, x):
    return (A[0] * x[0] + A[1] * x[1] + A[2] * x[2], A[3] * x[0] + A[4] * x[1] + A[5] * x[2],
            A[6] * x[0] + A[7] * x[1] + A[8] * x[2])


@njit(**_INL)
def _axis_rotation(a, s, c):
    """Rotation by angle (sin s, cos c) about unit axis a: c I + s [a]x + (1 - c) a a^T."""
    d = 1.0 - c
    return (c + d * a[0] * a[0], d * a[0] * a[1] - s * a[2], d * a[0] * a[2] + s * a[1],
            d * a[1] * a[0] + s * a[2], c + d * a[1] * a[1], d * a[1] * a[2] - s * a[0],
            d * a[2] * a[0] - s * a[1], d * a[2] * a[1] + s * a[0], c + d * a[2] * a[2])


@njit(**_INL)
def _symmv(Y, x):
    """6x6 symmetric matrix (upper triangle, row-major, 21 entries) times a 6-vector."""
    return (Y[0] * x[0] + Y[1] * x[1] + Y[2] * x[2] + Y[3] * x[3] + Y[4] * x[4] + Y[5] * x[5],
            Y[1] * x[0] + Y[6] * x[1] + Y[7] * x[2] + Y[8] * x[3] + Y[9] * x[4] + Y[10] * x[5],
            Y[2] * x[0] + Y[7] * x[1] + Y[11] * x[2] + Y[12] * x[3] + Y[13] * x[4] + Y[14] * x[5],
            Y[3] * x[0] + Y[8] * x[1] + Y[12] * x[2] + Y[15] * x[3] + Y[16] * x[4] + Y[17] * x[5],
            Y[4] * x[0] + Y[9] * x[1] + Y[13] * x[2] + Y[16] * x[3] + Y[18] * x[4] + Y[19] * x[5],
            Y[5] * x[0] + Y[10] * x[1] + Y[14] * x[2] + Y[17] * x[3] + Y[19] * x[4] + Y[20] * x[5])


# ----------------------------------------------------------------------------------------------
# Scratch layout: row (slot * NF + field) of W holds one quantity for the 8 lanes of a block.
# Slot 0 is the fixed base (parent of joint 0), slot j + 1 is joint j.
# ----------------------------------------------------------------------------------------------
F_R = 0        # 9  world rotation of the joint frame
F_P = 9        # 3  world position of the joint origin
F_S = 12       # 6  joint motion subspace in the world [axis, p x axis]
F_V = 18       # 6  spatial velocity (world, at the origin)
F_C = 24       # 6  velocity-product acceleration V x (S qd)
F_A = 30       # 6  spatial acceleration
F_F = 36       # 6  RNEA: body force; ABA: articulated bias force pA
F_YA = 42      # 21 articulated inertia (upper triangle)
F_U = 63       # 6  U = YA S
F_DI = 69      # 1  1 / D
F_UU = 70      # 1  u = tau - S^T pA
F_Q = 71       # 1  dynamics input: q
F_QD = 72      # 1  dynamics input: qd
F_IN = 73      # 1  dynamics input: qdd (RNEA) or tau (ABA)
F_OUT = 74     # 1  dynamics output: tau (RNEA) or qdd (ABA)
F_XQ = 75      # 1  integrator state q at the start of the RK4 step
F_XV = 76      # 1  integrator state v
F_SQ = 77      # 1  RK4 sums k1 + 2 k2 + 2 k3 + k4 (q)
F_SV = 78      # 1  (v)
F_TH = 79      # 1  held torque (zoh)
F_KP = 80      # 1  gains
F_KD = 81      # 1
F_IAE = 82     # 1
F_QP = 83      # 1  measured angle at the previous sample (backward-difference velocity)
F_TC = 84      # 1  torque computed at this sample (applied delay_periods later)
F_TB = 85      # MAX_DELAY  hold buffer: torques computed at the last delay_periods samples, oldest first
MAX_DELAY = 4  # periods; longer delays run on the Pinocchio path (supports() says so)
NF = F_TB + MAX_DELAY


@njit(**_INL)
def _get3(W, i, l):
    return (W[_u(i + l)], W[_u(i + L + l)], W[_u(i + 2 * L + l)])


@njit(**_INL)
def _get6(W, i, l):
    return (
        W[_u(i + l)],
        W[_u(i + L + l)],
        W[_u(i + 2 * L + l)],
        W[_u(i + 3 * L + l)],
        W[_u(i + 4 * L + l)],
        W[_u(i + 5 * L + l)],
    )


@njit(**_INL)
def _get9(W, i, l):
    return (W[_u(i + l)], W[_u(i + L + l)], W[_u(i + 2 * L + l)], W[_u(i + 3 * L + l)], W[_u(i + 4 * L + l)],
            W[_u(i + 5 * L + l)], W[_u(i + 6 * L + l)], W[_u(i + 7 * L + l)], W[_u(i + 8 * L + l)])


@njit(**_INL)
def _get21(W, i, l):
    return (
        W[_u(i + 0 * L + l)],
        W[_u(i + 1 * L + l)],
        W[_u(i + 2 * L + l)],
        W[_u(i + 3 * L + l)],
        W[_u(i + 4 * L + l)],
        W[_u(i + 5 * L + l)],
        W[_u(i + 6 * L + l)],
        W[_u(i + 7 * L + l)],
        W[_u(i + 8 * L + l)],
        W[_u(i + 9 * L + l)],
        W[_u(i + 10 * L + l)],
        W[_u(i + 11 * L + l)],
        W[_u(i + 12 * L + l)],
        W[_u(i + 13 * L + l)],
        W[_u(i + 14 * L + l)],
        W[_u(i + 15 * L + l)],
        W[_u(i + 16 * L + l)],
        W[_u(i + 17 * L + l)],
        W[_u(i + 18 * L + l)],
        W[_u(i + 19 * L + l)],
        W[_u(i + 20 * L + l)],
    )


# _setN/_getN are written out element by element on purpose (duplicates lists them as a pair): a
# loop over a tuple with a loop variable stops LLVM vectorising the lane loops (module docstring).
@njit(**_INL)
def _set3(W, i, l, x):
    W[_u(i + 0 * L + l)] = x[0]
    W[_u(i + 1 * L + l)] = x[1]
    W[_u(i + 2 * L + l)] = x[2]


@njit(**_INL)
def _set6(W, i, l, x):
    W[_u(i + 0 * L + l)] = x[0]
    W[_u(i + 1 * L + l)] = x[1]
    W[_u(i + 2 * L + l)] = x[2]
    W[_u(i + 3 * L + l)] = x[3]
    W[_u(i + 4 * L + l)] = x[4]
    W[_u(i + 5 * L + l)] = x[5]


@njit(**_INL)
def _set9(W, i, l, x):
    W[_u(i + 0 * L + l)] = x[0]
    W[_u(i + 1 * L + l)] = x[1]
    W[_u(i + 2 * L + l)] = x[2]
    W[_u(i + 3 * L + l)] = x[3]
    W[_u(i + 4 * L + l)] = x[4]
    W[_u(i + 5 * L + l)] = x[5]
    W[_u(i + 6 * L + l)] = x[6]
    W[_u(i + 7 * L + l)] = x[7]
    W[_u(i + 8 * L + l)] = x[8]


@njit(**_INL)
def _set21(W, i, l, x):
    W[_u(i + 0 * L + l)] = x[0]
    W[_u(i + 1 * L + l)] = x[1]
    W[_u(i + 2 * L + l)] = x[2]
    W[_u(i + 3 * L + l)] = x[3]
    W[_u(i + 4 * L + l)] = x[4]
    W[_u(i + 5 * L + l)] = x[5]
    W[_u(i + 6 * L + l)] = x[6]
    W[_u(i + 7 * L + l)] = x[7]
    W[_u(i + 8 * L + l)] = x[8]
    W[_u(i + 9 * L + l)] = x[9]
    W[_u(i + 10 * L + l)] = x[10]
    W[_u(i + 11 * L + l)] = x[11]
    W[_u(i + 12 * L + l)] = x[12]
    W[_u(i + 13 * L + l)] = x[13]
    W[_u(i + 14 * L + l)] = x[14]
    W[_u(i + 15 * L + l)] = x[15]
    W[_u(i + 16 * L + l)] = x[16]
    W[_u(i + 17 * L + l)] = x[17]
    W[_u(i + 18 * L + l)] = x[18]
    W[_u(i + 19 * L + l)] = x[19]
    W[_u(i + 20 * L + l)] = x[20]


@njit(**_INL)
def _add6(W, i, l, x):
    W[_u(i + 0 * L + l)] += x[0]
    W[_u(i + 1 * L + l)] += x[1]
    W[_u(i + 2 * L + l)] += x[2]
    W[_u(i + 3 * L + l)] += x[3]
    W[_u(i + 4 * L + l)] += x[4]
    W[_u(i + 5 * L + l)] += x[5]


@njit(**_INL)
def _add21(W, i, l, x):
    W[_u(i + 0 * L + l)] += x[0]
    W[_u(i + 1 * L + l)] += x[1]
    W[_u(i + 2 * L + l)] += x[2]
    W[_u(i + 3 * L + l)] += x[3]
    W[_u(i + 4 * L + l)] += x[4]
    W[_u(i + 5 * L + l)] += x[5]
    W[_u(i + 6 * L + l)] += x[6]
    W[_u(i + 7 * L + l)] += x[7]
    W[_u(i + 8 * L + l)] += x[8]
    W[_u(i + 9 * L + l)] += x[9]
    W[_u(i + 10 * L + l)] += x[10]
    W[_u(i + 11 * L + l)] += x[11]
    W[_u(i + 12 * L + l)] += x[12]
    W[_u(i + 13 * L + l)] += x[13]
    W[_u(i + 14 * L + l)] += x[14]
    W[_u(i + 15 * L + l)] += x[15]
    W[_u(i + 16 * L + l)] += x[16]
    W[_u(i + 17 * L + l)] += x[17]
    W[_u(i + 18 * L + l)] += x[18]
    W[_u(i + 19 * L + l)] += x[19]
    W[_u(i + 20 * L + l)] += x[20]


@njit(**_JIT)
def _joint_table(tab, j):
    """Row j of the model table as tuples, loaded once per joint *outside* the lane loops (a load
    from another array inside them could alias the scratch stores and would block vectorisation)."""
    t = tab[j]
    return ((t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], t[8]),
            (t[T_POS], t[T_POS + 1], t[T_POS + 2]), (t[T_AXIS], t[T_AXIS + 1], t[T_AXIS + 2]), t[T_MASS],
            (t[T_COM], t[T_COM + 1], t[T_COM + 2]),
            (t[T_INER], t[T_INER + 1], t[T_INER + 2], t[T_INER + 3], t[T_INER + 4], t[T_INER + 5],
             t[T_INER + 6], t[T_INER + 7], t[T_INER + 8]))


@njit(inline="always", **_JIT)  # numba-level inlining: LLVM would not inline it into the lane loops
def _body_kinematics(W, jt, j, l):
    """Joint j (table row ``jt`` from _joint_table), lane l: world placement, motion subspace,
    velocity, velocity-product acceleration, and the body's world inertia (mass, h = m c, I about
    the origin); stores R, P, S, V, C."""
    Rpl, ppl, ax, m, com, Ic = jt
    o = (j + 1) * NF * L
    p = j * NF * L
    q = W[_u(o + F_Q * L + l)]
    qd = W[_u(o + F_QD * L + l)]
    Rpar = _get9(W, p + F_R * L, l)
    Ppar = _get3(W, p + F_P * L, l)
    Vpar = _get6(W, p + F_V * L, l)
    Rq = _matmul(Rpar, Rpl)                      # joint frame at q = 0
    z = _matvec(Rq, ax)                          # world axis
    pp = _matvec(Rpar, ppl)
    P = (Ppar[0] + pp[0], Ppar[1] + pp[1], Ppar[2] + pp[2])
    s, c = _sincos(q)
    R = _matmul(Rq, _axis_rotation(ax, s, c))
    sv = _cross(P, z)
    V = (Vpar[0] + z[0] * qd, Vpar[1] + z[1] * qd, Vpar[2] + z[2] * qd,
         Vpar[3] + sv[0] * qd, Vpar[4] + sv[1] * qd, Vpar[5] + sv[2] * qd)
    w = (V[0], V[1], V[2])
    vl = (V[3], V[4], V[5])
    zq = (z[0] * qd, z[1] * qd, z[2] * qd)
    svq = (sv[0] * qd, sv[1] * qd, sv[2] * qd)
    c1 = _cross(w, zq)
    c2 = _cross(w, svq)
    c3 = _cross(vl, zq)
    _set9(W, o + F_R * L, l, R)
    _set3(W, o + F_P * L, l, P)
    _set6(W, o + F_S * L, l, (z[0], z[1], z[2], sv[0], sv[1], sv[2]))
    _set6(W, o + F_C * L, l, (c1[0], c1[1], c1[2], c2[0] + c3[0], c2[1] + c3[1], c2[2] + c3[2]))
    _set6(W, o + F_V * L, l, V)
    # body inertia in the world frame, about the world origin
    lc = _matvec(R, com)
    cw = (P[0] + lc[0], P[1] + lc[1], P[2] + lc[2])
    RI = _matmul(R, Ic)
    c2n = cw[0] * cw[0] + cw[1] * cw[1] + cw[2] * cw[2]
    # I_o = R Ic R^T + m (|c|^2 1 - c c^T), symmetric: 6 entries xx, xy, xz, yy, yz, zz
    i00 = RI[0] * R[0] + RI[1] * R[1] + RI[2] * R[2] + m * (c2n - cw[0] * cw[0])
    i01 = RI[0] * R[3] + RI[1] * R[4] + RI[2] * R[5] - m * cw[0] * cw[1]
    i02 = RI[0] * R[6] + RI[1] * R[7] + RI[2] * R[8] - m * cw[0] * cw[2]
    i11 = RI[3] * R[3] + RI[4] * R[4] + RI[5] * R[5] + m * (c2n - cw[1] * cw[1])
    i12 = RI[3] * R[6] + RI[4] * R[7] + RI[5] * R[8] - m * cw[1] * cw[2]
    i22 = RI[6] * R[6] + RI[7] * R[7] + RI[8] * R[8] + m * (c2n - cw[2] * cw[2])
    h = (m * cw[0], m * cw[1], m * cw[2])
    return V, m, h, (i00, i01, i02, i11, i12, i22)


@njit(**_INL)
def _inertia_mul(m, h, Io, x):
    """Rigid-body spatial inertia (world, about the origin) times a motion x = [w, v]:
    n = I_o w + h x v, f = m v - h x w."""
    w = (x[0], x[1], x[2])
    v = (x[3], x[4], x[5])
    hv = _cross(h, v)
    hw = _cross(h, w)
    return (Io[0] * w[0] + Io[1] * w[1] + Io[2] * w[2] + hv[0],
            Io[1] * w[0] + Io[3] * w[1] + Io[4] * w[2] + hv[1],
            Io[2] * w[0] + Io[4] * w[1] + Io[5] * w[2] + hv[2],
            m * v[0] - hw[0], m * v[1] - hw[1], m * v[2] - hw[2])


@njit(**_INL)
def _cross_force(V, f):
    """Spatial force cross product V x* f = [w x n + v x f, w x f]."""
    w = (V[0], V[1], V[2])
    v = (V[3], V[4], V[5])
    a = _cross(w, (f[0], f[1], f[2]))
    b = _cross(v, (f[3], f[4], f[5]))
    c = _cross(w, (f[3], f[4], f[5]))
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], c[0], c[1], c[2])


@njit(**_JIT)
def _rnea(W, tab, grav, n):
    """Inverse dynamics of one block: rows F_Q, F_QD, F_IN (qdd) -> F_OUT (tau)."""
    for k in range(6):
        for l in range(L):
            W[_u((F_A + k) * L + l)] = -grav[k]        # base acceleration = -gravity
    for j in range(n):
        o = (j + 1) * NF * L
        p = j * NF * L
        jt = _joint_table(tab, j)
        for l in range(L):
            V, m, h, Io = _body_kinematics(W, jt, j, l)
            qdd = W[_u(o + F_IN * L + l)]
            A = _get6(W, p + F_A * L, l)
            S = _get6(W, o + F_S * L, l)
            C = _get6(W, o + F_C * L, l)
            A = (A[0] + S[0] * qdd + C[0], A[1] + S[1] * qdd + C[1], A[2] + S[2] * qdd + C[2],
                 A[3] + S[3] * qdd + C[3], A[4] + S[4] * qdd + C[4], A[5] + S[5] * qdd + C[5])
            YA = _inertia_mul(m, h, Io, A)
            cf = _cross_force(V, _inertia_mul(m, h, Io, V))
            _set6(W, o + F_A * L, l, A)
            _set6(W, o + F_F * L, l, (YA[0] + cf[0], YA[1] + cf[1], YA[2] + cf[2], YA[3] + cf[3], YA[4] + cf[4],
                                      YA[5] + cf[5]))
    for jj in range(n):
        j = n - 1 - jj
        o = (j + 1) * NF * L
        p = j * NF * L
        arm = tab[j, T_ARM]
        for l in range(L):
            f = _get6(W, o + F_F * L, l)
            S = _get6(W, o + F_S * L, l)
            W[_u(o + F_OUT * L + l)] = (S[0] * f[0] + S[1] * f[1] + S[2] * f[2] + S[3] * f[3] + S[4] * f[4]
                                    + S[5] * f[5] + arm * W[_u(o + F_IN * L + l)])
            _add6(W, p + F_F * L, l, f)              # slot 0 (base) collects harmlessly


@njit(**_JIT)
def _aba(W, tab, grav, n):
    """Forward dynamics of one block: rows F_Q, F_QD, F_IN (tau) -> F_OUT (qdd). World frame."""
    for j in range(n):
        o = (j + 1) * NF * L
        jt = _joint_table(tab, j)
        for l in range(L):
            V, m, h, Io = _body_kinematics(W, jt, j, l)
            pa = _cross_force(V, _inertia_mul(m, h, Io, V))
            Y = (Io[0], Io[1], Io[2], 0.0, -h[2], h[1],
                 Io[3], Io[4], h[2], 0.0, -h[0],
                 Io[5], -h[1], h[0], 0.0,
                 m, 0.0, 0.0,
                 m, 0.0,
                 m)
            _set21(W, o + F_YA * L, l, Y)
            _set6(W, o + F_F * L, l, pa)
    for jj in range(n):
        j = n - 1 - jj
        o = (j + 1) * NF * L
        p = j * NF * L
        arm = tab[j, T_ARM]
        for l in range(L):
            S = _get6(W, o + F_S * L, l)
            Y = _get21(W, o + F_YA * L, l)
            pa = _get6(W, o + F_F * L, l)
            C = _get6(W, o + F_C * L, l)
            U = _symmv(Y, S)
            D = S[0] * U[0] + S[1] * U[1] + S[2] * U[2] + S[3] * U[3] + S[4] * U[4] + S[5] * U[5] + arm
            Dinv = 1.0 / D
            u = W[_u(o + F_IN * L + l)] - (S[0] * pa[0] + S[1] * pa[1] + S[2] * pa[2] + S[3] * pa[3]
                                       + S[4] * pa[4] + S[5] * pa[5])
            _set6(W, o + F_U * L, l, U)
            W[_u(o + F_DI * L + l)] = Dinv
            W[_u(o + F_UU * L + l)] = u
            # parent (slot 0 = base collects harmlessly): YA_p += YA - U U^T / D,
            # pA_p += pA + YA C + U (u - U.C) / D
            YC = _symmv(Y, C)
            g = (u - (U[0] * C[0] + U[1] * C[1] + U[2] * C[2] + U[3] * C[3] + U[4] * C[4] + U[5] * C[5])) * Dinv
            _add6(W, p + F_F * L, l, (pa[0] + YC[0] + U[0] * g, pa[1] + YC[1] + U[1] * g, pa[2] + YC[2] + U[2] * g,
                                      pa[3] + YC[3] + U[3] * g, pa[4] + YC[4] + U[4] * g, pa[5] + YC[5] + U[5] * g))
            Ia = _sym_rank1_down(Y, (U[0] * Dinv, U[1] * Dinv, U[2] * Dinv, U[3] * Dinv, U[4] * Dinv,
                                     U[5] * Dinv), U)
            _add21(W, p + F_YA * L, l, Ia)
    for k in range(6):
        for l in range(L):
            W[_u((F_A + k) * L + l)] = -grav[k]
    for j in range(n):
        o = (j + 1) * NF * L
        p = j * NF * L
        for l in range(L):
            A = _get6(W, p + F_A * L, l)
            C = _get6(W, o + F_C * L, l)
            U = _get6(W, o + F_U * L, l)
            S = _get6(W, o + F_S * L, l)
            A = (A[0] + C[0], A[1] + C[1], A[2] + C[2], A[3] + C[3], A[4] + C[4], A[5] + C[5])
            qdd = W[_u(o + F_DI * L + l)] * (W[_u(o + F_UU * L + l)] - (U[0] * A[0] + U[1] * A[1] + U[2] * A[2]
                                                               + U[3] * A[3] + U[4] * A[4] + U[5] * A[5]))
            W[_u(o + F_OUT * L + l)] = qdd
            _set6(W, o + F_A * L, l, (A[0] + S[0] * qdd, A[1] + S[1] * qdd, A[2] + S[2] * qdd, A[3] + S[3] * qdd,
                                      A[4] + S[4] * qdd, A[5] + S[5] * qdd))


@njit(**_INL)
def _sym_rank1_down(Y, Ua, U):
    """Y - Ua U^T for a 6x6 symmetric Y (21 entries, upper triangle row-major) and Ua = U / D."""
    return (Y[0] - Ua[0] * U[0], Y[1] - Ua[0] * U[1], Y[2] - Ua[0] * U[2], Y[3] - Ua[0] * U[3],
            Y[4] - Ua[0] * U[4], Y[5] - Ua[0] * U[5], Y[6] - Ua[1] * U[1], Y[7] - Ua[1] * U[2],
            Y[8] - Ua[1] * U[3], Y[9] - Ua[1] * U[4], Y[10] - Ua[1] * U[5], Y[11] - Ua[2] * U[2],
            Y[12] - Ua[2] * U[3], Y[13] - Ua[2] * U[4], Y[14] - Ua[2] * U[5], Y[15] - Ua[3] * U[3],
            Y[16] - Ua[3] * U[4], Y[17] - Ua[3] * U[5], Y[18] - Ua[4] * U[4], Y[19] - Ua[4] * U[5],
            Y[20] - Ua[5] * U[5])


@njit(**_JIT)
def _new_scratch(n):
    W = np.zeros((n + 1) * NF * L)
    for k in (0, 4, 8):                          # base rotation = identity
        for l in range(L):
            W[_u((F_R + k) * L + l)] = 1.0
    return W


# ----------------------------------------------------------------------------------------------
# Entry points for tests: single RNEA / ABA calls over (N, n) arrays
# ----------------------------------------------------------------------------------------------
@njit(**_JIT)
def _dynamics_batch(tab, grav, q, v, x, out, forward):
    N, n = q.shape
    W = _new_scratch(n)
    for b in range((N + L - 1) // L):
        for j in range(n):
            o = (j + 1) * NF * L
            for l in range(L):
                i = min(b * L + l, N - 1)
                W[_u(o + F_Q * L + l)] = q[i, j]
                W[_u(o + F_QD * L + l)] = v[i, j]
                W[_u(o + F_IN * L + l)] = x[i, j]
        if forward:
            _aba(W, tab, grav, n)
        else:
            _rnea(W, tab, grav, n)
        for j in range(n):
            o = (j + 1) * NF * L
            for l in range(L):
                if b * L + l < N:
                    out[b * L + l, j] = W[_u(o + F_OUT * L + l)]


def _as2d(a):
    return np.ascontiguousarray(np.atleast_2d(a), dtype=float)


def rnea_batch(tables: Tables, q, v, a) -> np.ndarray:
    """tau (N, n) = RNEA of the kernel (same as pin.rnea per row)."""
    q, v, a = _as2d(q), _as2d(v), _as2d(a)
    out = np.empty_like(q)
    with _slp_vectorize():
        _dynamics_batch(tables.joints, tables.gravity, q, v, a, out, False)
    return out


def aba_batch(tables: Tables, q, v, tau) -> np.ndarray:
    """qdd (N, n) = ABA of the kernel (same as pin.aba per row)."""
    q, v, tau = _as2d(q), _as2d(v), _as2d(tau)
    out = np.empty_like(q)
    with _slp_vectorize():
        _dynamics_batch(tables.joints, tables.gravity, q, v, tau, out, True)
    return out


# ----------------------------------------------------------------------------------------------
# The closed loop
# ----------------------------------------------------------------------------------------------
# scalar parameters
P_DT, P_TF, P_EPS, P_QMAX, P_PENALTY, P_NSAMP, P_SUB, P_ZOH, P_FRIC, P_DELAY, P_VDIFF, P_RES, P_RATE = range(13)
N_PAR = 13
# per-joint parameters
J_Q0, J_QI, J_QF, J_LIM, J_VISC, J_FA, J_FB, J_STEP = range(8)   # J_STEP: N m, largest torque change per period
N_JPAR = 8


@njit(**_INL)
def _quintic(t, tf, qi, qf):
    """Desired (q, v, a) of one joint at time t, as trajectory.Quintic."""
    s = min(max(t / tf, 0.0), 1.0)
    moving = 1.0 if (t >= 0.0) and (t <= tf) else 0.0
    r = s ** 3 * (10.0 - 15.0 * s + 6.0 * s ** 2)
    dr = 30.0 * s ** 2 * (1.0 - s) ** 2 / tf * moving
    ddr = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / tf ** 2 * moving
    delta = qf - qi
    return qi + r * delta, dr * delta, ddr * delta


@njit(**_JIT)
def _control(W, ctab, cgrav, n, t, par, jp, row):
    """Computed-torque law at time t on rows F_Q, F_QD; saturated torque -> row ``row``."""
    for j in range(n):
        o = (j + 1) * NF * L
        qd, vd, ad = _quintic(t, par[P_TF], jp[j, J_QI], jp[j, J_QF])
        for l in range(L):
            W[_u(o + F_IN * L + l)] = (ad + W[_u(o + F_KD * L + l)] * (vd - W[_u(o + F_QD * L + l)])
                                   + W[_u(o + F_KP * L + l)] * (qd - W[_u(o + F_Q * L + l)]))
    _rnea(W, ctab, cgrav, n)
    for j in range(n):
        o = (j + 1) * NF * L
        hi = jp[j, J_LIM]
        lo = -hi
        for l in range(L):
            tau = W[_u(o + F_OUT * L + l)]
            W[_u(o + row * L + l)] = hi if tau > hi else (lo if tau < lo else tau)   # NaN passes, as np.clip


@njit(**_INL)
def _measure(W, n, par, at_rest):
    """The controller's sample: measured angle (quantised if P_RES > 0) -> F_Q, velocity -> F_QD
    (the state's, or the backward difference against F_QP; zero ``at_rest``), F_QP updated."""
    res = par[P_RES]
    inv_dt = 1.0 / par[P_DT]
    for j in range(n):
        o = (j + 1) * NF * L
        if res > 0.0:
            for l in range(L):
                W[_u(o + F_Q * L + l)] = res * np.floor(W[_u(o + F_XQ * L + l)] / res + 0.5)
        else:
            for l in range(L):
                W[_u(o + F_Q * L + l)] = W[_u(o + F_XQ * L + l)]
        if at_rest:
            for l in range(L):
                W[_u(o + F_QD * L + l)] = 0.0
                W[_u(o + F_QP * L + l)] = W[_u(o + F_Q * L + l)]
        elif par[P_VDIFF] != 0.0:
            for l in range(L):
                qm = W[_u(o + F_Q * L + l)]
                W[_u(o + F_QD * L + l)] = (qm - W[_u(o + F_QP * L + l)]) * inv_dt
                W[_u(o + F_QP * L + l)] = qm
        else:
            for l in range(L):
                W[_u(o + F_QD * L + l)] = W[_u(o + F_XV * L + l)]


@njit(**_INL)
def _apply(W, n, par, jp, src):
    """F_TH (the torque the drive applies over the next period) <- the torque in row ``src``, moved
    at most J_STEP from the previous F_TH when the drive limits its torque rate (P_RATE)."""
    for j in range(n):
        o = (j + 1) * NF * L
        if par[P_RATE] != 0.0:
            step = jp[j, J_STEP]
            for l in range(L):
                prev = W[_u(o + F_TH * L + l)]
                d = W[_u(o + src * L + l)] - prev
                W[_u(o + F_TH * L + l)] = prev + (step if d > step else (-step if d < -step else d))
        else:  # a plain copy: bit for bit the loop without a rate limit
            for l in range(L):
                W[_u(o + F_TH * L + l)] = W[_u(o + src * L + l)]


@njit(**_INL)
def _hold_buffer_shift(W, n, par, jp, delay):
    """F_TH = oldest buffered torque (through :func:`_apply`); the buffer moves up by one and takes
    F_TC at its end."""
    _apply(W, n, par, jp, F_TB)
    for j in range(n):
        o = (j + 1) * NF * L
        for d in range(delay - 1):
            for l in range(L):
                W[_u(o + (F_TB + d) * L + l)] = W[_u(o + (F_TB + d + 1) * L + l)]
        for l in range(L):
            W[_u(o + (F_TB + delay - 1) * L + l)] = W[_u(o + F_TC * L + l)]


@njit(**_JIT)
def _stage(W, ctab, cgrav, ptab, pgrav, n, t, par, jp):
    """Plant acceleration at stage (t, rows F_Q, F_QD) -> F_OUT: control (continuous) or held torque,
    plus friction, then ABA."""
    if par[P_ZOH] == 0.0:
        _control(W, ctab, cgrav, n, t, par, jp, F_IN)
    else:
        for j in range(n):
            o = (j + 1) * NF * L
            for l in range(L):
                W[_u(o + F_IN * L + l)] = W[_u(o + F_TH * L + l)]
    if par[P_FRIC] != 0.0:
        eps = par[P_EPS]
        for j in range(n):
            o = (j + 1) * NF * L
            bv, fa, fb = jp[j, J_VISC], jp[j, J_FA], jp[j, J_FB]
            for l in range(L):
                v = W[_u(o + F_QD * L + l)]
                s = _tanh(v / eps)
                W[_u(o + F_IN * L + l)] += -(bv * v + fa * s + fb * s * s)
    _aba(W, ptab, pgrav, n)


@njit(**_JIT)
def _simulate_block(b, X, ctab, cgrav, ptab, pgrav, par, jp, iae, diverged):
    n = jp.shape[0]
    N = X.shape[0]
    W = _new_scratch(n)
    for j in range(n):
        o = (j + 1) * NF * L
        for l in range(L):
            i = min(b * L + l, N - 1)            # padding lanes repeat the last individual
            W[_u(o + F_KP * L + l)] = X[i, j]
            W[_u(o + F_KD * L + l)] = X[i, n + j]
            W[_u(o + F_XQ * L + l)] = jp[j, J_Q0]
            W[_u(o + F_XV * L + l)] = 0.0
            W[_u(o + F_IAE * L + l)] = 0.0
    dt = par[P_DT]
    delay = np.int64(par[P_DELAY])
    if par[P_ZOH] != 0.0:  # at rest at q(0) before the start: the buffer holds the torque computed
        _measure(W, n, par, True)  # there, and it is the torque the drive applied last (F_TH)
        _control(W, ctab, cgrav, n, 0.0, par, jp, F_TC)
        for j in range(n):
            o = (j + 1) * NF * L
            for l in range(L):
                W[_u(o + F_TH * L + l)] = W[_u(o + F_TC * L + l)]
        if delay > 0:
            for d in range(delay):
                for j in range(n):
                    o = (j + 1) * NF * L
                    for l in range(L):
                        W[_u(o + (F_TB + d) * L + l)] = W[_u(o + F_TC * L + l)]
    subs = np.int64(par[P_SUB])
    h = dt / subs
    hh = 0.5 * h
    h6 = h / 6.0
    tf = par[P_TF]
    qmax = par[P_QMAX]
    div = np.zeros(L, dtype=np.bool_)
    for k in range(np.int64(par[P_NSAMP])):
        t0 = k * dt
        if par[P_ZOH] != 0.0:
            _measure(W, n, par, False)
            _control(W, ctab, cgrav, n, t0, par, jp, F_TC)
            if delay > 0:
                _hold_buffer_shift(W, n, par, jp, delay)
            else:
                _apply(W, n, par, jp, F_TC)
        for sub in range(subs):
            t = t0 + sub * h
            # stage 1 at (q, v): k1q = v
            for j in range(n):
                o = (j + 1) * NF * L
                for l in range(L):
                    W[_u(o + F_Q * L + l)] = W[_u(o + F_XQ * L + l)]
                    W[_u(o + F_QD * L + l)] = W[_u(o + F_XV * L + l)]
            _stage(W, ctab, cgrav, ptab, pgrav, n, t, par, jp)
            # stages 2, 3 at t + h/2, stage 4 at t + h
            for st in range(3):
                c = h if st == 2 else hh
                w = 1.0 if st == 0 else 2.0      # weight of the previous stage in the RK4 sum
                for j in range(n):
                    o = (j + 1) * NF * L
                    for l in range(L):
                        kq = W[_u(o + F_QD * L + l)]      # previous stage's q' = its v
                        kv = W[_u(o + F_OUT * L + l)]     # previous stage's v'
                        if st == 0:
                            W[_u(o + F_SQ * L + l)] = kq
                            W[_u(o + F_SV * L + l)] = kv
                        else:
                            W[_u(o + F_SQ * L + l)] = W[_u(o + F_SQ * L + l)] + w * kq
                            W[_u(o + F_SV * L + l)] = W[_u(o + F_SV * L + l)] + w * kv
                        W[_u(o + F_Q * L + l)] = W[_u(o + F_XQ * L + l)] + c * kq
                        W[_u(o + F_QD * L + l)] = W[_u(o + F_XV * L + l)] + c * kv
                _stage(W, ctab, cgrav, ptab, pgrav, n, t + c, par, jp)
            for j in range(n):
                o = (j + 1) * NF * L
                for l in range(L):
                    sq = W[_u(o + F_SQ * L + l)] + W[_u(o + F_QD * L + l)]
                    sv = W[_u(o + F_SV * L + l)] + W[_u(o + F_OUT * L + l)]
                    W[_u(o + F_XQ * L + l)] = W[_u(o + F_XQ * L + l)] + h6 * sq
                    W[_u(o + F_XV * L + l)] = W[_u(o + F_XV * L + l)] + h6 * sv
        # sample t_k: divergence check, parking, IAE
        tk = (k + 1) * dt
        bad = np.zeros(L, dtype=np.bool_)
        for j in range(n):
            o = (j + 1) * NF * L
            for l in range(L):
                q = W[_u(o + F_XQ * L + l)]
                v = W[_u(o + F_XV * L + l)]
                ok = (abs(q) <= qmax) and (v - v == 0.0)   # NaN/inf fail both
                bad[l] |= not ok
        for j in range(n):
            o = (j + 1) * NF * L
            qd, vd, _ = _quintic(tk, tf, jp[j, J_QI], jp[j, J_QF])
            for l in range(L):
                if bad[l]:
                    W[_u(o + F_XQ * L + l)] = qd
                    W[_u(o + F_XV * L + l)] = vd
                W[_u(o + F_IAE * L + l)] += abs(qd - W[_u(o + F_XQ * L + l)])
        for l in range(L):
            div[l] |= bad[l]
    for l in range(L):
        i = b * L + l
        if i < N:
            diverged[i] = div[l]
            for j in range(n):
                iae[i, j] = par[P_PENALTY] if div[l] else W[_u((j + 1) * NF * L + F_IAE * L + l)]


@njit(**_JIT)
def _closed_loop_serial(X, ctab, cgrav, ptab, pgrav, par, jp, iae, diverged):
    nb = (X.shape[0] + L - 1) // L                 # blocks per plant variant; all variants in one loop
    for b in range(ptab.shape[0] * nb):
        v = b // nb
        _simulate_block(b - v * nb, X, ctab, cgrav, ptab[v], pgrav[v], par, jp, iae[v], diverged[v])


@njit(parallel=True, **_JIT)
def _closed_loop_parallel(X, ctab, cgrav, ptab, pgrav, par, jp, iae, diverged):
    nb = (X.shape[0] + L - 1) // L
    for b in prange(ptab.shape[0] * nb):
        v = b // nb
        _simulate_block(b - v * nb, X, ctab, cgrav, ptab[v], pgrav[v], par, jp, iae[v], diverged[v])


def _parameters(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    n = sc.n_joints
    par = np.zeros(N_PAR)
    par[P_DT], par[P_TF], par[P_EPS] = sc.dt, sc.reference.duration, sc.coulomb_smoothing
    par[P_QMAX], par[P_PENALTY] = sc.q_max, sc.penalty
    par[P_NSAMP], par[P_SUB] = sc.n_samples, sc.substeps
    par[P_ZOH] = 1.0 if sc.control == "zoh" else 0.0
    par[P_FRIC] = 0.0 if sc.friction is None else 1.0
    par[P_DELAY], par[P_RES] = sc.delay_periods, sc.encoder_resolution
    par[P_VDIFF] = 1.0 if sc.velocity == "difference" else 0.0
    par[P_RATE] = 0.0 if sc.torque_rate_limit is None else 1.0
    jp = np.zeros((n, N_JPAR))
    ref = sc.reference
    jp[:, J_QI], jp[:, J_QF] = ref.q_initial, ref.q_final
    jp[:, J_Q0] = ref.q_initial if sc.initial_state == "trajectory" else 0.0
    jp[:, J_LIM] = np.inf if sc.torque_limit is None else sc.torque_limit
    if sc.torque_rate_limit is not None:
        jp[:, J_STEP] = sc.torque_rate_limit * sc.dt
    if sc.friction is not None:
        fr = sc.friction
        jp[:, J_VISC] = fr.viscous
        jp[:, J_FA] = 0.5 * (fr.coulomb_pos - fr.coulomb_neg)
        jp[:, J_FB] = 0.5 * (fr.coulomb_pos + fr.coulomb_neg)
    return par, jp


def closed_loop(scenario: Scenario, X: np.ndarray, *, record: bool = False, num_threads: int = 1) -> SimResult:
    """The closed loop of :func:`puma_bench.dynamics.simulation.closed_loop` (``record=False`` only), compiled.

    ``X``: validated (N, 2n) gains. Raises ValueError if the scenario's models are not supported.
    """
    if record:
        raise ValueError(
            "the numba kernel does not record trajectories; use puma_bench.dynamics.simulation.closed_loop"
        )
    reason = _scenario_reason(scenario)
    if reason is not None:
        raise ValueError(f"the numba kernel does not support this scenario: {reason}")
    n = scenario.n_joints
    X = np.ascontiguousarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != 2 * n or X.shape[0] == 0:
        raise ValueError(f"gains must have shape (N, {2 * n}), got {X.shape}")
    ctl = extract_tables(scenario.controller_model)
    plants = [extract_tables(m) for m in scenario.plant_models]
    ptab = np.ascontiguousarray(np.stack([p.joints for p in plants]))
    pgrav = np.ascontiguousarray(np.stack([p.gravity for p in plants]))
    par, jp = _parameters(scenario)
    N, V = X.shape[0], len(plants)
    iae = np.empty((V, N, n))
    diverged = np.empty((V, N), dtype=bool)
    args = (X, ctl.joints, ctl.gravity, ptab, pgrav, par, jp, iae, diverged)
    with _slp_vectorize():
        if num_threads > 1 and V * N > L:
            old = numba.get_num_threads()
            numba.set_num_threads(min(int(num_threads), numba.config.NUMBA_NUM_THREADS))
            try:
                _closed_loop_parallel(*args)
            finally:
                numba.set_num_threads(old)
        else:
            _closed_loop_serial(*args)
    return SimResult(iae.max(0), diverged.any(0), iae_variants=iae, diverged_variants=diverged)


# ----------------------------------------------------------------------------------------------
# Compilation helpers for the CLI
# ----------------------------------------------------------------------------------------------
# the kernels found in numba's cache by this process (or the one it was forked from): a cache entry is never
# removed while a process runs, and reading it again costs about 50 ms, paid by every job of a lockstep group
# before the group's first kernel call
_FOUND_CACHED: set[bool] = set()


def is_compiled_cached(parallel: bool = False) -> bool:
    """True if the kernel's machine code (serial, or parallel) is already in numba's cache or loaded."""
    fn = _closed_loop_parallel if parallel else _closed_loop_serial
    if fn.signatures or parallel in _FOUND_CACHED:
        return True
    try:
        found = fn._cache.load_overload(_signature(), fn.targetctx) is not None
    except Exception:  # pragma: no cover - numba internals changed
        return False
    if found:
        _FOUND_CACHED.add(parallel)
    return found


def _signature():
    f3 = numba.types.float64[:, :, ::1]
    f2 = numba.types.float64[:, ::1]
    f1 = numba.types.float64[::1]
    b2 = numba.types.boolean[:, ::1]
    return (f2, f2, f1, f3, f2, f1, f2, f3, b2)


def warmup(parallel: bool = False) -> float:
    """Compile (or load from the cache) the closed-loop kernel; returns the seconds it took."""
    t0 = time.perf_counter()
    model = puma560()
    tab = extract_tables(model)
    X = np.ones((1, 2 * model.nv))
    par = np.zeros(N_PAR)
    par[P_DT], par[P_TF], par[P_EPS], par[P_QMAX], par[P_PENALTY], par[P_NSAMP], par[P_SUB] = 0.01, 1, 0.05, 10, 1, 0, 1
    jp = np.zeros((model.nv, N_JPAR))
    iae, div = np.empty((1, 1, model.nv)), np.empty((1, 1), dtype=bool)
    fn = _closed_loop_parallel if parallel else _closed_loop_serial
    with _slp_vectorize():
        fn(X, tab.joints, tab.gravity, tab.joints[None].copy(), tab.gravity[None].copy(), par, jp, iae, div)
    return time.perf_counter() - t0
