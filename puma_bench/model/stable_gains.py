"""The stable gain space: the (kp, kd) pairs of each joint whose nominal sampled loop is stable with
margin for every inertia ratio the payload range gives, and a one-to-one map of the unit square onto it.

Region. Per joint the nominal loop is P(z) = a(z) + alpha (kp b(z) + kd c(z)) (:mod:`.stability`: the
feedback-linearised double integrator, ZOH at dt, the computation delay, the velocity estimate; alpha
= the controller model's over the plant's joint inertia). A pair (kp, kd) is admissible when, for
every alpha of the joint's range [alpha_min, alpha_max]:

* the maximum sensitivity Ms = max_w |S(e^{iwT})|, S = a / P, is at most ``ms_max`` (a robustness
  margin: 1 / Ms is the shortest distance of the Nyquist curve to -1, so the gain margin is at least
  Ms / (Ms - 1) and the phase margin at least 2 arcsin(1 / (2 Ms)); Astrom & Hagglund);
* every closed-loop root lies within radius ``rho_max`` (settling: the slowest mode decays to the
  settling tolerance within the settling time, rho_max = tolerance^(dt / settling_time)).

Map. For fixed kd the admissible kp form one interval [kp_lo(kd), kp_hi(kd)] (checked when the region
is built), and kd ranges over [kd_min, kd_max]. The unit square maps onto the region as

    kd = kd_min + v (kd_max - kd_min),      kp = kp_lo(kd) + u (kp_hi(kd) - kp_lo(kd)),

continuous, and one to one wherever the interval has width (at kd_min and kd_max it closes to a
point). The faces of the square are the region's boundary, the margins: no bound we chose. (Slicing
along kd rather than kp: IAE falls with stiffness, so its minimiser is the region's largest kp, which
this map puts inside the face u = 1; slicing along kp would make that point a whole collapsed face.)

How it is computed. The region at alpha = 1 (the *base*) depends only on dt, the delay, the velocity
estimate and the two margins, and it scales: (kp, kd) is admissible at alpha iff (alpha kp, alpha kd)
is at alpha = 1. The base's interval ends are computed once per process on a grid of kd, in closed
form per frequency (:func:`base_region`), and interpolated linearly between grid points; a joint's
interval is the intersection over ``ALPHAS`` inertia ratios. Ms is the maximum over a fixed frequency
grid of ``FREQUENCIES`` points; the tests check decoded gains against a grid 8 times finer, 41
ratios and the roots.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from puma_bench.core.disk_cache import cached_arrays

from . import stability
from .stability import _affine_parts, spectral_radius

FREQUENCIES = 1024      # frequency grid (normalised w T in (0, pi]) on which Ms is evaluated
BASE_POINTS = 2049      # kd grid of the base region's interval ends
ALPHAS = 33             # inertia ratios per joint range (uniform, ends included) in the intersection
_ROUNDS = 4             # 64-fold narrowing rounds for the kd range's ends (64^4 of the coarse step)


def frequency_grid(n: int = FREQUENCIES) -> np.ndarray:
    """Normalised frequencies w T in (0, pi]: log-spaced below 0.3 rad, uniform above."""
    lo = int(0.3 * n)
    return np.concatenate([np.geomspace(1e-4, 0.3, lo, endpoint=False), np.linspace(0.3, np.pi, n - lo)])


def max_sensitivity(kp, kd, dt: float, delay_periods: int, velocity: str, n_freq: int = FREQUENCIES) -> np.ndarray:
    """Ms = max over the frequency grid of |a / P| on the unit circle for each (kp, kd) (broadcast);
    inf where P vanishes on the grid."""
    a, b, c = _affine_parts(dt, delay_periods, velocity)
    z = np.exp(1j * frequency_grid(n_freq))
    A, B, C = (np.polyval(p, z) for p in (a, b, c))
    kp = np.asarray(kp, dtype=float)[..., None]
    kd = np.asarray(kd, dtype=float)[..., None]
    with np.errstate(divide="ignore"):
        return (np.abs(A) / np.abs(A + kp * B + kd * C)).max(-1)


@dataclass(frozen=True)
class Margins:
    """The nominal loop (dt s, delay in periods, velocity estimate) and its requirements."""

    dt: float
    delay_periods: int
    velocity: str
    ms_max: float      # maximum sensitivity
    rho_max: float     # largest closed-loop root radius

    def slack(self, kp, kd) -> np.ndarray:
        """<= 0 where (kp, kd) meets both margins at alpha = 1: max(Ms / ms_max, rho / rho_max) - 1."""
        kp, kd = np.broadcast_arrays(np.asarray(kp, float), np.asarray(kd, float))
        A, B, C = _circle(self, 1.0)
        x, y = kp[..., None], kd[..., None]
        # |P|^2 in real arithmetic (the hot loop of building the region)
        p2 = (A.real + x * B.real + y * C.real) ** 2 + (A.imag + x * B.imag + y * C.imag) ** 2
        with np.errstate(divide="ignore"):
            ms = np.sqrt((np.abs(A) ** 2 / p2).max(-1))
        rho = spectral_radius(kp, kd, self.dt, self.delay_periods, self.velocity)
        return np.maximum(ms / self.ms_max, rho / self.rho_max) - 1.0


@cache
def _circle(m: Margins, radius: float):
    """a, b, c of P = a + kp b + kd c at z = radius e^{iw} on the frequency grid."""
    a, b, c = _affine_parts(m.dt, m.delay_periods, m.velocity)
    z = radius * np.exp(1j * frequency_grid())
    return tuple(np.polyval(p, z) for p in (a, b, c))


@dataclass(frozen=True)
class BaseRegion:
    """The admissible region at alpha = 1: kp in [lo(kd), hi(kd)] for kd on ``kd`` (a uniform grid
    from kd_min to kd_max, where the interval closes to a point)."""

    kd: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    def interval(self, kd) -> tuple[np.ndarray, np.ndarray]:
        """kp interval at ``kd`` (any shape); (inf, -inf) outside [kd_min, kd_max]."""
        kd = np.asarray(kd, dtype=float)
        inside = (kd >= self.kd[0]) & (kd <= self.kd[-1])
        return (np.where(inside, np.interp(kd, self.kd, self.lo), np.inf),
                np.where(inside, np.interp(kd, self.kd, self.hi), -np.inf))


@cache
def base_region(margins: Margins) -> BaseRegion:
    """The base region of ``margins``: once per process, and kept on disk for the next ones
    (:mod:`puma_bench.core.disk_cache`, keyed by the margins, the grids and this module's and
    :mod:`.stability`'s source: the same bits as computed)."""
    key = {"margins": dataclasses.asdict(margins), "base_points": BASE_POINTS, "frequencies": FREQUENCIES,
           "rounds": _ROUNDS}
    a = cached_arrays("base_region", key, (Path(__file__), Path(stability.__file__)),
                      lambda: dataclasses.asdict(_compute_base_region(margins)))
    return BaseRegion(a["kd"], a["lo"], a["hi"])


def _compute_base_region(margins: Margins) -> BaseRegion:
    """The base region of ``margins``.

    For each kd of the grid, from an admissible kp* (the least slack), the interval's ends are the
    nearest kp below and above kp* where a margin becomes active, in closed form per frequency w of
    the grid: Ms reaches ms_max where |A + kp B| = |a| / ms_max (A = a + kd c at z = e^{iw}), a
    quadratic in kp; a root reaches radius rho_max where P(rho e^{iw}) = 0, i.e. kp = -A B* / |B|^2
    where that is real (at w = 0 and pi exactly, elsewhere at the sign changes of Im(A B*) between
    grid points, refined linearly)."""
    kp_best, kd_lo, kd_hi = _kd_range(margins)
    kd = np.linspace(kd_lo, kd_hi, BASE_POINTS)
    inner = kp_best(kd)
    bad = margins.slack(inner, kd) > 0            # near the range's ends the interpolation may miss
    inner[bad] = _least_slack_kp(margins, kd[bad], inner[bad])
    bad = margins.slack(inner, kd) > 0
    bad[[0, -1]] = False
    if bad.any():
        raise ValueError(f"no admissible kp found at kd = {kd[bad][:3]} for {margins}")
    lo_s, hi_s = _ms_interval(margins, kd, inner)
    lo_r, hi_r = _rho_interval(margins, kd, inner)
    lo, hi = np.maximum(lo_s, lo_r), np.minimum(hi_s, hi_r)
    lo[[0, -1]] = hi[[0, -1]] = inner[[0, -1]]     # the interval closes at the ends of the kd range
    return BaseRegion(kd, np.minimum(lo, inner), np.maximum(hi, inner))


def _ms_interval(m: Margins, kd: np.ndarray, inner: np.ndarray):
    """The kp interval around ``inner`` where Ms <= ms_max, per kd (closed form per frequency)."""
    a, b, c = _circle(m, 1.0)
    A = a + kd[:, None] * c
    bb = np.abs(b) ** 2
    p = (A * b.conj()).real / bb                   # |A + kp B|^2 = bb (kp^2 + 2 p kp + q)
    q = (np.abs(A) ** 2 - (np.abs(a) / m.ms_max) ** 2) / bb
    disc = p * p - q
    real = disc > 0
    r = np.sqrt(np.where(real, disc, 0.0))
    k1, k2 = -p - r, -p + r                        # Ms > ms_max for k1 < kp < k2
    lo = np.where(real & (k2 <= inner[:, None]), k2, -np.inf).max(1)
    hi = np.where(real & (k1 >= inner[:, None]), k1, np.inf).min(1)
    return lo, hi


def _rho_interval(m: Margins, kd: np.ndarray, inner: np.ndarray):
    """The kp interval around ``inner`` where every root lies within rho_max, per kd."""
    a, b, c = _circle(m, m.rho_max)
    g = (a + kd[:, None] * c) * b.conj()
    kp_at = -g.real / np.abs(b) ** 2
    im = g.imag
    flip = np.sign(im[:, :-1]) * np.sign(im[:, 1:]) < 0
    t = np.where(flip, im[:, :-1] / np.where(flip, im[:, :-1] - im[:, 1:], 1.0), 0.0)
    cand = [np.where(flip, kp_at[:, :-1] + t * (kp_at[:, 1:] - kp_at[:, :-1]), np.nan)]
    pa, pb, pc = _affine_parts(m.dt, m.delay_periods, m.velocity)
    for zr in (m.rho_max, -m.rho_max):             # a real root at +-rho: P linear in kp there
        bz = np.polyval(pb, zr)
        if bz != 0:
            cand.append((-(np.polyval(pa, zr) + kd * np.polyval(pc, zr)) / bz)[:, None])
    cand = np.concatenate(cand, 1)
    lo = np.where(cand <= inner[:, None], cand, -np.inf)
    hi = np.where(cand >= inner[:, None], cand, np.inf)
    return np.nan_to_num(lo, nan=-np.inf).max(1), np.nan_to_num(hi, nan=np.inf).min(1)


def _least_slack_kp(m: Margins, kd: np.ndarray, guess: np.ndarray, steps: int = 25) -> np.ndarray:
    """The kp of least slack for each kd: golden-section search on [guess / 3, 3 guess] in log kp
    (``steps``: the bracket to 0.618^steps of itself; 25 (6e-6) is enough to land inside the region,
    the ends of the kd range, where the kp interval closes, need more)."""
    a, b = np.log(guess / 3), np.log(guess * 3)
    g = (np.sqrt(5) - 1) / 2
    for _ in range(steps):
        c, d = b - g * (b - a), a + g * (b - a)
        left = m.slack(np.exp(c), kd) < m.slack(np.exp(d), kd)
        a, b = np.where(left, a, c), np.where(left, d, b)
    return np.exp(0.5 * (a + b))


def _kd_range(m: Margins):
    """(the least-slack kp as a function of kd, kd_min, kd_max): a coarse grid, the least-slack kp on
    65 kd of the feasible range, and the range's ends narrowed on the least slack."""
    kp = np.geomspace(1e-2, 4.0 / m.dt ** 2, 80)
    kd = np.geomspace(1e-3, 4.0 / m.dt, 80)
    S = m.slack(kp[None, :], kd[:, None])
    feasible = (S <= 0).any(1)
    if not feasible.any():
        raise ValueError(f"no gains meet the margins {m}")
    i = np.flatnonzero(feasible)
    # a coarse kp grid can miss the region's thin ends: the fine search reaches twice beyond them
    kd_c = np.geomspace(kd[i[0]] / 2, kd[i[-1]] * 2, 65)
    guess = np.exp(np.interp(np.log(kd_c), np.log(kd), np.log(kp[np.argmin(S, 1)])))
    best = _least_slack_kp(m, kd_c, guess)
    j = np.flatnonzero(m.slack(best, kd_c) <= 0)
    if not len(j):
        raise ValueError(f"no gains meet the margins {m}")

    def kp_best(x):   # from the feasible points only: beyond the range's ends it stays at the end's value
        return np.exp(np.interp(np.log(x), np.log(kd_c[j]), np.log(best[j])))

    lo_b = np.array([kd_c[j[0]] / 1.5, kd_c[j[0]]])          # [outside, inside]
    hi_b = np.array([kd_c[j[-1]], kd_c[j[-1]] * 1.5])        # [inside, outside]
    rounds = 0
    while rounds < _ROUNDS:
        x = np.concatenate([np.geomspace(*lo_b, 64), np.geomspace(*hi_b, 64)])
        ok = m.slack(_least_slack_kp(m, x, kp_best(x), steps=60), x) <= 0
        lo_ok, hi_ok = ok[:64], ok[64:]
        if lo_ok[0] or hi_ok[-1]:       # an "outside" end was inside: widen that bracket, start again
            lo_b = lo_b / 1.5 if lo_ok[0] else lo_b
            hi_b = hi_b * 1.5 if hi_ok[-1] else hi_b
            rounds = 0
            continue
        k = np.flatnonzero(lo_ok)
        lo_b = x[[k[0] - 1, k[0]]] if len(k) else lo_b
        k = np.flatnonzero(hi_ok)
        hi_b = x[64:][[k[-1], k[-1] + 1]] if len(k) else hi_b
        rounds += 1
    return kp_best, lo_b[1], hi_b[0]


@dataclass(frozen=True)
class GainSpace:
    """Each joint's admissible (kp, kd) region and the map of the unit square onto it.

    margins: the loop and its requirements; base: its region at alpha = 1.
    alphas: (n, ALPHAS) the inertia ratios each joint must meet the margins for.
    kd_min, kd_max: (n,) 1/s, the range of kd.
    """

    margins: Margins
    base: BaseRegion
    alphas: np.ndarray
    kd_min: np.ndarray
    kd_max: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.kd_min)


