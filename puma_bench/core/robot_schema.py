"""The robot files' schema (``conf/robot/*.yaml``) and the physical rules across their keys.

:data:`ROBOT` is the schema, in :mod:`puma_bench.core.settings`'s rules, tagged on ``source``: ``dh``
(a standard-DH table with each link's mass, centre of mass and inertia, and its motor data) or
``urdf`` (a URDF of example-robot-data and a few keys). :func:`check_robot` checks a robot file
against it, then what no single key says: one value per joint in every per-joint list, each link's
inertia a rigid body's (positive definite, the triangle inequality of its principal moments) unless
the file lists an exception with its reason, and joint limits in order. The model
(:mod:`puma_bench.model.robots`) reads a robot file only through it, so that a bad value is one line
naming its key before anything is built. Kept apart from settings.py for the module size budget.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from puma_bench.core.settings import (
    ConfigError,
    Either,
    Int,
    Names,
    Null,
    Num,
    OneOf,
    Optional,
    Rule,
    Section,
    Tagged,
    Text,
    Vec,
    _is_num,
)

#: the inertia rules a robot file's ``inertia_exceptions`` may waive for one link (a negative principal
#: moment is never waived: the link's kinetic energy, and so the mass matrix, could be negative)
INERTIA_RULES = ("positive_definite", "triangle_inequality")


# --------------------------------------------------------------------------- rules


@dataclass(frozen=True)
class PerJoint(Vec):
    """A list of one ``item`` per joint: :class:`Robot` checks its length against the joint count."""

    def text(self) -> str:
        return f"a list of ({self.item.text()}), one per joint"


@dataclass(frozen=True)
class NonZero(Rule):
    """A finite number other than 0 (a gear ratio: its sign is the motor's direction)."""

    def text(self) -> str:
        return "a finite number other than 0"

    def ok(self, v) -> bool:
        return _is_num(v) and math.isfinite(v) and v != 0

    def convert(self, v) -> float:
        return float(v)


@dataclass(frozen=True)
class Zero(Rule):
    """0, the only value the model supports (``why``)."""
    why: str

    def text(self) -> str:
        return f"0 ({self.why})"

    def ok(self, v) -> bool:
        return _is_num(v) and v == 0

    def convert(self, v) -> float:
        return 0.0


@dataclass(frozen=True)
class MapOf(Rule):
    """A non-empty mapping {name: item} (a robot's trajectories); each item checked under its name."""
    item: Rule

    def text(self) -> str:
        return f"a non-empty mapping {{name: {self.item.text()}}}"

    def ok(self, v) -> bool:
        return isinstance(v, Mapping) and bool(v) and all(isinstance(k, str) and self.item.ok(x) for k, x in v.items())

    def __call__(self, v, key: str) -> dict:
        if not isinstance(v, Mapping) or not v or not all(isinstance(k, str) for k in v):
            raise ConfigError(f"{key} must be {self.text()}, got {v!r}")
        return {k: self.item(x, f"{key}.{k}") for k, x in v.items()}


def _per_joint(rule: Rule, value, key: str) -> Iterator[tuple[str, list]]:
    """(full key, list) of every :class:`PerJoint` list under ``rule`` in the checked ``value``."""
    if isinstance(rule, PerJoint):
        yield key, value
    elif isinstance(rule, Optional):
        yield from _per_joint(rule.rule, value, key)
    elif isinstance(rule, Either):   # the alternative that took the value
        yield from _per_joint(next(r for r in rule.rules if r.ok(value)), value, key)
    elif isinstance(rule, Section):
        for k, r in rule.schema.items():
            if k in value:
                yield from _per_joint(r, value[k], f"{key}.{k}")
    elif isinstance(rule, MapOf):
        for k, x in value.items():
            yield from _per_joint(rule.item, x, f"{key}.{k}")


@dataclass(frozen=True)
class Robot(Tagged):
    """A robot file: :class:`Tagged` on ``source``, every :class:`PerJoint` list as long as the list
    that ``counts[source]`` names (the DH table's rows, the URDF's kept joints)."""
    counts: Mapping[str, str]

    def __call__(self, v, key: str) -> dict:
        out = super().__call__(v, key)
        path = self.counts[out[self.tag]]
        n = len(functools.reduce(lambda d, k: d[k], path.split("."), out))
        if n == 0:
            raise ConfigError(f"{key}.{path} must be a non-empty list (one item per joint), got []")
        for full, value in _per_joint(Section(self.variants[out[self.tag]]), out, key):
            if len(value) != n:
                raise ConfigError(f"{full} must be a list of {n} items, one per joint ({key}.{path} has {n}), "
                                  f"got {value!r}")
        return out


# --------------------------------------------------------------------------- the schema

_FINITE = Num(None)
_FROM_URDF = OneOf(("from_urdf",))
_COMMON = {   # both sources, after their own keys
    "torque_rate_limits": Optional(Either((Null("no published limit"), PerJoint(Num(0, lo_open=True)))),
                                   "no published limit"),   # N m/s
    "rated_payload": Num(0),   # kg
    # quintic reference motions: deg, deg, s
    "trajectories": MapOf(Section({"q_initial_deg": PerJoint(_FINITE), "q_final_deg": PerJoint(_FINITE),
                                   "duration": Num(0, lo_open=True)})),
    "reference_gains": Optional(MapOf(Section({"kp": PerJoint(Num(0)), "kd": PerJoint(Num(0))})),   # 1/s^2, 1/s
                                "none"),
}

#: conf/robot/*.yaml (puma_bench.model.robots); the rules across keys: :func:`check_robot`
ROBOT = Robot("source", {
    "dh": {
        "name": Text(),
        "end_effector": Text(),
        "gravity": Vec(_FINITE, 3),   # m/s^2
        "dh": Section({"d": PerJoint(_FINITE), "a": PerJoint(_FINITE), "alpha": PerJoint(_FINITE),   # m, m, rad
                       "offset": PerJoint(Zero("DH joint offsets other than 0 are not supported"))}),
        "mass": PerJoint(Num(0)),                                       # kg
        "com": PerJoint(Vec(_FINITE, 3)),                               # m, in link frame i
        "inertia": PerJoint(Vec(_FINITE, 6)),                           # kg m^2: Ixx, Iyy, Izz, Ixy, Iyz, Ixz
        "inertia_exceptions": Optional(Vec(Section({"link": Int(1), "waive": Names(INERTIA_RULES),
                                                    "reason": Text()})), "none"),
        "motor_inertia": PerJoint(Num(0)),                              # kg m^2
        "gear_ratio": PerJoint(NonZero()),
        "viscous_friction": PerJoint(Num(0)),                           # N m s/rad
        # Coulomb friction acts against the motion: Tc+ >= 0 for qd > 0, Tc- <= 0 for qd < 0 (N m)
        "coulomb_friction_pos": PerJoint(Num(0)),
        "coulomb_friction_neg": PerJoint(Num(None, 0)),
        "joint_limits_deg": Section({"lower": PerJoint(_FINITE), "upper": PerJoint(_FINITE)}),
        "torque_limits": PerJoint(Num(0, lo_open=True)),                # N m
        **_COMMON,
    },
    "urdf": {
        "name": Text(),
        "urdf": Text(),                 # inside example-robot-data's robots/ folder
        "joints": PerJoint(Text()),     # the kept joints, in chain order
        "end_effector": Text(),
        "gravity": Vec(_FINITE, 3),     # m/s^2
        "armature": PerJoint(Num(0)),   # kg m^2
        "friction": Section({"viscous": Either((_FROM_URDF, PerJoint(Num(0)))),             # N m s/rad
                             "coulomb_pos": Either((_FROM_URDF, PerJoint(Num(0)))),         # N m
                             "coulomb_neg": Either((_FROM_URDF, PerJoint(Num(None, 0))))}),
        "torque_limits": Either((_FROM_URDF, PerJoint(Num(0, lo_open=True)))),           # N m
        **_COMMON,
    },
}, counts={"dh": "dh.d", "urdf": "joints"})
ROBOT_SOURCES = tuple(ROBOT.variants)


# --------------------------------------------------------------------------- the physical rules


def principal_moments(inertia6) -> np.ndarray:
    """The principal moments (kg m^2, ascending) of [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] about the centre of mass."""
    ixx, iyy, izz, ixy, iyz, ixz = inertia6
    return np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float))


