"""The robot files' check (puma_bench.core.robot_schema): every shipped file passes; each bad value is
one line naming its key, from Python and through the real command line before any folder exists; the
PUMA 560's published inertias pass only by the exceptions its file documents."""

from __future__ import annotations

import copy
import math
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from puma_bench.core import robot_schema as R
from puma_bench.core.paths import conf_dir, group_options, load_group
from puma_bench.core.settings import ConfigError
from puma_bench.model.robots import _check_urdf_inertias, load_robot, robot_data
from puma_bench.model.scenario import load_scenario


def _with(name: str, path: str, value=None, delete: bool = False) -> dict:
    """Robot file ``name`` with the value at the dotted ``path`` (list indices as numbers) replaced or deleted."""
    data = copy.deepcopy(load_group("robot", name))
    *parents, last = path.split(".")
    node = data
    for k in parents:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = int(last) if isinstance(node, list) else last
    if delete:
        del node[last]
    else:
        node[last] = value
    return data


def _message(data: dict) -> str:
    with pytest.raises(ConfigError) as err:
        robot_data(data)
    return str(err.value)


def test_every_shipped_robot_file_passes_and_holds_only_schema_keys():
    for name in group_options("robot"):
        cfg = load_group("robot", name)
        out = R.check_robot(cfg)
        variant = R.ROBOT.variants[cfg["source"]]
        required = {k for k, rule in variant.items() if not isinstance(rule, R.Optional)}
        assert set(out) == set(cfg) and required | {"source"} <= set(cfg) <= set(variant) | {"source"}, name
        assert load_robot(name).nv == len(cfg["dh"]["d"] if cfg["source"] == "dh" else cfg["joints"])


@pytest.mark.parametrize("name, path, value, message", [
    # the examples
    ("puma560", "mass.1", -17.4, "robot.mass.1 must be a finite number in [0, inf), got -17.4"),
    ("puma560", "gear_ratio.2", 0, "robot.gear_ratio.2 must be a finite number other than 0, got 0"),
    ("puma560", "motor_inertia.0", -2e-4, "robot.motor_inertia.0 must be a finite number in [0, inf), got -0.0002"),
    ("puma560", "inertia.1", [0.13, 0.524, 0.539, 0.6, 0.0, 0.0],   # eigenvalues -0.30, 0.54, 0.96
     "robot.inertia.1 must be positive definite for a body of mass 17.4 kg (principal moments > 0; here "
     "-0.304513, 0.539, 0.958513), and no exception waives a negative principal moment, got "
     "[0.13, 0.524, 0.539, 0.6, 0.0, 0.0]"),
    ("puma560", "inertia.4", [0.3e-3, 0.4e-3, 0.9e-3, 0.0, 0.0, 0.0],
     "robot.inertia.4 must be a tensor whose principal moments meet the triangle inequality (I1 + I2 >= I3 in "
     "every order; here 0.0003 + 0.0004 < 0.0009), or link 5 listed in robot.inertia_exceptions with "
     "triangle_inequality and the reason, got [0.0003, 0.0004, 0.0009, 0.0, 0.0, 0.0]"),
    # NaN or inf in any key
    ("puma560", "coulomb_friction_pos.0", math.nan, "robot.coulomb_friction_pos.0 must be a finite number in [0, inf), "
                                                    "got nan"),
    ("puma560", "coulomb_friction_neg.3", -math.inf, "robot.coulomb_friction_neg.3 must be a finite number in "
                                                     "(-inf, 0], got -inf"),
    ("puma560", "viscous_friction.5", math.inf, "robot.viscous_friction.5 must be a finite number in [0, inf), "
                                                "got inf"),
    ("puma560", "com.2.1", math.nan, "robot.com.2.1 must be a finite number, got nan"),
    ("puma560", "inertia.3.0", math.nan, "robot.inertia.3.0 must be a finite number, got nan"),
    ("puma560", "dh.a.1", math.inf, "robot.dh.a.1 must be a finite number, got inf"),
    ("puma560", "gravity.2", math.nan, "robot.gravity.2 must be a finite number, got nan"),
    ("puma560", "gear_ratio.0", math.nan, "robot.gear_ratio.0 must be a finite number other than 0, got nan"),
    ("puma560", "joint_limits_deg.lower.0", -math.inf, "robot.joint_limits_deg.lower.0 must be a finite number, "
                                                       "got -inf"),
    ("puma560", "trajectories.paper.q_final_deg.1", math.nan, "robot.trajectories.paper.q_final_deg.1 must be a "
                                                              "finite number, got nan"),
    ("puma560", "reference_gains.paper_table1.kp.0", math.nan, "robot.reference_gains.paper_table1.kp.0 must be a "
                                                               "finite number in [0, inf), got nan"),
    ("ur5", "friction.coulomb_pos.0", math.nan, "robot.friction.coulomb_pos.0 must be a finite number in [0, inf), "
                                                "got nan"),
    ("ur5", "armature.2", math.inf, "robot.armature.2 must be a finite number in [0, inf), got inf"),
    # signs, ranges, lengths
    ("puma560", "coulomb_friction_neg.0", 0.435, "robot.coulomb_friction_neg.0 must be a finite number in (-inf, 0], "
                                                 "got 0.435"),
    ("ur5", "friction.coulomb_neg.0", 1.5, "robot.friction.coulomb_neg.0 must be a finite number in (-inf, 0], "
                                           "got 1.5"),
    ("puma560", "torque_limits.1", 0.0, "robot.torque_limits.1 must be a finite number in (0, inf), got 0.0"),
    ("panda", "torque_rate_limits.6", -1.0, "robot.torque_rate_limits.6 must be a finite number in (0, inf), "
                                            "got -1.0"),
    ("puma560", "trajectories.all_joints.duration", 0.0, "robot.trajectories.all_joints.duration must be a finite "
                                                         "number in (0, inf), got 0.0"),
    ("z1", "rated_payload", -2.0, "robot.rated_payload must be a finite number in [0, inf), got -2.0"),
    ("puma560", "joint_limits_deg.upper.1", -45.0, "robot.joint_limits_deg.upper.1 must be a finite number above the "
                                                   "lower limit -45 deg, got -45.0"),
    ("puma560", "mass", [1.0] * 5, "robot.mass must be a list of 6 items, one per joint (robot.dh.d has 6), "
                                   "got [1.0, 1.0, 1.0, 1.0, 1.0]"),
    ("ur10", "torque_limits", [1.0] * 7, "robot.torque_limits must be a list of 6 items, one per joint "
                                         "(robot.joints has 6), got [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]"),
    ("puma560", "dh.offset.1", 0.1, "robot.dh.offset.1 must be 0 (DH joint offsets other than 0 are not supported), "
                                    "got 0.1"),
    ("puma560", "source", "sdf", "robot.source must be one of dh, urdf, got 'sdf'"),
])
def test_each_bad_value_is_one_line_naming_its_key(name, path, value, message):
    assert _message(_with(name, path, value)) == message


