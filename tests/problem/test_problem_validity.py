"""The realistic problem measures search, not its box: the digital loop against an independent
recursion, the stability box against the eigenvalues of the loop's state matrix, an interior
optimum, six live objectives on every robot."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from puma_bench.core.paths import load_group
from puma_bench.dynamics import kernel
from puma_bench.dynamics.simulation import closed_loop
from puma_bench.model.robots import robot_names
from puma_bench.model.scenario import inertia_ratio, load_scenario
from puma_bench.model.stability import characteristic_polynomial, spectral_radius, stability_box
from puma_bench.model.stable_gains import contains, max_sensitivity
from puma_bench.model.trajectory import Quintic
from puma_bench.problem.problem import decode, evaluate, reference_gains

T = 0.01


def state_matrix(kp: float, kd: float, delay: int, velocity: str) -> np.ndarray:
    """Augmented state matrix of the nominal loop, written out from the recursion (independent of
    the characteristic polynomial): state [e_k, v_k, e_(k-1), u_(k-1) .. u_(k-delay)]."""
    n = 3 + delay
    eye = np.eye(n)
    u_now = -kp * eye[0] + (-kd * eye[1] if velocity == "measured" else -kd / T * (eye[0] - eye[2]))
    u_applied = u_now if delay == 0 else eye[2 + delay]
    A = np.zeros((n, n))
    A[0] = eye[0] + T * eye[1] + 0.5 * T * T * u_applied
    A[1] = eye[1] + T * u_applied
    A[2] = eye[0]
    if delay:
        A[3] = u_now
        for i in range(1, delay):
            A[3 + i] = eye[2 + i]
    return A


@pytest.mark.parametrize("velocity", ["measured", "difference"])
@pytest.mark.parametrize("delay", [0, 1, 2])
def test_characteristic_polynomial_roots_are_the_state_matrix_eigenvalues(delay, velocity):
    rng = np.random.default_rng(delay)
    for kp, kd in rng.uniform([0, 0], [3000, 150], (5, 2)):
        eig = np.abs(np.linalg.eigvals(state_matrix(kp, kd, delay, velocity))).max()
        roots = np.roots(characteristic_polynomial(kp, kd, T, delay, velocity))
        # the state matrix has extra zero eigenvalues (the e_(k-1) slot with measured velocity)
        np.testing.assert_allclose(np.abs(roots).max(), eig, rtol=1e-9)
        np.testing.assert_allclose(spectral_radius(kp, kd, T, delay, velocity), eig, rtol=1e-9)


@pytest.mark.parametrize("velocity", ["measured", "difference"])
@pytest.mark.parametrize("delay", [0, 1])
def test_stability_box_is_the_bounding_box_of_the_stable_grid(delay, velocity):
    kp_max, kd_max = stability_box(T, delay, velocity)
    kps = np.linspace(0, 1.2 * kp_max, 121)
    kds = np.linspace(0, 1.2 * kd_max, 121)
    KP, KD = np.meshgrid(kps, kds, indexing="ij")
    rho = np.array([[np.abs(np.linalg.eigvals(state_matrix(a, b, delay, velocity))).max() for b in kds] for a in kps])
    stable = rho < 1
    assert stable.any()
    # every stable grid point lies in the box, and the box is tight to a grid step (+ 3-digit rounding)
    assert KP[stable].max() <= kp_max * (1 + 1e-3) and KD[stable].max() <= kd_max * (1 + 1e-3)
    assert KP[stable].max() >= kp_max - 1.5 * (kps[1] - kps[0])
    assert KD[stable].max() >= kd_max - 1.5 * (kds[1] - kds[0])


def test_the_realistic_box_follows_its_rule():
    """dt = 0.01 s, one period of delay, measured velocity: nominal kp <= 2490, kd <= 99.9 (cf. the
    facts measured for the issue: kp up to ~2,500, kd up to ~100), divided per joint by the
    model-to-plant inertia ratio and widened by the margin: the box rule of the former problem
    (conf/scenario/realistic_saturating.yaml; realistic has a stable gain space instead)."""
    sc = load_scenario("realistic_saturating")
    assert (sc.delay_periods, sc.velocity, sc.control, sc.dt) == (1, "measured", "zoh", 0.01)
    assert stability_box(0.01, 1, "measured") == (2490.0, 99.9)
    alpha = inertia_ratio(sc.controller_model, sc.plant_model, sc.reference, sc.dt)
    # the rated payload sits at the wrist centre: it loads joints 1-3 only
    np.testing.assert_allclose(alpha[3:], 1.0, atol=1e-12)
    assert np.all((alpha[:3] > 0.6) & (alpha[:3] < 0.8))
    want = 2.0 * np.r_[2490.0 / alpha, 99.9 / alpha]
    assert np.all(sc.gain_upper >= want) and np.all(sc.gain_upper <= want * 1.01)   # 3-digit round-up
    np.testing.assert_array_equal(sc.gain_upper, [6880, 6770, 7460, 4980, 4980, 4980, 276, 272, 300, 200, 200, 200])
    np.testing.assert_array_equal(sc.gain_lower, 0.0)
    np.testing.assert_array_equal(load_scenario("paper").gain_upper, 100.0)   # the paper keeps [0, 100]


def double_integrator_scenario(delay: int, velocity: str, resolution: float = 0.0):
    """Two joints (RZ then RY at the same point) carrying isotropic bodies centred on the joint axes:
    constant inertia, no Coriolis, no gravity torque, so with a perfect model the computed-torque
    loop is exactly one sampled double integrator per joint. (Two joints, not one: Pinocchio's
    batched calls do not take a one-joint model's (1, N) arrays.)"""
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j1")
    model.appendBodyToJoint(j1, pin.Inertia(2.0, np.zeros(3), 0.05 * np.eye(3)), pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3.Identity(), "j2")
    model.appendBodyToJoint(j2, pin.Inertia(1.0, np.zeros(3), 0.02 * np.eye(3)), pin.SE3.Identity())
    model.armature = np.array([0.4, 0.1])
    base = load_scenario("ideal")
    return dataclasses.replace(
        base, control="zoh", delay_periods=delay, velocity=velocity, encoder_resolution=resolution,
        controller_model=model, plant_models=(model.copy(),), friction=None, torque_limit=None, substeps=2,
        reference=Quintic(np.array([-0.4, 0.2]), np.array([0.7, -0.5]), 1.0), n_samples=150,
        gain_lower=np.zeros(4), gain_upper=np.array([1e4, 1e4, 300.0, 300.0]), hv_reference=np.ones(2))


def recursion_iae(sc, joint: int, kp: float, kd: float) -> float:
    """The digital loop of one joint written as its own recursion (exact for a double integrator
    under ZOH)."""
    res = sc.encoder_resolution

    def ref(t):
        return (x[joint] for x in sc.reference(t))

    def quant(q):
        return q if res == 0 else res * np.floor(q / res + 0.5)

    q, v = sc.reference.q_initial[joint], 0.0
    qm_prev = quant(q)
    qd0, vd0, ad0 = ref(0.0)
    hold = [ad0 + kd * (vd0 - 0.0) + kp * (qd0 - qm_prev)] * sc.delay_periods
    iae = 0.0
    for k in range(sc.n_samples):
        qd, vd, ad = ref(k * T)
        qm = quant(q)
        vm = v if sc.velocity == "measured" else (qm - qm_prev) / T
        qm_prev = qm
        hold.append(ad + kd * (vd - vm) + kp * (qd - qm))
        u = hold.pop(0)
        q, v = q + T * v + 0.5 * T * T * u, v + T * u
        iae += abs(next(ref((k + 1) * T)) - q)
    return iae


@pytest.mark.parametrize("delay, velocity, resolution", [(0, "measured", 0.0), (1, "measured", 0.0),
                                                         (2, "difference", 0.0), (1, "difference", 1e-3)])
def test_digital_loop_equals_its_recursion_in_both_evaluators(delay, velocity, resolution):
    sc = double_integrator_scenario(delay, velocity, resolution)
    kp_max, kd_max = stability_box(T, delay, velocity)
    X = np.random.default_rng(delay).uniform(0, [kp_max, kp_max, kd_max, kd_max], (200, 4))
    rho = spectral_radius(X[:, :2], X[:, 2:], T, delay, velocity).max(1)
    X = X[rho < 0.99][:4]   # stable gains across the region: no divergence penalty
    assert len(X) == 4
    want = [[recursion_iae(sc, j, x[j], x[2 + j]) for j in range(2)] for x in X]
    np.testing.assert_allclose(closed_loop(sc, X).iae, want, rtol=1e-9)
    np.testing.assert_allclose(kernel.closed_loop(sc, X).iae, want, rtol=1e-9)


def test_box_edge_separates_bounded_from_growing_error_in_simulation():
    """On the exact double-integrator loop the stability boundary of the box rule is real: just inside it the
    error dies out, just outside it grows (the IAE of the last 0.5 s against the first)."""
    sc = dataclasses.replace(double_integrator_scenario(1, "measured"), n_samples=600)
    late = dataclasses.replace(sc, n_samples=550)
    kd = 50.0
    kps = np.linspace(1000, 4000, 3001)
    edge = kps[np.argmax(spectral_radius(kps, kd, T, 1, "measured") >= 1)]
    X = np.array([[0.97 * edge, 0.97 * edge, kd, kd], [1.03 * edge, 1.03 * edge, kd, kd]])
    tail = kernel.closed_loop(sc, X).iae - kernel.closed_loop(late, X).iae   # IAE over the last 50 samples
    assert np.all(tail[0] < 1e-3) and np.all(tail[1] > 1000 * tail[0]), tail   # decaying vs growing


def test_uniform_gains_have_an_interior_optimum_and_far_gains_are_worse():
    # the former problem's box (realistic's space is bounded by its margins: tests/model/test_stable_gains.py)
    sc = load_scenario("realistic_saturating")
    kp_max, kd_max = sc.gain_upper[:6].min(), sc.gain_upper[6:].min()   # the family stays in every joint's box
    kps = np.linspace(0.02, 1.0, 99) * kp_max
    X = np.column_stack([np.repeat(kps[:, None], 6, 1), np.repeat(2 * np.sqrt(kps)[:, None], 6, 1)])
    S = evaluate(X, sc).sum(1)
    i = int(S.argmin())
    assert 0 < i < len(kps) - 1                       # a minimum inside the family, not at its ends
    assert kps[i] < 0.9 * kp_max and 2 * np.sqrt(kps[i]) < 0.9 * kd_max   # not within 10 % of the upper corner
    kp_max, kd_max = sc.gain_upper[:6].max(), sc.gain_upper[6:].max()
    far = np.r_[np.full(6, 10 * kp_max), np.full(6, 10 * kd_max)]
    F_far, div = evaluate(far, sc, allow_out_of_bounds=True, return_diverged=True)
    assert div[0] or F_far.sum() > S[i]
    far_sqrt = np.r_[np.full(6, 10 * kp_max), np.full(6, 2 * np.sqrt(10 * kp_max))]
    assert evaluate(far_sqrt, sc, allow_out_of_bounds=True).sum() > S[i]


@pytest.mark.parametrize("robot", robot_names())
def test_every_objective_is_alive_on_random_in_box_gains(robot):
    sc = load_scenario("realistic", robot=robot)
    X = decode(np.random.default_rng(0).uniform(size=(200, sc.n_var)), sc)   # uniform in the stable space
    F, div = evaluate(X, sc, robot=robot, return_diverged=True)
    assert not div.any()                                 # every point of the space is a stable loop
    span = np.ptp(F, axis=0)
    assert np.all(span > 0.1), span                     # > 0.5 mrad of mean error over the 200 samples


def test_paper_table1_lies_outside_the_stable_space_where_it_misses_the_margin():
    """The paper's hand-tuned gains (for another loop and trajectory) are stiffer on joints 1-3 than
    the margins allow: a maximum sensitivity above realistic's bound of 2 at some payload. Whatever
    IAE they win against the front is bought with robustness (the validity check lists them as a
    probe outside the space)."""
    sc = load_scenario("realistic")
    g = reference_gains("paper_table1")
    assert not contains(sc.space, g[None])[0]
    ms = max(max_sensitivity(a * g[j], a * g[6 + j], sc.dt, sc.delay_periods, sc.velocity)
             for j in range(3) for a in np.linspace(sc.space.alphas[j, 0], 1.0, 9))
    assert ms > load_group("scenario", "realistic")["gains"]["ms_max"]
