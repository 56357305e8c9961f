"""A scenario: everything the closed-loop simulation needs, resolved from ``conf/scenario/*.yaml``.

A :class:`Scenario` is plain data (arrays, floats and two ``pinocchio.Model``); the simulators are
pure functions of a scenario and a batch of gains. Loading one runs no simulation: the ``auto``
hypervolume reference point is left as ``None`` here and resolved by
:func:`puma_bench.problem.hv_reference` when a run needs it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import pinocchio as pin

from . import robots, trajectory
from .paths import group_options, load_group
from .stability import VELOCITY_MODES, stability_box

CONTROL_MODES = ("continuous", "zoh")
INITIAL_STATES = ("trajectory", "zero")
GAIN_BOXES = ("fixed", "stability")


@dataclass(frozen=True)
class Scenario:
    name: str
    robot: str
    control: str                    # "continuous" | "zoh"
    initial_state: str              # "trajectory" | "zero"
    dt: float                       # s, sample (and control) period
    n_samples: int                  # samples t_k = k dt, k = 1..n_samples
    substeps: int                   # RK4 steps per sample period
    delay_periods: int              # control periods between a sample and the torque it yields (zoh)
    velocity: str                   # "measured" | "difference": the velocity the controller uses
    encoder_resolution: float       # rad, angle quantisation of the measurement (0 = none)
    controller_model: pin.Model     # the model inside the computed-torque law
    plant_model: pin.Model          # the simulated robot
    friction: robots.JointFriction | None  # plant friction (link side), None = frictionless
    coulomb_smoothing: float        # rad/s
    torque_limit: np.ndarray | None  # N m, symmetric saturation, None = unsaturated
    torque_rate_limit: np.ndarray | None  # N m/s, the drive's torque-rate limit (zoh), None = none
    reference: trajectory.Quintic
    gain_lower: np.ndarray          # (2n,) search box
    gain_upper: np.ndarray
    q_max: float                    # rad, divergence bound
    penalty: float                  # rad, IAE of every joint of a diverged individual
    hv_reference: np.ndarray | None  # (n,) rad, hypervolume reference point; None = auto (problem.hv_reference)

    @property
    def n_joints(self) -> int:
        return self.plant_model.nv

    @property
    def n_var(self) -> int:
        return 2 * self.n_joints


def _require(cfg: Mapping, key: str, where: str):
    if key not in cfg:
        raise ValueError(f"{where}: missing key {key!r}")
    return cfg[key]


def _positive(value, key: str, integer: bool = False):
    if integer:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or int(value) != value or value < 1:
            raise ValueError(f"scenario.{key} must be an integer >= 1, got {value!r}")
        return int(value)
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"scenario.{key} must be a finite number > 0, got {value!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"scenario.{key} must be a finite number > 0, got {value!r}")
    return value


def _as_plain(cfg: Any) -> dict:
    try:  # an OmegaConf DictConfig from Hydra
        from omegaconf import DictConfig, OmegaConf

        if isinstance(cfg, DictConfig):
            return OmegaConf.to_container(cfg, resolve=True)
    except ImportError:  # pragma: no cover - omegaconf is a dependency
        pass
    return dict(cfg)


def _payload(value, robot: dict, key: str) -> float:
    if value == "rated":
        value = robot["rated_payload"]
    try:
        mass = float(value)
    except (TypeError, ValueError):
        mass = float("nan")
    if not np.isfinite(mass) or mass < 0:
        raise ValueError(f"scenario.{key} must be a mass >= 0 kg or 'rated', got {value!r}")
    return mass


def load_scenario(scenario: "str | Mapping | Scenario" = "realistic", robot: "str | Mapping" = "puma560") -> Scenario:
    """Resolve a scenario by name (``conf/scenario/<name>.yaml``), from a config mapping, or pass one through.

    ``robot``: a robot name (``conf/robot/<name>.yaml``) or its config mapping.
    """
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, str):
        if scenario not in group_options("scenario"):
            raise ValueError(
                f"unknown scenario {scenario!r}; allowed: {', '.join(group_options('scenario'))}"
            )
        cfg = load_group("scenario", scenario)
    else:
        cfg = _as_plain(scenario)
    where = f"scenario {cfg.get('name', '?')!r}"
    control = _require(cfg, "control", where)
    if control not in CONTROL_MODES:
        raise ValueError(f"scenario.control must be one of {CONTROL_MODES}, got {control!r}")
    initial = _require(cfg, "initial_state", where)
    if initial not in INITIAL_STATES:
        raise ValueError(f"scenario.initial_state must be one of {INITIAL_STATES}, got {initial!r}")
    plant, ctrl, gains, div = (_require(cfg, k, where) for k in ("plant", "controller", "gains", "divergence"))
    data = robots.robot_data(robot)
    plant_payload = _payload(plant["payload"], data, "plant.payload")
    ctrl_payload = _payload(ctrl["payload"], data, "controller.payload")
    controller_model = robots.load_robot(data, payload=ctrl_payload)
    n = controller_model.nv
    ref = trajectory.from_robot(data, str(_require(cfg, "trajectory", where)))
    plant_model = robots.load_robot(data, payload=plant_payload)
    gain_lower, gain_upper = _gain_box(gains, cfg, control, n, controller_model, plant_model, ref)
    q_max = _positive(div["q_max"], "divergence.q_max")
    n_samples = _positive(cfg["n_samples"], "n_samples", integer=True)
    penalty = _positive(div["penalty"], "divergence.penalty")
    worst = n_samples * (q_max + float(np.max(np.abs(np.r_[ref.q_initial, ref.q_final]))))
    if penalty < worst:
        raise ValueError(
            f"scenario.divergence.penalty must be >= n_samples * (q_max + max|q_des|) = {worst:.1f} rad "
            f"so that a diverged individual is dominated by every other, got {penalty}"
        )
    hv_cfg = _require(cfg, "hv_reference", where)
    hv_ref = None if hv_cfg == "auto" else np.asarray(hv_cfg, dtype=float)
    if hv_ref is not None and (hv_ref.shape != (n,) or np.any(~np.isfinite(hv_ref)) or np.any(hv_ref <= 0)):
        raise ValueError(f"scenario.hv_reference must be 'auto' or {n} finite positive numbers, got {hv_cfg!r}")
    delay, velocity, resolution = _sampling(cfg, control)
    return Scenario(
        name=str(cfg.get("name", "custom")),
        robot=str(data["name"]),
        control=control,
        initial_state=initial,
        dt=_positive(cfg["dt"], "dt"),
        n_samples=n_samples,
        substeps=_positive(cfg["substeps"], "substeps", integer=True),
        delay_periods=delay,
        velocity=velocity,
        encoder_resolution=resolution,
        controller_model=controller_model,
        plant_model=plant_model,
        friction=_friction(plant["friction"], data),
        coulomb_smoothing=_positive(plant["coulomb_smoothing"], "plant.coulomb_smoothing"),
        torque_limit=robots.torque_limits(data) if plant["torque_saturation"] else None,
        torque_rate_limit=_rate_limit(plant, control, data),
        reference=ref,
        gain_lower=gain_lower,
        gain_upper=gain_upper,
        q_max=q_max,
        penalty=penalty,
        hv_reference=hv_ref,
    )


def _rate_limit(plant: Mapping, control: str, data: dict) -> "np.ndarray | None":
    """The drive's torque-rate limit (N m/s) with ``torque_saturation: true`` in a digital loop:
    the robot file's ``torque_rate_limits`` where it has them (the drive's limits are magnitude and
    rate). A continuous-time controller's torque has no period to limit, so none there."""
    if not plant["torque_saturation"] or control != "zoh":
        return None
    return robots.torque_rate_limits(data)