def test_an_unknown_or_missing_key_is_named():
    assert _message({**load_group("robot", "puma560"), "mas": 1.0}) == \
        "unknown key 'robot.mas' (robot.source = dh): nothing reads it; did you mean mass?"
    assert _message(_with("ur5", "armature", delete=True)).startswith("robot.armature is missing (robot.source = urdf)")
    assert _message({**load_group("robot", "ur5"), "inertia_exceptions": []}).startswith(
        "unknown key 'robot.inertia_exceptions' (robot.source = urdf)")


def test_a_bad_robot_value_is_blamed_on_its_key_when_a_scenario_is_loaded():
    """Formerly "all 1000 random gain vectors diverged": the friction's NaN reached the simulation."""
    bad = _with("puma560", "coulomb_friction_pos.0", math.nan)
    with pytest.raises(ConfigError, match=r"^robot.coulomb_friction_pos.0 must be a finite number in \[0, inf\), "
                                          r"got nan$"):
        load_scenario("realistic", robot=bad)
    with pytest.raises(ConfigError, match=r"^robot.mass.1 must be"):
        load_robot(_with("puma560", "mass.1", -17.4))


def test_the_puma_exceptions_are_needed_and_the_only_ones():
    excepted = {(name, e["link"]) for name in group_options("robot")
                for e in load_group("robot", name).get("inertia_exceptions", [])}
    assert excepted == {("puma560", 1), ("puma560", 3)}
    for e in load_group("robot", "puma560")["inertia_exceptions"]:
        assert len(e["reason"]) > 100
    # link 3: the published inertia (0.066, 0.086, 0.0125) breaks the triangle inequality
    without3 = _with("puma560", "inertia_exceptions.1", delete=True)
    assert _message(without3) == (
        "robot.inertia.2 must be a tensor whose principal moments meet the triangle inequality (I1 + I2 >= I3 in "
        "every order; here 0.0125 + 0.066 < 0.086), or link 3 listed in robot.inertia_exceptions with "
        "triangle_inequality and the reason, got [0.066, 0.086, 0.0125, 0.0, 0.0, 0.0]")
    # link 1: massless, only the moment about its joint axis
    assert _message(_with("puma560", "inertia_exceptions.0", delete=True)).startswith(
        "robot.inertia.0 must be the zero tensor for a massless body (principal moments here 0, 0, 0.35), or link 1 "
        "listed in robot.inertia_exceptions with positive_definite")
    assert _message(_with("puma560", "inertia_exceptions.0.waive", ["positive_definite"])).startswith(
        "robot.inertia.0 must be a tensor whose principal moments meet the triangle inequality")


