"""A scenario: everything the closed-loop simulation needs, resolved from ``conf/scenario/*.yaml``.

A :class:`Scenario` is plain data (arrays, floats, the controller's ``pinocchio.Model`` and one per
plant variant); the simulators are pure functions of a scenario and a batch of gains. Loading one runs
no simulation: the ``auto`` hypervolume reference point is left as ``None`` here and resolved by
:func:`puma_bench.problem.problem.hv_reference` when a run needs it.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from puma_bench.core.paths import group_options, load_group, to_plain

# the scenario's keys, modes and ranges: settings.SCENARIO (its mode names used here)
from puma_bench.core.settings import (  # noqa: F401
    CONTROL_MODES,
    FRICTION_MODES,
    GAIN_BOXES,
    INITIAL_STATES,
    SCENARIO,
    VELOCITY_MODES,
    Num,
    check,
)

from . import robots, trajectory
from .stability import stability_box
from .stable_gains import GainSpace, Margins, bounding_box, gain_space


@dataclass(frozen=True)
class Scenario:
    name: str
    robot: str
    control: str                    # "continuous" | "zoh"
    initial_state: str              # "trajectory" | "zero"
    dt: float                       # s, sample (and control) period
    n_samples: int                  # samples t_k = k dt, k = 1..n_samples (the motion, then held at q_f)
    substeps: int                   # RK4 steps per sample period
    delay_periods: int              # control periods between a sample and the torque it yields (zoh)
    velocity: str                   # "measured" | "difference": the velocity the controller uses
    encoder_resolution: float       # rad, angle quantisation of the measurement (0 = none)
    controller_model: pin.Model     # the model inside the computed-torque law
    plant_models: tuple             # pin.Model per plant variant (payloads); each objective is the worst case
    friction: robots.JointFriction | None  # plant friction (link side), None = frictionless
    coulomb_smoothing: float        # rad/s
    torque_limit: np.ndarray | None  # N m, symmetric saturation, None = unsaturated
    torque_rate_limit: np.ndarray | None  # N m/s, the drive's torque-rate limit (zoh), None = none
    reference: trajectory.Quintic
    gain_lower: np.ndarray          # (2n,) search box (for a stable space: the space's bounding box)
    gain_upper: np.ndarray
    space: GainSpace | None         # the stable gain space (box: stable): the optimisers' unit square maps onto it
    q_max: float                    # rad, divergence bound
    penalty: float                  # rad, IAE of every joint of a diverged individual
    hv_reference: np.ndarray | None  # (n,) rad, hypervolume reference point; None = resolved by problem.hv_reference
    # the named controller whose IAE is the reference point ({"controller": "pd", ...}); None: the list or auto
    hv_reference_rule: dict | None = None

    @property
    def plant_model(self) -> pin.Model:
        """The first plant variant: the one a recording shows."""
        return self.plant_models[0]

    @property
    def n_joints(self) -> int:
        return self.controller_model.nv

    @property
    def n_var(self) -> int:
        return 2 * self.n_joints


def _payload(value, robot: dict) -> float:
    """kg: the value, or the robot file's rated payload for ``rated``."""
    return Num(0)(robot.get("rated_payload"), "robot.rated_payload") if value == "rated" else float(value)


def load_scenario(scenario: str | Mapping | Scenario = "realistic", robot: str | Mapping = "puma560") -> Scenario:
    """Resolve a scenario by name (``conf/scenario/<name>.yaml``), from a config mapping, or pass one through.

    ``robot``: a robot name (``conf/robot/<name>.yaml``) or its config mapping. Built once per process for
    each distinct (scenario, robot) config (``_BUILT``): a sweep's runs, the app's validation and the
    reference controller share it (building the stable gain space is ~0.2 s, its base region ~2.5 s);
    an error is raised again on every call.
    """
    if isinstance(scenario, Scenario):
        return scenario
    try:   # a config of plain values (names, numbers, lists, mappings): its JSON names it
        key = json.dumps([scenario if isinstance(scenario, str) else to_plain(scenario),
                          robot if isinstance(robot, str) else to_plain(robot)], sort_keys=True, allow_nan=True)
    except TypeError:   # e.g. a numpy array in a robot mapping: built every time
        return _build(scenario, robot)
    with _BUILDING:   # runs of a lockstep group start together: one builds, the others get its Scenario
        if key not in _BUILT:
            if len(_BUILT) >= 32:
                _BUILT.clear()
            _BUILT[key] = _build(scenario, robot)
        return _BUILT[key]


_BUILT: dict[str, Scenario] = {}   # JSON key -> Scenario (frozen; consumers derive others with dataclasses.replace)
_BUILDING = threading.RLock()