FRICTION_MODES = (True, False, "viscous")


def _friction(mode, data: dict) -> "robots.JointFriction | None":
    """The plant's friction: the robot file's (``true``), none (``false``), or its viscous part only
    (``viscous``: Coulomb friction left out, see conf/scenario/realistic.yaml)."""
    if mode not in FRICTION_MODES or isinstance(mode, (int, float)) and not isinstance(mode, bool):
        raise ValueError(f"scenario.plant.friction must be one of true, false, viscous, got {mode!r}")
    if mode is False:
        return None
    fr = robots.joint_friction(data)
    if mode == "viscous":
        return robots.JointFriction(fr.viscous, np.zeros_like(fr.coulomb_pos), np.zeros_like(fr.coulomb_neg))
    return fr


def _sampling(cfg: Mapping, control: str) -> tuple[int, str, float]:
    """delay_periods, velocity, encoder_resolution of a scenario config (defaults: none of them)."""
    delay = cfg.get("delay_periods", 0)
    if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
        raise ValueError(f"scenario.delay_periods must be an integer >= 0, got {delay!r}")
    velocity = cfg.get("velocity", "measured")
    if velocity not in VELOCITY_MODES:
        raise ValueError(f"scenario.velocity must be one of {VELOCITY_MODES}, got {velocity!r}")
    try:
        resolution = float(cfg.get("encoder_resolution", 0.0))
    except (TypeError, ValueError):
        resolution = float("nan")
    if not np.isfinite(resolution) or resolution < 0:
        raise ValueError(f"scenario.encoder_resolution must be a number of rad >= 0 (0 = none), "
                         f"got {cfg.get('encoder_resolution')!r}")
    if control != "zoh" and (delay or velocity != "measured" or resolution):
        raise ValueError("scenario.delay_periods, velocity: difference and encoder_resolution describe a "
                         "digital controller: they need control: zoh")
    return int(delay), str(velocity), resolution


