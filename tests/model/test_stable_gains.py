"""The stable gain space of `realistic`: every decoded gain meets the margins for every payload, the
square's faces are the margins, the map is one to one, and the worst case over the plant variants."""

import dataclasses

import numpy as np
import pytest

from puma_bench.core.paths import load_group
from puma_bench.model import stable_gains
from puma_bench.model.scenario import inertia_ratios, load_scenario
from puma_bench.model.stability import characteristic_polynomial, spectral_radius
from puma_bench.problem.problem import decode, encode, evaluate, simulate

ROBOTS = ["puma560", "ur5", "ur10", "panda", "z1"]
FINE_FREQ = 8 * stable_gains.FREQUENCIES     # an independent, 8 times finer frequency grid
FINE_ALPHAS = 41                              # inertia ratios checked per joint (the space uses 33)
MS_MAX = load_group("scenario", "realistic")["gains"]["ms_max"]


def square_points(n: int, rng) -> np.ndarray:
    """Unit-square points: random inside, on every face and at the corners."""
    inner = rng.uniform(size=(100, 2 * n))
    faces = rng.uniform(size=(4 * 25, 2 * n))
    for k in range(4):                       # u = 0, u = 1, v = 0, v = 1 on every joint
        faces[25 * k: 25 * (k + 1), (k // 2) * n:(k // 2 + 1) * n] = k % 2
    corners = rng.integers(0, 2, size=(16, 2 * n)).astype(float)
    return np.vstack([inner, faces, corners])


def joint_margins(sc, G, j):
    """(Ms, root radius) of joint j's nominal loop for each gain row at FINE_ALPHAS inertia ratios of
    the plant variants' range (recomputed here from the models, not taken from the space)."""
    ratios = np.array([inertia_ratios(sc.controller_model, p, sc.reference, sc.dt) for p in sc.plant_models])
    al = np.linspace(ratios[..., j].min(), ratios[..., j].max(), FINE_ALPHAS)
    kp, kd = G[:, j][:, None] * al, G[:, sc.n_joints + j][:, None] * al
    ms = np.vstack([stable_gains.max_sensitivity(kp[i:i + 20], kd[i:i + 20], sc.dt, sc.delay_periods, sc.velocity,
                                                 n_freq=FINE_FREQ) for i in range(0, len(kp), 20)])
    return ms, spectral_radius(kp, kd, sc.dt, sc.delay_periods, sc.velocity)


@pytest.mark.parametrize("robot", ROBOTS)
def test_decoded_gains_meet_the_margins_for_every_payload(robot):
    sc = load_scenario("realistic", robot=robot)
    n = sc.n_joints
    U = square_points(n, np.random.default_rng(1))
    G = decode(U, sc)
    margins = stable_gains.base_region.cache_info()   # built once per process
    assert margins.currsize >= 1
    rho_max = 0.02 ** (sc.dt / (sc.n_samples * sc.dt - sc.reference.duration))
    for j in range(n):
        ms, rho = joint_margins(sc, G, j)
        assert ms.max() <= MS_MAX * (1 + 2e-3), (robot, j, ms.max())
        assert rho.max() <= rho_max + 1e-7, (robot, j, rho.max())   # interpolation at the closing ends
    # the roots of P by numpy.roots for a few points, against the companion-matrix radius used above
    for i in range(0, len(G), 97):
        P = characteristic_polynomial(G[i, 0], G[i, n], sc.dt, sc.delay_periods, sc.velocity)
        assert np.abs(np.roots(P)).max() == pytest.approx(
            spectral_radius(G[i, 0], G[i, n], sc.dt, sc.delay_periods, sc.velocity), abs=1e-9)


def test_the_faces_of_the_square_are_the_margins():
    """On every face some margin is active at some payload (max of Ms / ms_max and rho / rho_max is 1),
    and just outside a face (the map continued by 2 %) some margin is violated."""
    sc = load_scenario("realistic")
    n = sc.n_joints
    rho_max = 0.02 ** (sc.dt / (sc.n_samples * sc.dt - sc.reference.duration))
    rng = np.random.default_rng(2)
    for face in ("u0", "u1"):
        U = rng.uniform(0.05, 0.95, size=(30, 2 * n))
        U[:, :n] = 0.0 if face == "u0" else 1.0
        G = decode(U, sc)
        out = G.copy()
        lo, hi = stable_gains.kp_interval(sc.space, G[:, n:])
        out[:, :n] = (lo - 0.02 * (hi - lo)) if face == "u0" else (hi + 0.02 * (hi - lo))
        for j in range(n):
            ms, rho = joint_margins(sc, G, j)
            active = np.maximum(ms / MS_MAX, rho / rho_max).max(1)
            np.testing.assert_allclose(active, 1.0, atol=3e-3, err_msg=f"{face} joint {j + 1}")
            ms, rho = joint_margins(sc, out, j)
            assert (np.maximum(ms / MS_MAX, rho / rho_max).max(1) > 1 + 1e-4).all(), (face, j)


def test_encode_inverts_decode_and_refuses_gains_outside():
    sc = load_scenario("realistic")
    n = sc.n_joints
    U = np.random.default_rng(3).uniform(0.001, 0.999, size=(500, 2 * n))
    np.testing.assert_allclose(encode(decode(U, sc), sc), U, atol=1e-9)
    G = decode(U[:5], sc)
    G[:, 0] *= 3.0                                   # joint 1 three times stiffer: outside
    with pytest.raises(ValueError, match="outside the stable gain space"):
        evaluate(G, sc)
    assert np.isfinite(evaluate(G, sc, allow_out_of_bounds=True)).all()
    with pytest.raises(ValueError, match="inside their box"):
        decode(np.full((1, 2 * n), 1.5), sc)


def test_the_payload_range_is_every_variant_along_the_trajectory():
    """PUMA 560: the 2.5 kg rated payload makes joints 1-3 heavier (alpha 0.67-0.74), the wrist
    not (its point mass sits on the wrist centre); unloaded, alpha = 1 on every joint."""
    sc = load_scenario("realistic")
    assert len(sc.plant_models) == 2
    lo, hi = sc.space.alphas[:, 0], sc.space.alphas[:, -1]
    np.testing.assert_allclose(hi, 1.0, atol=1e-12)
    np.testing.assert_allclose(lo, [0.7245, 0.7361, 0.6676, 1, 1, 1], atol=1e-4)


@pytest.mark.parametrize("evaluator", ["numba", "pinocchio"])
def test_worst_case_is_the_maximum_of_separate_evaluations(evaluator):
    sc = load_scenario("realistic")
    U = np.random.default_rng(4).uniform(size=(24, 12))
    G = decode(U, sc)
    both = simulate(G, sc, evaluator=evaluator)
    single = [simulate(G, dataclasses.replace(sc, plant_models=(p,)), evaluator=evaluator) for p in sc.plant_models]
    np.testing.assert_array_equal(both.iae, np.maximum(single[0].iae, single[1].iae))
    np.testing.assert_array_equal(both.iae_variants, np.stack([s.iae for s in single]))
    np.testing.assert_array_equal(both.diverged, single[0].diverged | single[1].diverged)
    assert (single[0].iae != single[1].iae).any()    # the variants differ: the worst case is not one of them
