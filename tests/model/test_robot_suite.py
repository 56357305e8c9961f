"""The suite of arms: every robot loads, its trajectory is sound, the kernel matches Pinocchio on it,
the back ends take its number of objectives, and a smoke suite runs end to end."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pinocchio as pin
import pytest

from puma_bench.core.paths import load_group
from puma_bench.dynamics import kernel
from puma_bench.model.robots import joint_friction, load_robot, robot_data, robot_names, torque_limits
from puma_bench.model.scenario import load_scenario
from puma_bench.optimise.backends import get_backend
from puma_bench.problem.interfaces import RunSpec
from puma_bench.problem.problem import batch_problem, decode, simulate
from puma_bench.run.results import read_summary

ROBOTS = ["puma560", "ur5", "ur10", "panda", "z1"]
N_JOINTS = {"puma560": 6, "ur5": 6, "ur10": 6, "panda": 7, "z1": 6}


def test_the_suite_has_every_robot():
    assert set(ROBOTS) <= set(robot_names())


@pytest.mark.parametrize("robot", ROBOTS)
def test_robot_loads_as_a_serial_revolute_chain(robot):
    model = load_robot(robot)
    n = N_JOINTS[robot]
    assert model.nq == model.nv == n and model.njoints == n + 1
    assert kernel.supports(load_scenario("realistic", robot=robot))
    assert [model.parents[i] for i in range(1, n + 1)] == list(range(n))
    data = robot_data(robot)
    assert model.existFrame(data["end_effector"])
    lim = torque_limits(robot)
    assert lim.shape == (n,) and np.all(lim > 0)
    fr = joint_friction(robot)
    assert np.all(fr.viscous >= 0) and np.all(fr.coulomb_pos >= 0) and np.all(fr.coulomb_neg <= 0)


def test_torque_limits_come_from_the_urdf_effort_limits():
    np.testing.assert_array_equal(torque_limits("ur5"), [150, 150, 150, 28, 28, 28])
    np.testing.assert_array_equal(torque_limits("ur10"), [330, 330, 150, 54, 54, 54])
    np.testing.assert_array_equal(torque_limits("panda"), [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_array_equal(torque_limits("z1"), [30, 60, 30, 30, 30, 30])


def test_panda_fingers_and_z1_gripper_are_locked():
    from puma_bench.model.robots import _urdf_path

    full = pin.buildModelFromUrdf(str(_urdf_path(robot_data("panda")["urdf"])))
    assert full.nq == 9 and load_robot("panda").nq == 7
    assert "panda_finger_joint1" not in load_robot("panda").names
    assert "jointGripper" not in load_robot("z1").names


@pytest.mark.parametrize("robot", ROBOTS)
def test_trajectory_moves_every_joint_inside_its_limits(robot):
    model = load_robot(robot)
    ref = load_scenario("realistic", robot=robot).reference
    assert np.all(np.abs(ref.q_final - ref.q_initial) > np.deg2rad(20))
    inside = [(q >= model.lowerPositionLimit) & (q <= model.upperPositionLimit) for q in (ref.q_initial, ref.q_final)]
    assert np.all(inside[0]) and np.all(inside[1]), robot
    if robot == "puma560":
        # findings about the paper's trajectory: joints 4 and 6 never move, and its q_f of joint 2
        # (-60 deg) lies beyond the PUMA 560's -45 deg limit
        paper = load_scenario("paper", robot=robot).reference
        assert np.flatnonzero(paper.q_final == paper.q_initial).tolist() == [3, 5]
        assert paper.q_final[1] < model.lowerPositionLimit[1] and paper.q_initial[1] <= model.upperPositionLimit[1]


@pytest.mark.parametrize("robot", ["ur5", "panda", "z1"])
def test_payload_at_end_effector_adds_its_weight_through_the_jacobian(robot):
    m = robot_data(robot)["rated_payload"]
    base, loaded = load_robot(robot), load_robot(robot, payload=m)
    fid = base.getFrameId(robot_data(robot)["end_effector"])
    q = load_scenario("realistic", robot=robot).reference.q_initial
    data = base.createData()
    J = pin.computeFrameJacobian(base, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    g0 = pin.computeGeneralizedGravity(base, base.createData(), q)
    g1 = pin.computeGeneralizedGravity(loaded, loaded.createData(), q)
    np.testing.assert_allclose(g1, g0 + J.T @ np.array([0, 0, m * 9.81]), atol=1e-9)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("scenario", ["ideal", "realistic"])
def test_kernel_matches_pinocchio_on_every_robot(robot, scenario):
    sc = load_scenario(scenario, robot=robot)
    # realistic: anywhere in its stable gain space, every plant variant. (A box with unstable loops
    # that chatter on torque saturation would let 1e-14 rounding differences grow chaotically; ideal's
    # box is checked in its lower 40 %, as before.)
    rng = np.random.default_rng(7)
    X = decode(rng.uniform(size=(9, sc.n_var)), sc) if sc.space is not None else \
        rng.uniform(sc.gain_lower, 0.4 * sc.gain_upper, (9, sc.n_var))
    fast = simulate(X, sc, evaluator="numba")
    ref = simulate(X, sc, evaluator="pinocchio")
    np.testing.assert_array_equal(fast.diverged_variants, ref.diverged_variants)
    np.testing.assert_allclose(fast.iae_variants, ref.iae_variants, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast.iae, ref.iae, rtol=1e-9, atol=1e-12)
    assert fast.iae_variants.shape[0] == len(sc.plant_models)
    assert fast.iae.shape == (9, N_JOINTS[robot])


@pytest.mark.parametrize("backend", ["pymoo", "deap"])
def test_back_ends_take_seven_objectives(backend):
    problem = batch_problem("realistic", robot="panda")
    assert problem.n_obj == 7 and problem.n_var == 14
    spec = RunSpec(algorithm=load_group("algorithm", "nsga2"), operators=load_group("operators", "realvalued"),
                   pop_size=8, n_gen=2, seed=0)
    res = get_backend(backend).run(problem, spec)
    assert res.F.shape == (8, 7) and res.X.shape == (8, 14)


def test_smoke_suite_end_to_end(tmp_path):
    sweep = tmp_path / "suite"
    cmd = [sys.executable, "-m", "puma_bench", f"output_root={tmp_path}", "experiment=suite", "seed=0",
           "pop_size=8", "n_gen=2", "tracking=none", "print_every=0", f"hydra.sweep.dir={sweep}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = [read_summary(p.parent) for p in sweep.rglob("summary.json")]
    assert sorted((r["robot"], r["operators"]) for r in runs) == sorted(
        (r, o) for r in ROBOTS for o in ("realvalued", "sbx_pm"))
    for r in runs:
        assert r["n_obj"] == N_JOINTS[r["robot"]] and len(r["hv_reference"]) == r["n_obj"]
    panda = next(p.parent for p in sweep.rglob("summary.json") if read_summary(p.parent)["robot"] == "panda")
    assert "iae7" in pd.read_parquet(panda / "population.parquet").columns
    report = (sweep / "report.md").read_text()
    for robot in ROBOTS:
        assert robot in report