def _build(scenario: str | Mapping, robot: str | Mapping) -> Scenario:
    if isinstance(scenario, str):
        if scenario not in group_options("scenario"):
            raise ValueError(
                f"unknown scenario {scenario!r}; allowed: {', '.join(group_options('scenario'))}"
            )
        cfg = load_group("scenario", scenario)
    else:
        cfg = to_plain(scenario)
    cfg = check(cfg, SCENARIO, "scenario")
    control, plant, ctrl, gains, div = (cfg[k] for k in ("control", "plant", "controller", "gains", "divergence"))
    data = robots.robot_data(robot)
    controller_model = robots.load_robot(data, payload=_payload(ctrl["payload"], data))
    n = controller_model.nv
    ref = trajectory.from_robot(data, cfg["trajectory"])
    payloads = plant["payload"] if isinstance(plant["payload"], list) else [plant["payload"]]
    plant_models = tuple(robots.load_robot(data, payload=_payload(p, data)) for p in payloads)
    _check_sampling(cfg)
    space = _stable_space(gains, cfg, controller_model, plant_models, ref) if gains["box"] == "stable" else None
    if space is None:
        gain_lower, gain_upper = _gain_box(gains, cfg, n, controller_model, plant_models[0], ref)
    else:   # the box around the space: what the gains of any in-space controller lie in
        gain_lower, gain_upper = bounding_box(space)
    q_max, n_samples, penalty = div["q_max"], cfg["n_samples"], div["penalty"]
    worst = n_samples * (q_max + float(np.max(np.abs(np.r_[ref.q_initial, ref.q_final]))))
    if penalty < worst:
        raise ValueError(
            f"scenario.divergence.penalty must be >= n_samples * (q_max + max|q_des|) = {worst:.1f} rad "
            f"so that a diverged individual is dominated by every other, got {penalty}"
        )
    rule = dict(cfg["hv_reference"]) if isinstance(cfg["hv_reference"], Mapping) else None
    hv_ref = None if cfg["hv_reference"] == "auto" or rule else np.asarray(cfg["hv_reference"], dtype=float)
    if hv_ref is not None and hv_ref.shape != (n,):
        raise ValueError(f"scenario.hv_reference must be 'auto' or {n} finite positive numbers, got "
                         f"{cfg['hv_reference']!r}")
    return Scenario(
        name=cfg["name"],
        robot=str(data["name"]),
        control=control,
        initial_state=cfg["initial_state"],
        dt=cfg["dt"],
        n_samples=n_samples,
        substeps=cfg["substeps"],
        delay_periods=cfg["delay_periods"],
        velocity=cfg["velocity"],
        encoder_resolution=cfg["encoder_resolution"],
        controller_model=controller_model,
        plant_models=plant_models,
        friction=_friction(plant["friction"], data),
        coulomb_smoothing=plant["coulomb_smoothing"],
        torque_limit=robots.torque_limits(data) if plant["torque_saturation"] else None,
        torque_rate_limit=_rate_limit(plant, control, data),
        reference=ref,
        gain_lower=gain_lower,
        gain_upper=gain_upper,
        space=space,
        q_max=q_max,
        penalty=penalty,
        hv_reference=hv_ref,
        hv_reference_rule=rule,
    )


def _rate_limit(plant: Mapping, control: str, data: dict) -> np.ndarray | None:
    """The drive's torque-rate limit (N m/s) with ``torque_saturation: true`` in a digital loop:
    the robot file's ``torque_rate_limits`` where it has them (the drive's limits are magnitude and
    rate). A continuous-time controller's torque has no period to limit, so none there."""
    if not plant["torque_saturation"] or control != "zoh":
        return None
    return robots.torque_rate_limits(data)


def _friction(mode, data: dict) -> robots.JointFriction | None:
    """The plant's friction: the robot file's (``true``), none (``false``), or its viscous part only
    (``viscous``: Coulomb friction left out, see conf/scenario/realistic.yaml)."""
    if mode is False:
        return None
    fr = robots.joint_friction(data)
    if mode == "viscous":
        return robots.JointFriction(fr.viscous, np.zeros_like(fr.coulomb_pos), np.zeros_like(fr.coulomb_neg))
    return fr


def _check_sampling(cfg: Mapping) -> None:
    """delay_periods, velocity: difference and encoder_resolution describe a digital controller."""
    if cfg["control"] != "zoh" and (cfg["delay_periods"] or cfg["velocity"] != "measured"
                                    or cfg["encoder_resolution"]):
        raise ValueError("scenario.delay_periods, velocity: difference and encoder_resolution describe a "
                         "digital controller: they need control: zoh")