def kp_interval(space: GainSpace, kd) -> tuple[np.ndarray, np.ndarray]:
    """The admissible kp interval (1/s^2) of each (..., n) kd: the intersection over each joint's
    inertia ratios of [lo(a kd) / a, hi(a kd) / a]; empty (lo > hi) outside the space."""
    alphas = space.alphas
    lo, hi = space.base.interval(np.asarray(kd, float)[..., None] * alphas)
    return (lo / alphas).max(-1), (hi / alphas).min(-1)


def gain_space(margins: Margins, alpha_min, alpha_max) -> GainSpace:
    """The gain space of joints whose inertia ratio lies in [alpha_min_j, alpha_max_j] (each (n,))."""
    base = base_region(margins)
    lo_a, hi_a = np.asarray(alpha_min, float), np.asarray(alpha_max, float)
    alphas = lo_a[:, None] + np.linspace(0.0, 1.0, ALPHAS) * (hi_a - lo_a)[:, None]
    space = GainSpace(margins, base, alphas, np.zeros(len(alphas)), np.zeros(len(alphas)))
    grid = np.linspace(base.kd[0] / alphas.max(), base.kd[-1] / alphas.min(), 8193)
    lo, hi = kp_interval(space, np.repeat(grid[:, None], len(alphas), 1))
    ok = hi >= lo                                           # (grid, n)
    ends = []
    for j in range(len(alphas)):
        k = np.flatnonzero(ok[:, j])
        if not len(k):
            raise ValueError(f"joint {j + 1}: no gains meet the margins for an inertia ratio in "
                             f"[{lo_a[j]:.3g}, {hi_a[j]:.3g}]")
        ends.append([_edge(space, j, grid[k[0]], grid[max(k[0] - 1, 0)]),
                     _edge(space, j, grid[k[-1]], grid[min(k[-1] + 1, len(grid) - 1)])])
    ends = np.array(ends)
    return GainSpace(margins, base, alphas, ends[:, 0], ends[:, 1])