def _gain_box(gains: Mapping, cfg: Mapping, control: str, n: int, ctrl: pin.Model, plant: pin.Model,
              ref: trajectory.Quintic) -> tuple[np.ndarray, np.ndarray]:
    """(2n,) lower and upper bounds of [kp_1..kp_n, kd_1..kd_n].

    ``box: fixed``: every gain in [lower, upper] (the paper's [0, 100]).
    ``box: stability``: per joint j, kp in [0, margin kp_max / alpha_j], kd in [0, margin kd_max / alpha_j]:
    (kp_max, kd_max) is the bounding box of the stability region of the nominal sampled-data loop
    at the scenario's dt, delay and velocity estimate (:func:`puma_bench.stability.stability_box`);
    alpha_j <= 1 is the smallest ratio of the controller model's to the plant's joint inertia along
    the trajectory (:func:`inertia_ratio`: the unknown payload makes the plant heavier, so the loop
    gain is alpha kp and gains up to kp_max / alpha can be stable); ``margin`` covers what the
    linear analysis leaves out, the friction's dissipation (see conf/scenario/realistic.yaml).
    One rule for every robot.
    """
    box = gains.get("box", "fixed")
    if box not in GAIN_BOXES:
        raise ValueError(f"scenario.gains.box must be one of {GAIN_BOXES}, got {box!r}")
    if box == "stability":
        if control != "zoh":
            raise ValueError("scenario.gains.box: stability is the stability box of a sampled-data loop; "
                             "it needs control: zoh")
        margin = gains.get("margin")
        if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not np.isfinite(margin) or margin < 1:
            raise ValueError(f"scenario.gains.margin must be a number >= 1, got {margin!r}")
        delay, velocity, _ = _sampling(cfg, control)
        kp_max, kd_max = stability_box(_positive(cfg["dt"], "dt"), delay, velocity)
        scale = float(margin) / inertia_ratio(ctrl, plant, ref, _positive(cfg["dt"], "dt"))
        return np.zeros(2 * n), _round_up(np.r_[kp_max * scale, kd_max * scale])
    try:
        lower, upper = float(gains["lower"]), float(gains["upper"])
    except (KeyError, TypeError, ValueError):
        lower = upper = float("nan")
    if not (np.isfinite(lower) and np.isfinite(upper)) or lower < 0 or upper <= lower:
        raise ValueError(f"scenario.gains needs 0 <= lower < upper (finite), got lower={gains.get('lower')!r}, "
                         f"upper={gains.get('upper')!r}")
    return np.full(2 * n, lower), np.full(2 * n, upper)


def inertia_ratio(ctrl: pin.Model, plant: pin.Model, ref: trajectory.Quintic, dt: float) -> np.ndarray:
    """(n,) alpha_j = min over the trajectory's samples of M_ctrl,jj / M_plant,jj (joint-space inertia,
    Pinocchio's CRBA; no simulation): how much lighter the controller believes joint j to be."""
    cd, pd = ctrl.createData(), plant.createData()
    times = np.arange(0.0, ref.duration + 0.5 * dt, dt)
    ratios = [np.diag(pin.crba(ctrl, cd, q)) / np.diag(pin.crba(plant, pd, q)) for q in ref(times)[0]]
    return np.minimum(np.min(ratios, axis=0), 1.0)


def _round_up(x: np.ndarray, digits: int = 3) -> np.ndarray:
    """Round up to ``digits`` significant digits (clean numbers for the box, never smaller)."""
    e = np.floor(np.log10(x)) - (digits - 1)
    return np.round(np.ceil(np.round(x / 10.0**e, 9)) * 10.0**e, 9)
