"""The desired joint trajectory: the quintic of the paper's eq. (3)-(5)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Quintic:
    """q(t) = qi + r(t/tf) (qf - qi), r(s) = 10 s^3 - 15 s^4 + 6 s^5, held at qf after tf.

    Rest-to-rest: zero velocity and acceleration at both ends.
    """

    q_initial: np.ndarray   # rad
    q_final: np.ndarray     # rad
    duration: float         # s

    def __call__(self, t):
        """Desired position (rad), velocity (rad/s), acceleration (rad/s^2) at times ``t`` (s).

        ``t`` is a scalar or an array of shape (T,); outputs have shape (n,) or (T, n).
        """
        tf = self.duration
        s = np.clip(np.asarray(t, dtype=float) / tf, 0.0, 1.0)
        moving = (np.asarray(t) >= 0) & (np.asarray(t) <= tf)
        r = s**3 * (10 - 15 * s + 6 * s**2)
        dr = 30 * s**2 * (1 - s) ** 2 / tf * moving
        ddr = 60 * s * (1 - s) * (1 - 2 * s) / tf**2 * moving
        delta = self.q_final - self.q_initial
        r, dr, ddr = (np.asarray(x)[..., None] for x in (r, dr, ddr))
        return self.q_initial + r * delta, dr * delta, ddr * delta


def from_robot(data: dict, name: str) -> Quintic:
    """The trajectory ``name`` of a robot's parameter file (``trajectories:``; degrees there, radians here)."""
    trajectories = data.get("trajectories") or {}
    if name not in trajectories:
        raise ValueError(f"scenario.trajectory: robot {data.get('name')!r} has no trajectory {name!r}; "
                         f"allowed: {', '.join(sorted(trajectories))}")
    traj = trajectories[name]
    return Quintic(
        np.deg2rad(np.asarray(traj["q_initial_deg"], dtype=float)),
        np.deg2rad(np.asarray(traj["q_final_deg"], dtype=float)),
        float(traj["duration"]),
    )