def _edge(space: GainSpace, j: int, inside: float, outside: float) -> float:
    """The end of joint j's kd range between ``inside`` (interval not empty) and ``outside``."""
    n = space.n_joints
    for _ in range(60):
        mid = 0.5 * (inside + outside)
        lo, hi = kp_interval(space, np.full((1, n), mid))
        inside, outside = (mid, outside) if hi[0, j] >= lo[0, j] else (inside, mid)
    return float(inside)


def decode(space: GainSpace, U) -> np.ndarray:
    """(N, 2n) unit-square coordinates [u_1..u_n, v_1..v_n] -> gains [kp_1..kp_n, kd_1..kd_n]."""
    U = np.asarray(U, dtype=float)
    n = space.n_joints
    kd = np.clip(space.kd_min + U[:, n:] * (space.kd_max - space.kd_min), space.kd_min, space.kd_max)
    lo, hi = kp_interval(space, kd)
    hi = np.maximum(hi, lo)          # at the range's two ends the interval is a point
    return np.hstack([lo + U[:, :n] * (hi - lo), kd])


def encode(space: GainSpace, G) -> np.ndarray:
    """Gains -> unit-square coordinates, the inverse of :func:`decode`: outside [0, 1] (or NaN) for
    gains outside the space."""
    G = np.asarray(G, dtype=float)
    n = space.n_joints
    kp, kd = G[:, :n], G[:, n:]
    v = (kd - space.kd_min) / (space.kd_max - space.kd_min)
    lo, hi = kp_interval(space, kd)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(hi > lo, (kp - lo) / (hi - lo), np.where(np.isclose(kp, lo, rtol=1e-12), 0.0, np.nan))
    return np.hstack([u, v])


def contains(space: GainSpace, G, tol: float = 1e-9) -> np.ndarray:
    """(N,) True where every joint's (kp, kd) lies in the space."""
    U = encode(space, G)
    return np.all((U >= -tol) & (U <= 1 + tol), axis=1)


def bounding_box(space: GainSpace, n_grid: int = 4097) -> tuple[np.ndarray, np.ndarray]:
    """(2n,) lower and upper corners [kp.., kd..] of the box around the space (on a kd grid)."""
    t = np.linspace(0.0, 1.0, n_grid)[:, None]
    lo, hi = kp_interval(space, space.kd_min + t * (space.kd_max - space.kd_min))
    return np.r_[lo.min(0), space.kd_min], np.r_[np.maximum(hi, lo).max(0), space.kd_max]
