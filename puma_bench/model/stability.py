"""Stability region of the nominal sampled-data loop, and the gain box derived from it.

With a perfect model the computed-torque law turns every joint into a double integrator driven by
the commanded acceleration, so the nominal loop is, per joint and identical for all joints,

    e'' = -(kp e_m + kd v_m)   applied through a zero-order hold of period T, ``delay`` periods late,

where e_m, v_m are the error and velocity the controller measured at the sample. Discretising the
double integrator exactly (ZOH) gives, with the shift operator z,

    measured velocity:           P(z) = z^d (z - 1)^2 + kp T^2 (z + 1) / 2 + kd T (z - 1)
    backward-difference velocity: P(z) = z^(d+1) (z - 1)^2 + kp T^2 z (z + 1) / 2 + kd T (z^2 - 1) / 2

(v_m = (e_k - e_{k-1}) / T; derivation in the tests, which compare the roots with the eigenvalues of
the augmented state matrix). The loop is stable iff every root lies inside the unit circle.

P is affine in (kp, kd): P = a(z) + kp b(z) + kd c(z). On the boundary of the stability region a root
crosses the unit circle, at z = 1, at z = -1, or as a pair z = exp(+-iw), where Re P = Im P = 0 is a
2 x 2 linear system for (kp, kd): the region's boundary is the curve (kp(w), kd(w)), w in (0, pi),
plus the lines from z = +-1. The gain box is the bounding box of the region (``stability_box``):
kp in [0, kp_max], kd in [0, kd_max]. It depends only on T, the delay and the velocity estimate, so
it is one rule for every robot.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from puma_bench.core.settings import VELOCITY_MODES


def characteristic_polynomial(kp, kd, dt: float, delay_periods: int, velocity: str) -> np.ndarray:
    """Coefficients (highest power first) of P(z) for gains kp (1/s^2), kd (1/s); shape (..., degree + 1)."""
    a, b, c = _affine_parts(dt, delay_periods, velocity)
    kp = np.asarray(kp, dtype=float)[..., None]
    kd = np.asarray(kd, dtype=float)[..., None]
    return a + kp * b + kd * c


def _affine_parts(dt: float, delay_periods: int, velocity: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """P = a + kp b + kd c as coefficient arrays of equal length (highest power first)."""
    if velocity not in VELOCITY_MODES:
        raise ValueError(f"velocity must be one of {VELOCITY_MODES}, got {velocity!r}")
    d = int(delay_periods)
    T = float(dt)
    P = np.polynomial.polynomial
    one = np.array([1.0])
    z = np.array([0.0, 1.0])                       # low-to-high coefficients
    zm1_sq = P.polypow(np.array([-1.0, 1.0]), 2)   # (z - 1)^2
    if velocity == "measured":
        a = P.polymul(P.polypow(z, d) if d else one, zm1_sq)
        b = 0.5 * T * T * np.array([1.0, 1.0])     # T^2 (z + 1) / 2
        c = T * np.array([-1.0, 1.0])              # T (z - 1)
    else:
        a = P.polymul(P.polypow(z, d + 1), zm1_sq)
        b = 0.5 * T * T * np.array([0.0, 1.0, 1.0])  # T^2 z (z + 1) / 2
        c = 0.5 * T * np.array([-1.0, 0.0, 1.0])     # T (z^2 - 1) / 2
    m = max(len(a), len(b), len(c))
    pad = [np.pad(x, (0, m - len(x)))[::-1] for x in (a, b, c)]  # high-to-low, same length
    return pad[0], pad[1], pad[2]


def spectral_radius(kp, kd, dt: float, delay_periods: int, velocity: str) -> np.ndarray:
    """Largest root modulus of P(z) for each (kp, kd) (broadcast); < 1 means stable."""
    coeffs = characteristic_polynomial(kp, kd, dt, delay_periods, velocity)
    shape = coeffs.shape[:-1]
    coeffs = coeffs.reshape(-1, coeffs.shape[-1])
    lead = coeffs[:, 0:1]
    deg = coeffs.shape[1] - 1
    comp = np.zeros((coeffs.shape[0], deg, deg))   # companion matrices, batched
    comp[:, 0, :] = -coeffs[:, 1:] / lead
    comp[:, np.arange(1, deg), np.arange(deg - 1)] = 1.0
    return np.abs(np.linalg.eigvals(comp)).max(axis=1).reshape(shape)


def is_stable(kp, kd, dt: float, delay_periods: int, velocity: str) -> np.ndarray:
    """True where the nominal sampled-data loop with gains (kp, kd) is asymptotically stable."""
    return spectral_radius(kp, kd, dt, delay_periods, velocity) < 1.0


def boundary_curve(dt: float, delay_periods: int, velocity: str, n: int = 20001) -> np.ndarray:
    """Points (kp, kd) where a complex root pair lies on the unit circle, w in (0, pi): shape (n, 2)."""
    a, b, c = _affine_parts(dt, delay_periods, velocity)
    w = np.linspace(0.0, np.pi, n + 2)[1:-1]
    z = np.exp(1j * w)
    A, B, C = (np.polyval(p, z) for p in (a, b, c))
    det = B.real * C.imag - B.imag * C.real
    with np.errstate(divide="ignore", invalid="ignore"):
        kp = (-A.real * C.imag + A.imag * C.real) / det
        kd = (-B.real * A.imag + B.imag * A.real) / det
    return np.column_stack([kp, kd])


@cache
def stability_box(dt: float, delay_periods: int, velocity: str) -> tuple[float, float]:
    """Bounding box of the stability region in kp >= 0, kd >= 0: (kp_max in 1/s^2, kd_max in 1/s).

    The extremes lie on the region's boundary: on the complex-pair curve, or on the z = -1 line
    (kd constant, where b(-1) = 0), rounded down to 3 significant digits at the end so the box
    is a clean number that is still inside the bounding box. A boundary point counts if stable
    points lie next to it (a relative step of 1e-6 in one of eight directions).
    """
    pts = boundary_curve(dt, delay_periods, velocity)
    a, b, c = _affine_parts(dt, delay_periods, velocity)
    cb, cc, ca = np.polyval(b, -1.0), np.polyval(c, -1.0), np.polyval(a, -1.0)
    if abs(cb) < 1e-15 and abs(cc) > 0:            # z = -1 root: kd = -a(-1) / c(-1), any kp
        kd_line = -ca / cc
        if kd_line > 0:
            kp_span = np.nanmax(np.where(np.isfinite(pts[:, 0]), pts[:, 0], np.nan))
            kps = np.linspace(0.0, max(kp_span, 1.0), 2001)
            pts = np.vstack([pts, np.column_stack([kps, np.full_like(kps, kd_line)])])
    pts = pts[np.isfinite(pts).all(1) & (pts >= 0).all(1)]
    kp_max = _extreme(pts, 0, dt, delay_periods, velocity)
    kd_max = _extreme(pts, 1, dt, delay_periods, velocity)
    return _round_down(kp_max), _round_down(kd_max)


def _extreme(pts: np.ndarray, axis: int, dt: float, delay_periods: int, velocity: str) -> float:
    """Largest coordinate ``axis`` among boundary points that have stable points next to them."""
    order = np.argsort(-pts[:, axis])
    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    for start in range(0, len(order), 256):       # in descending order, 256 candidates at a time
        cand = pts[order[start:start + 256]]
        step = 1e-6 * np.maximum(np.abs(cand), 1.0)
        near = np.zeros(len(cand), dtype=bool)
        for da, db in zip(np.cos(ang), np.sin(ang)):
            kp, kd = cand[:, 0] + da * step[:, 0], cand[:, 1] + db * step[:, 1]
            near |= (kp >= 0) & (kd >= 0) & is_stable(np.abs(kp), np.abs(kd), dt, delay_periods, velocity)
        if near.any():
            return float(cand[np.argmax(near), axis])
    raise ValueError(f"no stable gains for dt={dt}, delay_periods={delay_periods}, velocity={velocity!r}")


def _round_down(x: float, digits: int = 3) -> float:
    e = np.floor(np.log10(x)) - (digits - 1)
    return round(float(np.floor(x / 10.0**e) * 10.0**e), 9)
