"""Robot models as ``pinocchio.Model``: the PUMA 560 from its standard-DH data file, and serial arms
from example-robot-data's URDFs (``conf/robot/*.yaml``).

Pinocchio computes every dynamic quantity (RNEA, ABA, CRBA); this module only turns the
parameters into a model. Rotor inertia reflected through the gear (G^2 Jm for the PUMA 560) is
stored as ``model.armature``, which Pinocchio's algorithms include.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import example_robot_data
import numpy as np
import pinocchio as pin

from puma_bench.core.paths import group_options, load_group, to_plain
from puma_bench.core.robot_schema import check_robot, inertia_faults
from puma_bench.core.settings import ConfigError


@dataclass(frozen=True)
class JointFriction:
    """Link-side joint friction: tau_f = -(viscous * qd + coulomb(qd)), N m."""

    viscous: np.ndarray       # N m s/rad
    coulomb_pos: np.ndarray   # N m, acting for qd > 0 (positive)
    coulomb_neg: np.ndarray   # N m, acting for qd < 0 (negative)


def _dh_placement(d: float, a: float, alpha: float) -> pin.SE3:
    """Fixed part of a standard-DH link transform: Tz(d) Tx(a) Rx(alpha)."""
    rot = pin.utils.rotate("x", alpha)
    return pin.SE3(rot, np.array([a, 0.0, d]))


def _inertia(mass: float, com, inertia6) -> pin.Inertia:
    ixx, iyy, izz, ixy, iyz, ixz = inertia6
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return pin.Inertia(mass, np.asarray(com, dtype=float), tensor)


def robot_data(robot: str | Mapping = "puma560") -> dict:
    """The robot's parameters, checked (:func:`puma_bench.core.robot_schema.check_robot`: a bad value is
    one ConfigError naming its key, before any model is built): ``conf/robot/<name>.yaml`` or a mapping."""
    return check_robot(load_group("robot", robot) if isinstance(robot, str) else to_plain(robot))


def robot_names() -> list[str]:
    return group_options("robot")


def load_robot(robot: str | Mapping = "puma560", payload: float = 0.0) -> pin.Model:
    """The robot's model with a point mass ``payload`` (kg) at its end-effector frame."""
    data = robot_data(robot)
    return (model_from_dh if data["source"] == "dh" else model_from_urdf)(data, payload=payload)


def _urdf_path(subpath: str) -> Path:
    return Path(example_robot_data.getModelPath(subpath)) / subpath


def model_from_urdf(data: Mapping, payload: float = 0.0) -> pin.Model:
    """A serial arm from an example-robot-data URDF: the joints listed in ``data["joints"]`` are kept
    (in that order, which must be the chain order), every other joint is locked at its neutral
    position (e.g. the Panda's fingers); armature and gravity from the config. ``data``: a checked robot
    file (:func:`robot_data`)."""
    if not np.isfinite(payload) or payload < 0:
        raise ValueError(f"payload must be a finite mass >= 0 kg, got {payload!r}")
    full = pin.buildModelFromUrdf(str(_urdf_path(data["urdf"])))
    _check_urdf_inertias(full, data["urdf"])
    keep = list(data["joints"])
    missing = [j for j in keep if not full.existJointName(j)]
    if missing:
        raise ValueError(f"robot {data['name']!r}: joints {missing} not in its URDF; it has {list(full.names[1:])}")
    lock = [full.getJointId(n) for n in full.names[1:] if n not in keep]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    if list(model.names[1:]) != keep:
        raise ValueError(f"robot {data['name']!r}: robot.joints must list the kept joints in chain order "
                         f"{list(model.names[1:])}")
    model.name = data["name"]
    model.gravity = pin.Motion(np.asarray(data["gravity"], dtype=float), np.zeros(3))
    model.armature = np.asarray(data["armature"], dtype=float)
    if payload > 0:
        frame = model.frames[model.getFrameId(data["end_effector"])]
        point = pin.Inertia(payload, np.zeros(3), np.zeros((3, 3)))
        model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + frame.placement.act(point)
    return model


def _check_urdf_inertias(model: pin.Model, urdf: str) -> None:
    """Every body of a URDF a rigid body's (the rules of the DH files' inertias, no exception): the
    URDF's inertias are not in the robot file, so they are checked as it is read."""
    for name, inertia in zip(model.names[1:], model.inertias[1:]):
        faults = inertia_faults(inertia.mass, np.linalg.eigvalsh(inertia.inertia))
        if faults:
            raise ConfigError(f"robot.urdf must be a URDF of rigid bodies, got {urdf!r}: the inertia of the body "
                              f"of {name} must be {next(iter(faults.values()))}")