def inertia_faults(mass: float, moments: np.ndarray) -> dict[str, str]:
    """{rule: what the inertia must be} for the :data:`INERTIA_RULES` that a body of ``mass`` kg with
    these principal moments (kg m^2, ascending) breaks. Relative tolerance 1e-9: a flat plate
    (I1 + I2 = I3) passes however its eigenvalues round."""
    tol = 1e-9 * float(np.max(np.abs(moments)))
    shown = ", ".join(f"{m:.6g}" for m in moments)
    faults = {}
    if mass > 0 and moments[0] <= tol:
        faults["positive_definite"] = f"positive definite for a body of mass {mass:g} kg (principal moments > 0; " \
                                      f"here {shown})"
    elif mass == 0 and np.any(moments != 0):   # inertia is mass at a distance: none without mass
        faults["positive_definite"] = f"the zero tensor for a massless body (principal moments here {shown})"
    if moments[0] + moments[1] < moments[2] - tol:   # ascending: the other two orders hold then
        faults["triangle_inequality"] = ("a tensor whose principal moments meet the triangle inequality (I1 + I2 >= I3 "
                                         f"in every order; here {moments[0]:.6g} + {moments[1]:.6g} < "
                                         f"{moments[2]:.6g})")
    return faults


def _exceptions(data: dict, key: str) -> dict[int, tuple[int, list[str]]]:
    """{link (1-based): (index in the file's list, waived rules)} of the file's ``inertia_exceptions``."""
    n, out = len(data["mass"]), {}
    for j, exc in enumerate(data.get("inertia_exceptions", [])):
        link = Int(1, n)(exc["link"], f"{key}.inertia_exceptions.{j}.link")
        if link in out:
            raise ConfigError(f"{key}.inertia_exceptions.{j}.link must be a link not excepted before, got {link}")
        out[link] = (j, exc["waive"])
    return out


