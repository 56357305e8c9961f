"""The numba kernel against the Pinocchio reference path (same algorithm -> same numbers)."""

import dataclasses
import os

import numpy as np
import pinocchio as pin
import pytest

from puma_bench.dynamics import kernel
from puma_bench.dynamics.simulation import RowDynamics, closed_loop
from puma_bench.model.robots import puma560
from puma_bench.model.scenario import load_scenario
from puma_bench.model.trajectory import Quintic
from puma_bench.problem.problem import decode, simulate

SCENARIOS = ("ideal", "paper", "realistic")


def assert_same(res_k, res_p, rtol=1e-9, atol=1e-12):
    np.testing.assert_array_equal(res_k.diverged, res_p.diverged)
    np.testing.assert_allclose(res_k.iae, res_p.iae, rtol=rtol, atol=atol)


def random_gains(sc, N, seed):
    # a stable gain space: anywhere in it; a box: its lower 40 % (the upper part of realistic_saturating's
    # box holds unstable loops that chatter on torque saturation, where rounding differences between two
    # exact evaluators grow chaotically)
    rng = np.random.default_rng(seed)
    if sc.space is not None:
        return decode(rng.uniform(size=(N, sc.n_var)), sc)
    return rng.uniform(sc.gain_lower, 0.4 * sc.gain_upper, (N, sc.n_var))


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("N", [1, 13])
def test_kernel_matches_pinocchio(name, N):
    sc = load_scenario(name)
    X = random_gains(sc, N, seed=N)
    assert_same(kernel.closed_loop(sc, X), closed_loop(sc, X))


def test_kernel_two_threads_and_problem_dispatch():
    sc = load_scenario("realistic")
    X = random_gains(sc, 21, seed=3)
    ref = closed_loop(sc, X)
    assert_same(kernel.closed_loop(sc, X, num_threads=2), ref)
    assert_same(simulate(X, sc, evaluator="numba"), ref)


@pytest.mark.parametrize("payload", [0.7, 4.3])
def test_kernel_random_payload(payload):
    sc = dataclasses.replace(load_scenario("realistic"), plant_models=(puma560(payload=payload),))
    X = random_gains(sc, 9, seed=int(payload * 10))
    assert_same(kernel.closed_loop(sc, X), closed_loop(sc, X))


def ur5_scenario():
    from example_robot_data import load

    model = load("ur5").model
    base = load_scenario("realistic")
    n = model.nv
    return dataclasses.replace(
        base, robot="ur5", controller_model=model, plant_models=(model,), friction=None, space=None,
        torque_limit=np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0]),
        reference=Quintic(np.array([0.0, -1.2, 1.0, -0.5, 0.3, 0.0]), np.array([0.8, -0.6, 0.2, 0.4, -0.5, 1.0]), 1.0),
        gain_lower=np.zeros(2 * n), gain_upper=np.full(2 * n, 100.0), hv_reference=np.ones(n),
    )


def test_kernel_ur5_generic_axes():
    sc = ur5_scenario()
    assert kernel.supports(sc)
    X = random_gains(sc, 10, seed=5)
    assert_same(kernel.closed_loop(sc, X), closed_loop(sc, X))


@pytest.mark.parametrize("which", ["puma", "ur5"])
def test_rnea_aba_match_pinocchio(which):
    from example_robot_data import load

    model = puma560(payload=1.3) if which == "puma" else load("ur5").model
    data = model.createData()
    tab = kernel.extract_tables(model)
    rng = np.random.default_rng(7)
    N, n = 11, model.nv
    q, v, a = (rng.uniform(-3, 3, (N, n)) for _ in range(3))
    tau_ref = np.array([pin.rnea(model, data, q[i], v[i], a[i]) for i in range(N)])
    np.testing.assert_allclose(kernel.rnea_batch(tab, q, v, a), tau_ref, rtol=1e-12, atol=1e-12)
    tau = rng.uniform(-20, 20, (N, n))
    qdd_ref = np.array([pin.aba(model, data, q[i], v[i], tau[i]) for i in range(N)])
    np.testing.assert_allclose(kernel.aba_batch(tab, q, v, tau), qdd_ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["realistic-unsaturated", "paper"])