def torque_limits(robot: str | Mapping = "puma560") -> np.ndarray:
    """Symmetric joint torque limits, N m (the config's list, or the URDF's effort limits)."""
    data = robot_data(robot)
    if data["torque_limits"] == "from_urdf":
        return np.array(load_robot(data).effortLimit, dtype=float)
    return np.asarray(data["torque_limits"], dtype=float)   # one per joint, > 0 (robot_schema.ROBOT)


def torque_rate_limits(robot: str | Mapping = "puma560") -> np.ndarray | None:
    """Joint torque-rate limits of the robot's drives, N m/s (``torque_rate_limits`` of the robot
    file: n positive numbers), or None where the file gives none or null (no published limit)."""
    limits = robot_data(robot).get("torque_rate_limits")
    return None if limits is None else np.asarray(limits, dtype=float)


def puma560(payload: float = 0.0) -> pin.Model:
    """PUMA 560 (Armstrong/Khatib/Burdick 1986, Corke & Armstrong-Helouvry 1994) as a Pinocchio model.

    Joint i of the model rotates about z of DH frame i-1; body i carries link i's inertia (given in
    DH frame i, moved into the joint frame) and, for i < 6, the placement of joint i+1. A frame
    ``flange`` is DH frame 6.

    Args:
        payload: point mass in kg at the flange (DH frame 6 origin). Must be >= 0.
    """
    return model_from_dh(robot_data("puma560"), payload=payload)


def model_from_dh(data: dict, payload: float = 0.0) -> pin.Model:
    """Build a serial revolute-chain model from a standard-DH parameter dict (see puma560.yaml): a
    checked robot file (:func:`robot_data`)."""
    if not np.isfinite(payload) or payload < 0:
        raise ValueError(f"payload must be a finite mass >= 0 kg, got {payload!r}")
    dh = data["dh"]
    n = len(dh["d"])
    model = pin.Model()
    model.name = data["name"]
    model.gravity = pin.Motion(np.asarray(data["gravity"], dtype=float), np.zeros(3))
    lower = np.deg2rad(data["joint_limits_deg"]["lower"])
    upper = np.deg2rad(data["joint_limits_deg"]["upper"])
    parent = 0
    placement = pin.SE3.Identity()
    for i in range(n):
        joint = model.addJoint(
            parent, pin.JointModelRZ(), placement, f"joint{i + 1}",
            np.array([np.inf]), np.array([np.inf]), lower[i : i + 1], upper[i : i + 1],
        )
        link = _dh_placement(dh["d"][i], dh["a"][i], dh["alpha"][i])
        inertia = link.act(_inertia(data["mass"][i], data["com"][i], data["inertia"][i]))
        if i == n - 1 and payload > 0:
            inertia += link.act(pin.Inertia(payload, np.zeros(3), np.zeros((3, 3))))
        model.appendBodyToJoint(joint, inertia, pin.SE3.Identity())
        model.addBodyFrame(f"link{i + 1}", joint, pin.SE3.Identity(), len(model.frames) - 1)
        parent, placement = joint, link
    model.addFrame(pin.Frame(data.get("end_effector", "flange"), parent, len(model.frames) - 1, placement,
                             pin.FrameType.OP_FRAME))
    gear = np.asarray(data["gear_ratio"], dtype=float)
    model.armature = gear**2 * np.asarray(data["motor_inertia"], dtype=float)
    if np.any(np.asarray(dh["offset"]) != 0):
        raise NotImplementedError("DH joint offsets other than 0 are not supported")
    return model


def joint_friction(robot: str | Mapping = "puma560") -> JointFriction:
    """Link-side friction of the robot's joints: from motor data (the PUMA 560, as Corke's
    Link.friction) or from the config's ``friction`` block (``from_urdf``: the URDF's damping and
    friction)."""
    data = robot_data(robot)
    if "friction" in data:
        fr, model = data["friction"], None

        def value(key, urdf_attr, sign=1.0):
            nonlocal model
            if fr[key] == "from_urdf":
                model = load_robot(data) if model is None else model
                return sign * np.array(getattr(model, urdf_attr), dtype=float)
            return np.asarray(fr[key], dtype=float)

        return JointFriction(viscous=value("viscous", "damping"), coulomb_pos=value("coulomb_pos", "friction"),
                             coulomb_neg=value("coulomb_neg", "friction", -1.0))
    gear = np.abs(np.asarray(data["gear_ratio"], dtype=float))
    return JointFriction(
        viscous=gear**2 * np.asarray(data["viscous_friction"], dtype=float),
        coulomb_pos=gear * np.asarray(data["coulomb_friction_pos"], dtype=float),
        coulomb_neg=gear * np.asarray(data["coulomb_friction_neg"], dtype=float),
    )
