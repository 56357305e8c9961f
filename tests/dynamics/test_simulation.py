"""The closed loop against theory: zero error when model and plant match, closed form when they start apart."""

import dataclasses

import numpy as np
import pytest

from puma_bench.dynamics.simulation import friction_torque
from puma_bench.model.scenario import load_scenario
from puma_bench.model.stable_gains import contains
from puma_bench.problem.problem import decode, evaluate, reference_gains, simulate

EVALUATOR = "pinocchio"  # the reference path; the kernel is checked against it in test_kernel.py


def closed_form_iae(kp, kd, e0, dt=0.01, n=100):
    """IAE of e'' + kd e' + kp e = 0, e(0) = e0, e'(0) = 0, sampled at t_k = k dt, k = 1..n."""
    t = dt * np.arange(1, n + 1)
    disc = kd * kd - 4 * kp
    if kp == 0:
        e = np.full_like(t, e0)
    elif disc > 0:
        r1, r2 = (-kd + np.sqrt(disc)) / 2, (-kd - np.sqrt(disc)) / 2
        e = e0 * (r1 * np.exp(r2 * t) - r2 * np.exp(r1 * t)) / (r1 - r2)
    elif disc == 0:
        r = -kd / 2
        e = e0 * (1 - r * t) * np.exp(r * t)
    else:
        s, w = -kd / 2, np.sqrt(-disc) / 2
        e = e0 * np.exp(s * t) * (np.cos(w * t) - s / w * np.sin(w * t))
    return np.abs(e).sum()