def _gain_box(gains: Mapping, cfg: Mapping, n: int, ctrl: pin.Model, plant: pin.Model,
              ref: trajectory.Quintic) -> tuple[np.ndarray, np.ndarray]:
    """(2n,) lower and upper bounds of [kp_1..kp_n, kd_1..kd_n].

    ``box: fixed``: every gain in [lower, upper] (the paper's [0, 100]).
    ``box: stability``: per joint j, kp in [0, margin kp_max / alpha_j], kd in [0, margin kd_max / alpha_j]:
    (kp_max, kd_max) is the bounding box of the stability region of the nominal sampled-data loop
    at the scenario's dt, delay and velocity estimate (:func:`puma_bench.model.stability.stability_box`);
    alpha_j <= 1 is the smallest ratio of the controller model's to the plant's joint inertia along
    the trajectory (:func:`inertia_ratio`: the unknown payload makes the plant heavier, so the loop
    gain is alpha kp and gains up to kp_max / alpha can be stable); ``margin`` covers what the
    linear analysis leaves out, the friction's dissipation (see conf/scenario/realistic.yaml).
    One rule for every robot.
    """
    if gains["box"] == "stability":
        if cfg["control"] != "zoh":
            raise ValueError("scenario.gains.box: stability is the stability box of a sampled-data loop; "
                             "it needs control: zoh")
        kp_max, kd_max = stability_box(cfg["dt"], cfg["delay_periods"], cfg["velocity"])
        scale = gains["margin"] / inertia_ratio(ctrl, plant, ref, cfg["dt"])
        return np.zeros(2 * n), _round_up(np.r_[kp_max * scale, kd_max * scale])
    lower, upper = gains["lower"], gains["upper"]
    if upper <= lower:
        raise ValueError(f"scenario.gains needs 0 <= lower < upper (finite), got lower={lower!r}, upper={upper!r}")
    return np.full(2 * n, lower), np.full(2 * n, upper)


def _stable_space(gains: Mapping, cfg: Mapping, ctrl: pin.Model, plants: tuple, ref: trajectory.Quintic) -> GainSpace:
    """``box: stable``: per joint the (kp, kd) whose nominal loop meets the margins for every inertia
    ratio of the plant variants along the trajectory (:mod:`puma_bench.model.stable_gains`). The
    settling requirement: the slowest mode decays to ``settling_tolerance`` within the hold after the
    motion (n_samples dt - duration), so rho_max = tolerance^(dt / hold)."""
    if cfg["control"] != "zoh":
        raise ValueError("scenario.gains.box: stable is the stable space of a sampled-data loop; it needs control: zoh")
    hold = cfg["n_samples"] * cfg["dt"] - ref.duration
    if hold < cfg["dt"] * (1 - 1e-9):
        raise ValueError(f"scenario.gains.box: stable needs a settling window after the motion: n_samples * dt "
                         f"must exceed the trajectory's duration {ref.duration:g} s, got {cfg['n_samples']} * "
                         f"{cfg['dt']:g} s")
    margins = Margins(cfg["dt"], cfg["delay_periods"], cfg["velocity"], gains["ms_max"],
                      gains["settling_tolerance"] ** (cfg["dt"] / hold))
    ratios = np.array([inertia_ratios(ctrl, p, ref, cfg["dt"]) for p in plants])   # (variants, samples, n)
    return gain_space(margins, ratios.min((0, 1)), ratios.max((0, 1)))


def inertia_ratios(ctrl: pin.Model, plant: pin.Model, ref: trajectory.Quintic, dt: float) -> np.ndarray:
    """(samples, n) M_ctrl,jj / M_plant,jj (joint-space inertia, Pinocchio's CRBA) at the trajectory's
    samples t = 0, dt, .., duration: how much lighter the controller believes joint j to be."""
    cd, pd = ctrl.createData(), plant.createData()
    times = np.arange(0.0, ref.duration + 0.5 * dt, dt)
    return np.array([np.diag(pin.crba(ctrl, cd, q)) / np.diag(pin.crba(plant, pd, q)) for q in ref(times)[0]])


def inertia_ratio(ctrl: pin.Model, plant: pin.Model, ref: trajectory.Quintic, dt: float) -> np.ndarray:
    """(n,) alpha_j = min over the trajectory's samples of M_ctrl,jj / M_plant,jj (joint-space inertia,
    Pinocchio's CRBA; no simulation): how much lighter the controller believes joint j to be."""
    return np.minimum(inertia_ratios(ctrl, plant, ref, dt).min(0), 1.0)


def _round_up(x: np.ndarray, digits: int = 3) -> np.ndarray:
    """Round up to ``digits`` significant digits (clean numbers for the box, never smaller)."""
    e = np.floor(np.log10(x)) - (digits - 1)
    return np.round(np.ceil(np.round(x / 10.0**e, 9)) * 10.0**e, 9)
