"""What a control engineer checks of a tuned controller, for the validity check's front.

Each function takes a scenario and a batch of gains (N, 2n) and measures one property, per point
and joint, with the verdict left to :func:`puma_bench.checks.validity.check_validity`:

* :func:`unsaturated_divergence`: does the loop diverge without torque saturation (and rate limit)?
  A nominally unstable loop can track while the drive's limits hold it in a bounded limit cycle.
* :func:`settling`: after the motion, held at q_f: how far the error still moves in the last
  ``tail`` seconds of a ``hold`` after the motion (max |e(t) - e(t_end)|, rad), against how far it
  moves over the whole hold, and how often it changes direction (sign changes of the error's
  velocity). A decaying error moves less and less; a limit cycle keeps moving as much.
* :func:`loop_radius`: the nominal sampled loop's spectral radius per joint, the worst over the
  inertia ratios of the scenario's plant variants along its trajectory (>= 1: unstable).
* :func:`margin_sweep`: the best worst-case IAE each joint reaches on the face u = 1 of the stable
  space (its stiffest loops) for other values of the Ms bound: how the IAE optimum moves with the
  margin.

All of them simulate with the scenario's own plant variants: a point passes only if it passes on
every variant.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from puma_bench.model.scenario import Scenario, inertia_ratios
from puma_bench.model.stability import spectral_radius
from puma_bench.model.stable_gains import Margins, decode, gain_space
from puma_bench.problem.problem import evaluate, simulate


def alpha_range(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(n,) smallest and largest controller / plant joint-inertia ratio over the plant variants and
    the trajectory's samples."""
    r = np.array([inertia_ratios(sc.controller_model, p, sc.reference, sc.dt) for p in sc.plant_models])
    return r.min((0, 1)), r.max((0, 1))


def loop_radius(sc: Scenario, G: np.ndarray, n_alpha: int = 17) -> np.ndarray | None:
    """(N, n) the nominal loop's spectral radius per joint, the largest over ``n_alpha`` inertia
    ratios of :func:`alpha_range`; None for a continuous-time controller (no sampled loop)."""
    if sc.control != "zoh":
        return None
    n = sc.n_joints
    lo, hi = alpha_range(sc)
    al = lo[:, None] + np.linspace(0.0, 1.0, n_alpha) * (hi - lo)[:, None]     # (n, A)
    kp, kd = G[:, :n, None] * al, G[:, n:, None] * al
    return spectral_radius(kp, kd, sc.dt, sc.delay_periods, sc.velocity).max(-1)


def unsaturated_divergence(sc: Scenario, G: np.ndarray) -> np.ndarray:
    """(N,) bool: diverges with torque saturation and the torque-rate limit switched off."""
    free = dataclasses.replace(sc, torque_limit=None, torque_rate_limit=None)
    return evaluate(G, free, return_diverged=True, allow_out_of_bounds=True)[1]


def settling(sc: Scenario, G: np.ndarray, hold: float, tail: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """((N, n) rad, (N, n) rad, (N, n) int): per point and joint, max |e(t) - e(t_end)| over the
    last ``tail`` seconds of a ``hold`` (s) after the motion, the same over the whole hold, and the
    sign changes of the error's velocity in the tail; the worst over the plant variants (each
    simulated on the reference path, recorded). The window is the scenario's, lengthened to the
    motion plus ``hold`` where it is shorter."""
    n_samples = max(sc.n_samples, int(round((sc.reference.duration + hold) / sc.dt)))
    k_tail = int(round(tail / sc.dt))
    k_hold = int(round(hold / sc.dt))
    drift = np.zeros((len(G), sc.n_joints))
    swing = np.zeros((len(G), sc.n_joints))
    turns = np.zeros((len(G), sc.n_joints), dtype=int)
    for p in sc.plant_models:
        one = dataclasses.replace(sc, plant_models=(p,), n_samples=n_samples)
        res = simulate(G, one, evaluator="pinocchio", record=True, allow_out_of_bounds=True)
        e_hold = (res.q_des - res.q)[-k_hold - 1:]               # (k_hold + 1, N, n)
        e = e_hold[-k_tail - 1:]
        drift = np.maximum(drift, np.abs(e - e[-1]).max(0))
        swing = np.maximum(swing, np.abs(e_hold - e[-1]).max(0))
        de = np.diff(e, axis=0)
        turns = np.maximum(turns, (np.sign(de[1:]) * np.sign(de[:-1]) < 0).sum(0))
        drift[res.diverged] = swing[res.diverged] = np.inf
    return drift, swing, turns


def margin_sweep(sc: Scenario, ms_values, n_grid: int = 21) -> list[dict]:
    """Per Ms bound: the best worst-case IAE of each joint on the face u = 1 of that bound's stable
    space (v on an ``n_grid`` grid, all joints alike), with the settling requirement of ``sc``.
    Empty for a scenario without a stable space."""
    if sc.space is None:
        return []
    n = sc.n_joints
    rho_max = sc.space.margins.rho_max
    lo, hi = sc.space.alphas[:, 0], sc.space.alphas[:, -1]
    U = np.hstack([np.ones((n_grid, n)), np.repeat(np.linspace(0.0, 1.0, n_grid)[:, None], n, 1)])
    rows = []
    for ms in ms_values:
        try:
            space = gain_space(Margins(sc.dt, sc.delay_periods, sc.velocity, float(ms), rho_max), lo, hi)
        except ValueError as err:       # a bound no gains meet over the whole payload range
            rows.append({"ms_max": float(ms), **{f"IAE_{j + 1}": "-" for j in range(n)},
                         **{f"kp_{j + 1}": "-" for j in range(n)}, "note": str(err)})
            continue
        G = decode(space, U)
        F = evaluate(G, sc, allow_out_of_bounds=True)
        best = F.argmin(0)
        rows.append({"ms_max": float(ms), **{f"IAE_{j + 1}": float(F[best[j], j]) for j in range(n)},
                     **{f"kp_{j + 1}": float(G[best[j], j]) for j in range(n)}, "note": ""})
    return rows
