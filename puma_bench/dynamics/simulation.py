"""Closed-loop simulation of computed-torque control, batched over a population, with Pinocchio.

Pure functions of a :class:`~puma_bench.model.scenario.Scenario` and an (N, 2n) array of gains
[kp_1..kp_n, kd_1..kd_n]. The whole population advances together: each integrator stage is one
``rneaInParallel`` (the controller's model: tau = M(q) tau' + h(q, qd), eq. 6-7) and one
``abaInParallel`` (the plant's forward dynamics, eq. 2) over all N individuals.

The digital controller (``control: zoh``) samples the arm every ``dt``: it measures the angle
(quantised to ``encoder_resolution`` if that is > 0) and the velocity (``measured``, or the
backward difference of the measured angle), computes the torque, and applies it through a
zero-order hold ``delay_periods`` periods later (the computation delay of a real controller).
A drive with a torque-rate limit (``torque_rate_limit``, N m/s) moves the torque it applies by at
most limit x dt from one period to the next. Before t = 0 the arm rests at q(0), and the hold
buffer and the applied torque are the torque computed there.

This is the reference path; :mod:`puma_bench.dynamics.kernel` is the fast compiled one (same results). The
closed loop is defined once, here (:func:`closed_loop`); what it needs of the rigid-body dynamics
(RNEA of the controller's model, ABA of the plant) comes from a dynamics provider:
:class:`BatchedDynamics` (Pinocchio's ``rneaInParallel``/``abaInParallel`` over the population)
or :class:`RowDynamics` (``pin.rnea``/``pin.aba`` one individual at a time: the naive baseline of
``python -m puma_bench.bench``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from puma_bench.model.scenario import Scenario


@dataclass(frozen=True)
class SimResult:
    """Outcome of a batch of closed-loop runs.

    iae: (N, n) rad, sum over samples k = 1..l of |q_des_j(t_k) - q_j(t_k)| (eq. 8-9); the penalty
        for every joint of a diverged individual.
    diverged: (N,) bool, the state left the finite box |q| <= q_max.
    With several plant variants (``scenario.plant_models``) iae is the worst case, the maximum over
    the variants, and diverged is true if any variant diverged; each variant's in ``iae_variants``.
    The trajectories are present only with ``record=True``: t (T+1,) s; q, v, q_des, v_des
    (T+1, N, n) rad, rad/s at t_0..t_T; tau (T, N, n) N m, the torque commanded over each period
    (after saturation; for continuous control, the value at the period's start).
    """

    iae: np.ndarray
    diverged: np.ndarray
    t: np.ndarray | None = None
    q: np.ndarray | None = None
    v: np.ndarray | None = None
    q_des: np.ndarray | None = None
    v_des: np.ndarray | None = None
    tau: np.ndarray | None = None
    iae_variants: np.ndarray | None = None       # (V, N, n) rad per plant variant (iae is their maximum)
    diverged_variants: np.ndarray | None = None  # (V, N) bool (diverged is their "any")


def friction_torque(scenario: Scenario, v: np.ndarray) -> np.ndarray:
    """Plant joint friction (N m, link side) at joint velocities ``v`` (rad/s), smoothed Coulomb.

    tau_f = -(B v + a tanh(v/eps) + b tanh(v/eps)^2), a = (Tc+ - Tc-)/2, b = (Tc+ + Tc-)/2.
    """
    fr = scenario.friction
    if fr is None:
        return np.zeros_like(v)
    s = np.tanh(v / scenario.coulomb_smoothing)
    a = 0.5 * (fr.coulomb_pos - fr.coulomb_neg)
    b = 0.5 * (fr.coulomb_pos + fr.coulomb_neg)
    return -(fr.viscous * v + a * s + b * s * s)


def initial_state(scenario: Scenario, n_individuals: int) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions (rad) and velocities (rad/s) at t = 0, each (N, n); at rest."""
    n = scenario.n_joints
    q0 = scenario.reference.q_initial if scenario.initial_state == "trajectory" else np.zeros(n)
    return np.tile(q0, (n_individuals, 1)), np.zeros((n_individuals, n))


def split_gains(X: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2n) gains -> kp (N, n) in 1/s^2 and kd (N, n) in 1/s."""
    return X[:, :n], X[:, n:]


def rk4_step(accel, t: float, q: np.ndarray, v: np.ndarray, h: float, tau_held):
    """One classical RK4 step of q' = v, v' = accel(t, q, v, tau_held) over h seconds."""
    k1v = accel(t, q, v, tau_held)
    k1q = v
    k2q = v + 0.5 * h * k1v
    k2v = accel(t + 0.5 * h, q + 0.5 * h * k1q, k2q, tau_held)
    k3q = v + 0.5 * h * k2v
    k3v = accel(t + 0.5 * h, q + 0.5 * h * k2q, k3q, tau_held)
    k4q = v + h * k3v
    k4v = accel(t + h, q + h * k3q, k4q, tau_held)
    return q + (h / 6.0) * (k1q + 2 * k2q + 2 * k3q + k4q), v + (h / 6.0) * (k1v + 2 * k2v + 2 * k3v + k4v)


class BatchedDynamics:
    """Pinocchio model pools for one batched run (built once per call, not per step)."""

    def __init__(self, scenario: Scenario, num_threads: int = 1, plant: int = 0):
        self.threads = num_threads
        self.ctrl = pin.ModelPool(scenario.controller_model, num_threads)
        self.plant = pin.ModelPool(scenario.plant_models[plant], num_threads)

    def rnea(self, q, v, a):
        """Controller-model torques (N, n), N m, for positions, velocities, accelerations (N, n)."""
        return pin.rneaInParallel(self.threads, self.ctrl, q.T, v.T, a.T).T

    def aba(self, q, v, tau):
        """Plant accelerations (N, n), rad/s^2, for positions, velocities and torques (N, n)."""
        return pin.abaInParallel(self.threads, self.plant, q.T, v.T, tau.T).T


class RowDynamics:
    """``pin.rnea`` / ``pin.aba`` row by row in Python: the unbatched baseline (same results)."""

    def __init__(self, scenario: Scenario, num_threads: int = 1, plant: int = 0):
        self.cm, self.pm = scenario.controller_model, scenario.plant_models[plant]
        self.cd, self.pd = self.cm.createData(), self.pm.createData()

    def rnea(self, q, v, a):
        return np.array([pin.rnea(self.cm, self.cd, *row) for row in zip(q, v, a)])

    def aba(self, q, v, tau):
        return np.array([pin.aba(self.pm, self.pd, *row) for row in zip(q, v, tau)])


def measure(scenario: Scenario, q: np.ndarray, v: np.ndarray, q_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What the digital controller measures at a sample: angle (rad; quantised to the encoder's
    resolution, rounding half up) and velocity (rad/s; the true one, or the backward difference
    of the measured angle against the previous sample's ``q_prev``)."""
    res = scenario.encoder_resolution
    qm = q if res == 0 else res * np.floor(q / res + 0.5)
    vm = v if scenario.velocity == "measured" else (qm - q_prev) / scenario.dt
    return qm, vm


def closed_loop(scenario: Scenario, X: np.ndarray, *, record: bool = False, num_threads: int = 1,
                dynamics: type = BatchedDynamics) -> SimResult:
    """Simulate the computed-torque closed loop for every row of ``X`` at once (see module doc).

    ``X`` must already be validated (finite, shape (N, 2n)); see :func:`puma_bench.problem.problem.check_gains`.
    ``dynamics``: the provider class of RNEA/ABA (:class:`BatchedDynamics` or :class:`RowDynamics`).
    Each plant variant is simulated in turn; ``record=True`` records the first (``scenario.plant_model``).
    """
    runs = [_closed_loop(scenario, X, record and v == 0, num_threads, dynamics, v)
            for v in range(len(scenario.plant_models))]
    iae = np.stack([r.iae for r in runs])
    div = np.stack([r.diverged for r in runs])
    return dataclasses.replace(runs[0], iae=iae.max(0), diverged=div.any(0), iae_variants=iae, diverged_variants=div)


def _closed_loop(scenario: Scenario, X: np.ndarray, record: bool, num_threads: int, dynamics: type,
                 plant: int) -> SimResult:
    """:func:`closed_loop` on plant variant ``plant``."""
    sc = scenario
    n, N = sc.n_joints, X.shape[0]
    kp, kd = split_gains(np.asarray(X, dtype=float), n)
    batch = dynamics(sc, num_threads, plant)
    ref = sc.reference
    limit = sc.torque_limit
    h = sc.dt / sc.substeps

    def control(t, q, v):
        qd, vd, ad = ref(t)
        tau = batch.rnea(q, v, ad + kd * (vd - v) + kp * (qd - q))
        return tau if limit is None else np.clip(tau, -limit, limit)

    def accel(t, q, v, tau_held):
        tau = control(t, q, v) if tau_held is None else tau_held
        return batch.aba(q, v, tau + friction_torque(sc, v))

    q, v = initial_state(sc, N)
    digital = sc.control == "zoh"
    if digital:  # at rest at q(0) before the start: the hold buffer holds the torque computed there
        q_meas, _ = measure(sc, q, v, q)
        applied = control(0.0, q_meas, np.zeros_like(v))
        pending = [applied] * sc.delay_periods
        step = None if sc.torque_rate_limit is None else sc.torque_rate_limit * sc.dt
    iae = np.zeros((N, n))
    diverged = np.zeros(N, dtype=bool)
    T = sc.n_samples
    if record:
        times = sc.dt * np.arange(T + 1)
        qs, vs = np.empty((T + 1, N, n)), np.empty((T + 1, N, n))
        taus = np.empty((T, N, n))
        qs[0], vs[0] = q, v
    with np.errstate(all="ignore"):  # diverging individuals overflow; they are caught below
        for k in range(T):
            t0 = k * sc.dt
            tau_held = None
            if digital:
                q_meas, v_meas = measure(sc, q, v, q_meas)
                tau_held = control(t0, q_meas, v_meas)
                if pending:
                    pending.append(tau_held)
                    tau_held = pending.pop(0)
                if step is not None:  # the drive's torque-rate limit
                    tau_held = applied + np.clip(tau_held - applied, -step, step)
                applied = tau_held
            if record:
                taus[k] = tau_held if tau_held is not None else control(t0, q, v)
            for j in range(sc.substeps):
                q, v = rk4_step(accel, t0 + j * h, q, v, h, tau_held)
            tk = (k + 1) * sc.dt
            qd, vd, _ = ref(tk)
            bad = ~(np.isfinite(q).all(1) & np.isfinite(v).all(1) & (np.abs(q) <= sc.q_max).all(1))
            if bad.any():
                diverged |= bad
                q[diverged], v[diverged] = qd, vd  # park diverged rows on a finite state
            iae += np.abs(qd - q)
            if record:
                qs[k + 1], vs[k + 1] = q, v
    iae[diverged] = sc.penalty
    if not record:
        return SimResult(iae, diverged)
    qd, vd, _ = ref(times)
    return SimResult(
        iae, diverged, times, qs, vs,
        np.broadcast_to(qd[:, None, :], qs.shape).copy(), np.broadcast_to(vd[:, None, :], vs.shape).copy(), taus,
    )