def test_an_exception_must_name_a_rule_its_link_breaks():
    assert _message(_with("puma560", "inertia_exceptions.1.waive", ["positive_definite", "triangle_inequality"])) == (
        "robot.inertia_exceptions.1.waive must name only rules that link 3's inertia breaks (triangle_inequality), "
        "got ['positive_definite', 'triangle_inequality']")
    assert _message(_with("puma560", "inertia_exceptions.1.link", 2)).startswith(
        "robot.inertia_exceptions.1.waive must name only rules that link 2's inertia breaks (none)")
    assert _message(_with("puma560", "inertia_exceptions.1.link", 7)) == \
        "robot.inertia_exceptions.1.link must be an integer in [1, 6], got 7"
    assert _message(_with("puma560", "inertia_exceptions.1.link", 1)) == \
        "robot.inertia_exceptions.1.link must be a link not excepted before, got 1"
    assert _message(_with("puma560", "inertia_exceptions.1.waive", ["balance"])).startswith(
        "robot.inertia_exceptions.1.waive must be a non-empty list of distinct names out of positive_definite, "
        "triangle_inequality")


def test_a_negative_principal_moment_is_never_waived():
    data = _with("puma560", "inertia.2", [0.066, 0.086, -0.0125, 0.0, 0.0, 0.0])
    assert _message(data).startswith("robot.inertia.2 must be positive definite for a body of mass 4.8 kg "
                                     "(principal moments > 0; here -0.0125, 0.066, 0.086), and no exception waives")


def test_the_inertia_rules_can_fail_and_pass():
    rot = pin.utils.rotate("z", 0.3) @ pin.utils.rotate("x", 0.7)

    def faults(mass, diag):
        t = rot @ np.diag(diag) @ rot.T   # off the principal axes: the eigenvalues carry rounding
        six = [t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[1, 2], t[0, 2]]
        return set(R.inertia_faults(mass, R.principal_moments(six)))

    assert faults(1.0, [1.0, 2.0, 2.5]) == set()
    assert faults(1.0, [1.0, 2.0, 3.0]) == set()                     # a flat plate: I1 + I2 = I3
    assert faults(1.0, [0.0, 2.0, 2.0]) == {"positive_definite"}     # a thin rod has no rigid-body inertia
    assert faults(1.0, [-0.5, 2.0, 2.0]) == {"positive_definite", "triangle_inequality"}
    assert faults(1.0, [0.5, 1.0, 2.0]) == {"triangle_inequality"}
    assert faults(0.0, [0.0, 0.0, 0.0]) == set()                     # a massless body without inertia
    assert faults(0.0, [0.1, 0.1, 0.1]) == {"positive_definite"}


def test_a_urdf_body_that_is_not_rigid_is_named():
    model = load_robot("ur5")
    _check_urdf_inertias(model, "ur_description/urdf/ur5_robot.urdf")   # the shipped URDFs pass
    model.inertias[2] = pin.Inertia(1.0, np.zeros(3), np.diag([0.1, 0.1, 0.5]))
    with pytest.raises(ConfigError) as err:
        _check_urdf_inertias(model, "ur_description/urdf/ur5_robot.urdf")
    assert str(err.value).startswith("robot.urdf must be a URDF of rigid bodies, got 'ur_description/urdf/ur5_robot."
                                     "urdf': the inertia of the body of shoulder_lift_joint must be a tensor whose "
                                     "principal moments meet the triangle inequality")


def _cli(tmp_path, *args):
    run_dir = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "puma_bench", "experiment=smoke", "tracking=none", *args,
                           f"hydra.run.dir={run_dir}"], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    return proc, run_dir


@pytest.mark.parametrize("args, message", [
    (["robot.mass.1=-17.4"], "robot.mass.1 must be a finite number in [0, inf), got -17.4"),
    (["scenario.plant.friction=true", "robot.coulomb_friction_pos.0=nan"],
     "robot.coulomb_friction_pos.0 must be a finite number in [0, inf), got nan"),
])
def test_the_command_line_refuses_a_bad_robot_value_before_any_folder(tmp_path, args, message):
    proc, run_dir = _cli(tmp_path, *args)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert proc.stderr.splitlines() == [f"puma_bench: error: {message}"]
    assert not run_dir.exists()


def test_the_command_line_refuses_a_robot_file_of_ones_own(tmp_path):
    """A robot file through hydra.searchpath: its link-2 inertia breaks the triangle inequality."""
    conf = tmp_path / "conf" / "robot"
    conf.mkdir(parents=True)
    text = (conf_dir() / "robot" / "puma560.yaml").read_text()
    assert "  - [0.13, 0.524, 0.539, 0.0, 0.0, 0.0]\n" in text
    (conf / "mine.yaml").write_text(text.replace("name: puma560", "name: mine")
                                    .replace("  - [0.13, 0.524, 0.539, 0.0, 0.0, 0.0]\n",
                                             "  - [0.13, 0.524, 0.839, 0.0, 0.0, 0.0]\n"))
    proc, run_dir = _cli(tmp_path, "robot=mine", f"hydra.searchpath=[file://{tmp_path / 'conf'}]")
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert proc.stderr.splitlines() == [
        "puma_bench: error: robot.inertia.1 must be a tensor whose principal moments meet the triangle inequality "
        "(I1 + I2 >= I3 in every order; here 0.13 + 0.524 < 0.839), or link 2 listed in robot.inertia_exceptions "
        "with triangle_inequality and the reason, got [0.13, 0.524, 0.839, 0.0, 0.0, 0.0]"]
    assert not run_dir.exists()