def test_quintic_reference_is_rest_to_rest_and_consistent():
    sc = load_scenario("paper")
    ref = sc.reference
    q, v, a = ref(np.array([0.0, 1.0]))
    np.testing.assert_allclose(q, [ref.q_initial, ref.q_final], atol=1e-15)
    np.testing.assert_allclose(v, 0, atol=1e-15)
    np.testing.assert_allclose(a, 0, atol=1e-12)
    np.testing.assert_allclose(np.rad2deg(ref.q_initial), [-20, 60, -120, 0, -30, 0])
    np.testing.assert_allclose(np.rad2deg(ref.q_final), [20, -60, -60, 0, 30, 0])
    t = np.linspace(0.05, 0.95, 19)
    h = 1e-6
    qp, vp, _ = ref(t + h)
    qm, vm, _ = ref(t - h)
    q, v, a = ref(t)
    np.testing.assert_allclose(v, (qp - qm) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(a, (vp - vm) / (2 * h), atol=1e-6)
    # the midpoint of a quintic is halfway, at peak speed 15/8 D / tf
    qh, vh, _ = ref(0.5)
    np.testing.assert_allclose(qh, (ref.q_initial + ref.q_final) / 2, atol=1e-15)
    np.testing.assert_allclose(vh, 1.875 * (ref.q_final - ref.q_initial), atol=1e-14)


def test_ideal_tracking_error_is_zero_for_any_gains():
    rng = np.random.default_rng(0)
    X = np.vstack([rng.uniform(0, 100, (40, 12)), np.zeros(12), np.full(12, 100.0),
                   np.r_[np.full(6, 100.0), np.zeros(6)], np.r_[np.zeros(6), np.full(6, 100.0)]])
    F, diverged = evaluate(X, "ideal", evaluator=EVALUATOR, return_diverged=True)
    assert not diverged.any()
    assert F.max() < 1e-6


@pytest.mark.parametrize(
    "kp, kd",
    [
        (np.zeros(6), np.zeros(6)),                                        # no feedback: IAE = 100 |qi|
        (np.full(6, 100.0), np.full(6, 20.0)),                             # critically damped (kd^2 = 4 kp)
        (np.array([100, 50, 25, 10, 80, 1.0]), np.array([1, 5, 10, 100, 30, 50.0])),  # mixed regimes
        (np.array([90, 70, 40, 60, 100, 20.0]), np.array([0, 3, 12.6, 15, 0, 9.0])),  # undamped / oscillatory
        (np.zeros(6), np.full(6, 60.0)),                                   # kp = 0: error never decays
    ],
)
def test_paper_scenario_matches_closed_form(kp, kd):
    sc = load_scenario("paper")
    F = evaluate(np.r_[kp, kd], "paper", evaluator=EVALUATOR)[0]
    qi = sc.reference.q_initial
    expected = np.array([closed_form_iae(kp[j], kd[j], qi[j]) for j in range(6)])
    moving = np.abs(qi) > 0
    np.testing.assert_allclose(F[moving], expected[moving], rtol=1e-4)
    # joints 4 and 6 start on their (constant) trajectory and never leave it
    assert not moving[3] and not moving[5]
    assert np.all(F[~moving] < 1e-12)


@pytest.mark.parametrize("hold", [1.0, 2.5])
def test_the_settling_window_in_the_paper_setting_matches_the_closed_form(hold):
    """The error after the motion counts: with the window lengthened by a hold at q_f, every IAE is
    still the closed form of e'' + kd e' + kp e = 0 (the reference's motion does not enter the error
    dynamics of an exact computed-torque loop), now summed over the motion and the hold."""
    sc = load_scenario("paper")
    n = int(round((sc.reference.duration + hold) / sc.dt))
    held = dataclasses.replace(sc, n_samples=n)
    kp, kd = np.array([100, 50, 25, 10, 80, 1.0]), np.array([1, 5, 10, 100, 30, 50.0])
    F = evaluate(np.r_[kp, kd], held, evaluator=EVALUATOR)[0]
    qi = sc.reference.q_initial
    moving = np.abs(qi) > 0
    expected = np.array([closed_form_iae(kp[j], kd[j], qi[j], n=n) for j in range(6)])
    np.testing.assert_allclose(F[moving], expected[moving], rtol=1e-4)
    short = evaluate(np.r_[kp, kd], sc, evaluator=EVALUATOR)[0]
    assert np.all(F[moving] > short[moving])     # the hold adds what the error does after the motion


def test_paper_scenario_without_feedback_gives_100_times_initial_offset():
    sc = load_scenario("paper")
    F = evaluate(np.zeros(12), "paper", evaluator=EVALUATOR)[0]
    np.testing.assert_allclose(F, 100 * np.abs(sc.reference.q_initial), rtol=1e-10, atol=1e-12)


def test_realistic_objectives_are_nonzero_and_coupled():
    x = np.full(12, 50.0)
    y = x.copy()
    y[2], y[8] = 5.0, 2.0          # only joint 3's kp and kd change
    F = evaluate(np.vstack([x, y]), "realistic", evaluator=EVALUATOR, allow_out_of_bounds=True)
    assert np.all(F > 0)
    assert F[1, 2] > F[0, 2] * 1.5                     # joint 3 tracks worse with weaker gains ...
    for j in (0, 1, 3, 4, 5):                          # ... and every other joint's IAE moves too
        assert abs(F[1, j] - F[0, j]) > 1e-6 * F[0, j], j
    assert abs(F[1, 4] - F[0, 4]) / F[0, 4] > 1e-3     # IAE_5 in particular (the wrist carries the load)


def test_realistic_differs_from_ideal_in_each_ingredient():
    """Payload, friction and zero-order hold each change the IAE of the same gains (saturation: below)."""
    base = load_scenario("ideal")
    real = load_scenario("realistic")
    x = np.full((1, 12), 40.0)
    ideal = simulate(x, base, evaluator=EVALUATOR).iae
    assert ideal.max() < 1e-6
    for field in ("plant_models", "friction", "control"):
        sc = dataclasses.replace(base, **{field: getattr(real, field)})
        assert simulate(x, sc, evaluator=EVALUATOR).iae.max() > 1e-3, field


def test_torque_saturation_is_respected():
    # starting 60 deg off the trajectory, as in the paper scenario, drives the joints into their limits
    sc = dataclasses.replace(load_scenario("realistic_boxbound"), initial_state="zero")
    res = simulate(np.full((2, 12), 100.0), sc, evaluator=EVALUATOR, record=True)
    assert np.all(np.abs(res.tau) <= sc.torque_limit)
    assert np.all(np.abs(res.tau[0, 0, :3]) == sc.torque_limit[:3])
    # the plant gets the clipped torque: a limit above every commanded torque changes nothing,
    # the real limits change the motion, and both evaluators agree
    free = dataclasses.replace(sc, torque_limit=None)
    unclipped = simulate(np.full((1, 12), 100.0), free, evaluator=EVALUATOR, record=True)
    roomy = dataclasses.replace(sc, torque_limit=np.abs(unclipped.tau).max(axis=(0, 1)) + 1.0)
    np.testing.assert_array_equal(simulate(np.full((1, 12), 100.0), roomy, evaluator=EVALUATOR).iae, unclipped.iae)
    assert np.abs(res.q[:, 0] - unclipped.q[:, 0]).max() > 1e-3
    np.testing.assert_allclose(simulate(np.full((1, 12), 100.0), sc, evaluator="numba").iae, res.iae[:1], rtol=1e-9)


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_torque_rate_limit_is_respected_and_binds(delay):
    # the applied torque moves by at most rate x dt from one period to the next, from the torque at
    # rest on. The Panda's own 1000 N m/s (libfranka kMaxTorqueRate) binds only on loops that
    # chatter (next test); 300 N m/s (3 N m per period) binds on loops that track, so that the two
    # evaluators are compared on real, non-diverged trajectories where the limit acts
    sc = load_scenario("realistic_saturating", robot="panda")   # its gain box (realistic's space is all stable)
    np.testing.assert_array_equal(sc.torque_rate_limit * sc.dt, 10.0)
    sc = dataclasses.replace(sc, delay_periods=delay, torque_rate_limit=np.full(7, 300.0))
    step = 3.0
    X = np.random.default_rng(4).uniform(sc.gain_lower, 0.2 * sc.gain_upper, (6, sc.n_var))
    res = simulate(X, sc, evaluator=EVALUATOR, record=True)
    assert (~res.diverged).sum() >= 2                             # measured: 6, 5, 2 of 6 for delay 0, 1, 2
    rest = simulate(X, dataclasses.replace(sc, n_samples=1, delay_periods=0, torque_rate_limit=None),
                    evaluator=EVALUATOR, record=True).tau[:1]          # the torque computed at rest at t = 0
    ok = ~res.diverged
    change = np.abs(np.diff(np.concatenate([rest, res.tau]), axis=0))[:, ok]
    assert np.all(change <= step * (1 + 1e-12))
    assert np.isclose(change, step).sum() > 100             # it binds
    # without the limit the same loops ask for faster changes; both evaluators agree with it on
    free = simulate(X, dataclasses.replace(sc, torque_rate_limit=None), evaluator=EVALUATOR, record=True)
    assert np.abs(np.diff(free.tau, axis=0)).max() > step
    fast = simulate(X, sc, evaluator="numba")
    np.testing.assert_array_equal(fast.diverged, res.diverged)
    np.testing.assert_allclose(fast.iae, res.iae, rtol=1e-9, atol=1e-12)
    assert np.abs(res.iae - free.iae)[ok].max() > 1e-3 * free.iae.max()   # and the limit changes the motion
    # a limit no change reaches is no limit (to rounding: prev + (tau - prev) is tau within an ulp)
    loose = dataclasses.replace(sc, torque_rate_limit=np.full(7, 1e9))
    np.testing.assert_allclose(simulate(X, loose, evaluator="numba").iae, free.iae, rtol=1e-9)


def test_the_rate_limit_leaves_a_stable_loop_alone_and_stops_chatter():
    # uniform gains at a fraction f of the Panda's box (kp = 2 f kp_max / alpha, kd likewise):
    # f = 0.2 is nominally stable and its torque changes by < 10 N m per period, so the limit never
    # acts; f = 0.3 is nominally unstable and without the limit chatters between the torque limits
    # (changes of up to 174 N m per period) and tracks fairly well, which the real drive forbids
    sc = load_scenario("realistic_saturating", robot="panda")
    free = dataclasses.replace(sc, torque_rate_limit=None)
    X = np.array([f * sc.gain_upper for f in (0.2, 0.3)])
    limited, unlimited = (simulate(X, s, evaluator="numba").iae.sum(1) for s in (sc, free))
    assert limited[0] == pytest.approx(unlimited[0], rel=1e-12) and limited[0] < 3.0
    assert unlimited[1] < 50.0 and limited[1] > 10 * unlimited[1]


def test_torque_rate_limits_come_from_the_robot_file_only():
    from puma_bench.model.robots import robot_data, torque_rate_limits

    assert torque_rate_limits("puma560") is None and load_scenario("realistic").torque_rate_limit is None
    import yaml

    from puma_bench.core.paths import conf_dir

    cfg = yaml.safe_load((conf_dir() / "scenario" / "realistic.yaml").read_text())
    continuous = dict(cfg, control="continuous", delay_periods=0, gains={"box": "fixed", "lower": 0, "upper": 100})
    assert load_scenario(continuous, robot="panda").torque_rate_limit is None
    cfg["plant"]["torque_saturation"] = False
    assert load_scenario(cfg, robot="panda").torque_rate_limit is None
    bad = dict(robot_data("panda"), torque_rate_limits=[1000.0] * 6)
    with pytest.raises(ValueError, match=r"^robot.torque_rate_limits must be a list of 7 items, one per joint"):
        torque_rate_limits(bad)


def test_friction_is_toolbox_friction_away_from_rest_and_zero_at_rest():
    sc = load_scenario("realistic")
    fr = sc.friction
    v = np.array([[1.0, -1.0, 2.0, -2.0, 0.5, -0.5]])
    tau = friction_torque(sc, v)[0]
    coulomb = np.where(v[0] > 0, fr.coulomb_pos, fr.coulomb_neg)
    np.testing.assert_allclose(tau, -(fr.viscous * v[0] + coulomb), rtol=1e-6)
    np.testing.assert_array_equal(friction_torque(sc, np.zeros((1, 6))), 0.0)


def test_batch_evaluation_equals_one_by_one():
    X = decode(np.random.default_rng(3).uniform(size=(7, 12)), "realistic")
    F = evaluate(X, "realistic", evaluator=EVALUATOR)
    for i in range(len(X)):
        np.testing.assert_array_equal(F[i], evaluate(X[i], "realistic", evaluator=EVALUATOR)[0])


def test_divergence_gets_finite_flagged_penalty():
    # without saturation, a zero-order-hold loop with kd dt = 10 is unstable and blows up
    sc = dataclasses.replace(load_scenario("realistic"), torque_limit=None)
    X = np.vstack([np.full(12, 50.0), np.r_[np.full(6, 50.0), np.full(6, 1000.0)]])
    F, diverged = evaluate(X, sc, evaluator=EVALUATOR, return_diverged=True, allow_out_of_bounds=True)
    assert diverged.tolist() == [False, True]
    assert np.all(np.isfinite(F))
    np.testing.assert_array_equal(F[1], sc.penalty)
    assert F[1].min() > F[0].max()
    np.testing.assert_array_equal(F[0], evaluate(X[0], sc, evaluator=EVALUATOR, allow_out_of_bounds=True)[0])


def test_paper_table1_gains_lie_outside_the_paper_box_and_inside_the_physics_box():
    g = reference_gains("paper_table1")
    np.testing.assert_array_equal(g, [700, 1100, 400, 40, 30, 40, 20, 20, 20, 5, 5, 5])
    with pytest.raises(ValueError, match="allow_out_of_bounds"):
        evaluate(g, "paper", evaluator=EVALUATOR)
    F = evaluate(g, "paper", evaluator=EVALUATOR, allow_out_of_bounds=True)
    assert F.shape == (1, 6) and np.all(np.isfinite(F))
    # tuned by hand, for another loop and trajectory: outside realistic's stable gain space (kp up to
    # 1100 where a maximum sensitivity of 2 allows 587 at most), evaluated only when asked
    assert not contains(load_scenario("realistic").space, g[None])[0]
    with pytest.raises(ValueError, match="stable gain space"):
        evaluate(g, "realistic", evaluator=EVALUATOR)
    F = evaluate(g, "realistic", evaluator=EVALUATOR, allow_out_of_bounds=True)
    assert F.shape == (1, 6) and np.all(np.isfinite(F)) and np.all(F > 0)
    with pytest.raises(ValueError, match="allowed: paper_table1"):
        reference_gains("nope")


@pytest.mark.parametrize(
    "X, kwargs, match",
    [
        (np.zeros((3, 11)), {}, r"shape \(N, 12\)"),
        (np.zeros((2, 3, 12)), {}, "shape"),
        (np.zeros((0, 12)), {}, "shape"),
        (np.r_[np.full(11, 1.0), np.nan], {}, "finite"),
        (np.r_[np.full(11, 1.0), np.inf], {}, "finite"),
        (np.full(12, 101.0), {"scenario": "paper"}, r"outside the search box \[0, 100\]"),
        (np.full(12, 1e4), {}, r"outside the stable gain space of scenario 'realistic' in rows \[0\]"),
        (np.full(12, 1e4), {"scenario": "realistic_saturating"}, r"outside the search box \[0..6880, 0..6770, 0..7460"),
        (np.full(12, -1.0), {"allow_out_of_bounds": True}, ">= 0"),
        (
            np.full(12, 1.0),
            {"scenario": "nope"},
            "unknown scenario 'nope'; allowed: ideal, paper, realistic, realistic_boxbound, realistic_saturating",
        ),
        (np.full(12, 1.0), {"evaluator": "matlab", "allow_out_of_bounds": True},
         "unknown evaluator 'matlab'; allowed: numba, pinocchio"),
    ],
)
def test_bad_input_raises_clear_value_error(X, kwargs, match):
    kwargs = {"evaluator": EVALUATOR, **kwargs}
    with pytest.raises(ValueError, match=match):
        evaluate(X, **kwargs)


def test_bad_scenario_values_name_the_key():
    from puma_bench.core.paths import load_group

    cfg = load_group("scenario", "realistic")
    for path, value, match in [
        (("plant", "payload"), -1.0, "plant.payload"),
        (("gains", "box"), "guessed", "scenario.gains.box must be one of"),
        (("delay_periods",), -1, "scenario.delay_periods"),
        (("velocity",), "tacho", "scenario.velocity must be one of"),
        (("encoder_resolution",), -1e-3, "scenario.encoder_resolution"),
        (("trajectory",), "circle", "scenario.trajectory: robot 'puma560' has no trajectory 'circle'"),
        (("control",), "analog", "scenario.control"),
        (("substeps",), 0, "scenario.substeps"),
        (("divergence", "penalty"), 10.0, "scenario.divergence.penalty"),
    ]:
        bad = {k: (dict(v) if isinstance(v, dict) else v) for k, v in cfg.items()}
        target = bad
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
        with pytest.raises(ValueError, match=match):
            load_scenario(bad)