def test_divergence_flags_and_penalty(name):
    # realistic itself never diverges: saturation bounds the torque (kd = 1000 only chatters);
    # without saturation its zoh loop is unstable for kd = 1000; paper's RK4 (h = 2.5 ms) for kd = 5000
    if name == "paper":
        sc, kd_bad = load_scenario("paper"), 5000.0
    else:
        sc, kd_bad = dataclasses.replace(load_scenario("realistic_boxbound"), torque_limit=None), 1000.0
    X = random_gains(sc, 12, seed=11)
    X[::2, 6:] = kd_bad
    res_p = closed_loop(sc, X)
    res_k = kernel.closed_loop(sc, X)
    assert res_p.diverged[::2].all() and not res_p.diverged[1::2].any()
    assert_same(res_k, res_p)
    assert (res_k.iae[res_k.diverged] == sc.penalty).all()


def test_sincos_tanh_accuracy():
    x = np.r_[np.linspace(-12, 12, 200001), np.random.default_rng(0).uniform(-1e3, 1e3, 10000),
              0.0, -0.0, 1e-300, np.pi / 4, np.pi / 2, np.pi]
    s, c, t = kernel.sincos_batch(x)
    ulp = np.spacing(1.0)
    np.testing.assert_allclose(s, np.sin(x), rtol=0, atol=2 * ulp)
    np.testing.assert_allclose(c, np.cos(x), rtol=0, atol=2 * ulp)
    np.testing.assert_allclose(t, np.tanh(x), rtol=0, atol=2 * ulp)
    xs = np.geomspace(1e-12, 1.0, 1000)
    np.testing.assert_allclose(kernel.sincos_batch(xs)[0], np.sin(xs), rtol=4 * ulp, atol=0)
    np.testing.assert_allclose(kernel.sincos_batch(xs)[2], np.tanh(xs), rtol=4 * ulp, atol=0)
    assert np.isnan(kernel.sincos_batch(np.array([np.nan]))[2]).all()


def test_unsupported_model_prismatic():
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j1")
    model.appendBodyToJoint(j1, pin.Inertia.Random(), pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelPX(), pin.SE3.Identity(), "j2")
    model.appendBodyToJoint(j2, pin.Inertia.Random(), pin.SE3.Identity())
    sc = dataclasses.replace(load_scenario("realistic"), plant_models=(model,), controller_model=model)
    assert not kernel.supports(sc)
    with pytest.raises(ValueError, match="JointModelPX"):
        kernel.closed_loop(sc, np.ones((2, 4)))
    assert kernel.unsupported_reason(puma560()) is None


def test_loop_baseline_is_honest():
    sc = load_scenario("realistic")
    X = random_gains(sc, 3, seed=2)   # in-box gains (out-of-box kd chatter chaotically on saturation)
    res_l, res_b = closed_loop(sc, X, dynamics=RowDynamics), closed_loop(sc, X)
    assert_same(res_l, res_b, rtol=1e-12)


def test_cache_check_tells_a_cold_start_from_a_cached_one(tmp_path):
    """In a fresh NUMBA_CACHE_DIR the kernel is not cached until a first process compiles it; a
    second process then finds it (what the CLI's "compiling ... (first run only)" relies on)."""
    import subprocess
    import sys

    code = ("from puma_bench.dynamics import kernel; before = kernel.is_compiled_cached(); kernel.warmup(); "
            "print(before, kernel.is_compiled_cached())")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
            for _ in range(2)]
    assert [r.stdout.split() for r in runs] == [["False", "True"], ["True", "True"]], [r.stderr[-500:] for r in runs]


def unaligned_chain(n=4, seed=0):
    """A random serial chain of RevoluteUnaligned joints (random axes, placements, inertias)."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    parent = 0
    for i in range(n):
        axis = rng.normal(size=3)
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3) * 0.3)
        parent = model.addJoint(
            parent, pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis)), placement, f"j{i}"
        )
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    model.armature = rng.uniform(0, 0.5, n)
    return model


def test_revolute_unaligned_dynamics():
    model = unaligned_chain()
    data = model.createData()
    tab = kernel.extract_tables(model)
    rng = np.random.default_rng(1)
    q, v, a = (rng.uniform(-3, 3, (5, model.nv)) for _ in range(3))
    tau_ref = np.array([pin.rnea(model, data, q[i], v[i], a[i]) for i in range(5)])
    qdd_ref = np.array([pin.aba(model, data, q[i], v[i], tau_ref[i]) for i in range(5)])
    np.testing.assert_allclose(kernel.rnea_batch(tab, q, v, a), tau_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(kernel.aba_batch(tab, q, v, tau_ref), qdd_ref, rtol=1e-12, atol=1e-11)