def _check_inertias(data: dict, key: str) -> None:
    """Each link's inertia against :func:`inertia_faults`, less what its exception waives; an exception
    must waive only rules its link breaks (it documents a fault of the data, not a blanket licence)."""
    exceptions = _exceptions(data, key)
    for i, (mass, row) in enumerate(zip(data["mass"], data["inertia"])):
        moments = principal_moments(row)
        faults = inertia_faults(mass, moments)
        if moments[0] < -1e-9 * float(np.max(np.abs(moments))):
            raise ConfigError(f"{key}.inertia.{i} must be {faults['positive_definite']}, and no exception waives "
                              f"a negative principal moment, got {row!r}")
        j, waived = exceptions.get(i + 1, (None, []))
        for rule in waived:
            if rule not in faults:
                raise ConfigError(f"{key}.inertia_exceptions.{j}.waive must name only rules that link {i + 1}'s "
                                  f"inertia breaks ({', '.join(faults) or 'none'}), got {waived!r}")
        for rule, what in faults.items():
            if rule not in waived:
                raise ConfigError(f"{key}.inertia.{i} must be {what}, or link {i + 1} listed in "
                                  f"{key}.inertia_exceptions with {rule} and the reason, got {row!r}")


def _check_joint_limits(data: dict, key: str) -> None:
    """Each joint's lower limit below its upper one (deg)."""
    limits = data["joint_limits_deg"]
    for i, (lo, hi) in enumerate(zip(limits["lower"], limits["upper"])):
        if not lo < hi:
            raise ConfigError(f"{key}.joint_limits_deg.upper.{i} must be a finite number above the lower limit "
                              f"{lo:g} deg, got {hi!r}")


def check_robot(robot: Mapping, key: str = "robot") -> dict:
    """A robot file (a plain mapping) checked: :data:`ROBOT`, then a DH file's inertias and joint limits
    (a URDF's inertias are checked where it is read, :func:`puma_bench.model.robots.model_from_urdf`).
    Returns the checked values (floats, lists); raises ConfigError naming the key."""
    data = ROBOT(robot, key)
    if data["source"] == "dh":
        _check_inertias(data, key)
        _check_joint_limits(data, key)
    return data
