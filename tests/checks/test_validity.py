"""puma_bench.checks.validity: the pieces on closed forms, the verdicts on real problems (real kernel runs)."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

from puma_bench.checks import validity as v
from puma_bench.checks import validity_measures as vm
from puma_bench.checks import validity_tables as vt
from puma_bench.core.paths import group_options
from puma_bench.model.scenario import load_scenario

# Reduced budget: NSGA-II 20 x (5 + 1) = 120 evaluations, random 120, 11-point sweeps, 40 front points
# re-evaluated. The failing verdicts below do not depend on search quality (the sweeps, the probes and
# the spans are measured at fixed gains or on random samples), so the small budget keeps them meaningful.
SMALL = dict(pop_size=20, n_gen=5, n_sweep=11, n_uniform=10, front_max=40)
HAS_BOXBOUND = "realistic_boxbound" in group_options("scenario")


# ------------------------------------------------------------------ closed forms

def test_boundary_side_is_the_documented_relative_tolerance():
    lo, hi = np.zeros(6), np.r_[np.full(3, 100.0), np.full(3, 20.0)]
    X = np.array([[4.9, 50.0, 95.1, 1.0, 10.0, 19.0],
                  [5.1, 0.0, 94.9, 0.99, 1.01, 18.99]])
    np.testing.assert_array_equal(vm.boundary_side(X, lo, hi, 0.05),
                                  [[-1, 0, 1, -1, 0, 1],
                                   [0, -1, 0, -1, 0, 0]])


def test_minimum_at_end_is_strict():
    assert vm.minimum_at_end([3.0, 2.0, 1.0]) == 1
    assert vm.minimum_at_end([1.0, 2.0, 3.0]) == -1
    assert vm.minimum_at_end([2.0, 1.0, 2.0]) == 0
    assert vm.minimum_at_end([1.0, 1.0, 2.0]) == 0        # tie with an interior point: not at a bound
    assert vm.minimum_at_end([5.0, 5.0, 5.0]) == 0        # flat


def test_dominated_counts_on_a_hand_made_front():
    front = np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]])
    P = np.array([[0.5, 0.5],     # dominates all three
                  [2.0, 2.0],     # equal to one, dominates none
                  [1.5, 2.0],     # dominates (2, 2) only
                  [1.0, 2.0],     # dominates (1, 3) and (2, 2)
                  [4.0, 4.0]])    # dominated by all
    np.testing.assert_array_equal(vm.dominated_counts(P, front), [3, 0, 1, 2, 0])
    assert vm.dominated_counts(np.empty((0, 2)), front).shape == (0,)


def test_relative_change_is_mean_absolute_change_over_mean():
    F = np.array([[1.0, 0.0, 2.0], [3.0, 0.0, 2.0]])
    G = np.array([[1.5, 0.0, 2.0], [2.0, 0.0, 2.0]])
    np.testing.assert_allclose(vm.relative_change(F, G), [1.5 / 4.0, 0.0, 0.0])
    np.testing.assert_allclose(vm.relative_change(np.zeros((2, 1)), np.ones((2, 1))), [1.0])   # no NaN


def test_hypervolume_exact_and_approximate_on_closed_forms():
    assert vt.hypervolume(np.array([[0.5, 0.5, 0.5]]), 10, 1024) == (0.125, "exact")
    Z = np.array([[0.25, 0.5], [0.5, 0.25], [0.6, 0.6], [1.2, 0.0]])   # a dominated row, one outside the box
    hv, how = vt.hypervolume(Z, 10, 1024)
    assert how == "exact" and hv == pytest.approx(0.75 * 0.5 + 0.5 * 0.75 - 0.5 * 0.5, abs=1e-12)
    hv, how = vt.hypervolume(Z, 0, 1 << 14)
    assert how.startswith("hv_approx") and hv == pytest.approx(0.5, abs=5e-3)
    assert vt.hypervolume(np.array([[1.0, 0.5]]), 10, 1024) == (0.0, "exact")


def test_hv_reference_adapter_is_the_paper_reference_point():
    # conf/scenario/paper.yaml: PUMA 560 reference [38.4, 116.0, 231.0, 1e-6, 57.6, 1e-6] (IAE_4 = IAE_6 = 0: floor)
    np.testing.assert_allclose(vm.hv_reference(load_scenario("paper")), [38.4, 116.0, 231.0, 1e-6, 57.6, 1e-6])


def test_probes_include_scaled_uniform_vectors_and_table1():
    sc = load_scenario("paper")
    probes = dict(vt.outside_probes(sc, [2.0, 10.0], "puma560", np.zeros(12)))
    np.testing.assert_allclose(
        probes["kp=10*kp_max, kd=2*sqrt(kp)"], np.r_[np.full(6, 1000.0), np.full(6, 2 * 1000.0**0.5)]
    )
    np.testing.assert_allclose(probes["kp=1*kp_max, kd=2*kd_max"], np.r_[np.full(6, 100.0), np.full(6, 200.0)])
    assert "kp=1*kp_max, kd=1*kd_max" not in probes       # the in-box corner is a baseline, not a probe
    assert len(probes) == 2 + (3 * 3 - 1) + 1
    ur5 = load_scenario("realistic", robot="ur5")
    assert "paper Table 1" not in dict(vt.outside_probes(ur5, [2.0], "ur5", np.ones(12)))
    # a stable space: the best compromise scaled beyond it
    best = np.r_[np.full(6, 100.0), np.full(6, 10.0)]
    stable = dict(vt.outside_probes(load_scenario("realistic"), [2.0], "puma560", best))
    np.testing.assert_allclose(stable["best compromise, kp x 2"], np.r_[np.full(6, 200.0), np.full(6, 10.0)])
    np.testing.assert_allclose(stable["best compromise, kp and kd x 2"], 2 * best)


def test_nominal_radius_closed_forms():
    assert vm.nominal_radius(load_scenario("paper"), 50.0, 10.0) is None  # continuous loop: no sampled-data model
    sc = load_scenario("realistic_boxbound" if HAS_BOXBOUND else "realistic")
    # zero gains: the double integrator's double root z = 1 (and z = 0 for each period of delay)
    assert vm.nominal_radius(sc, 0.0, 0.0) == pytest.approx(1.0, abs=1e-6)
    if getattr(sc, "delay_periods", 0) == 0:
        # no delay, measured velocity: P(z) = z^2 + (kp T^2/2 + kd T - 2) z + (1 + kp T^2/2 - kd T).
        # kp = 0: P = (z - 1)(z - 1 + kd T), roots 1 and 1 - kd T = -0.5 at kd = 150, T = 0.01
        assert vm.nominal_radius(sc, 0.0, 150.0) == pytest.approx(1.0, abs=1e-9)
        T = sc.dt
        kp, kd = 1.0 / T**2, 1.5 / T                       # P = z^2 + 0 z + (1 + 1/2 - 3/2) = z^2: deadbeat
        assert vm.nominal_radius(sc, kp, kd) == pytest.approx(0.0, abs=1e-6)


# ------------------------------------------------------------------ command line

@pytest.mark.parametrize("argv, needle", [
    (["robot=kuka"], "robot must be one of panda, puma560, ur10, ur5, z1, got 'kuka'"),
    (["scenario=nope"], "scenario must be one of " + ", ".join(group_options("scenario"))),
    (["budget=3"], "key one of robot, scenario, seed, pop_size"),
    (["seed=x"], "seed must be an integer, got 'x'"),
    (["pop_size=1"], "pop_size must be an integer >= 2, got 1"),
    (["robot=ur5", "scenario=paper"], "robot 'ur5' has no trajectory 'paper'; allowed: all_joints"),
])
def test_bad_arguments_print_one_line_and_exit_2(argv, needle, capsys):
    assert v.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and needle in err


# ------------------------------------------------------------------ verdicts on real problems

@pytest.fixture(scope="module")
def paper():
    return v.check_validity("puma560", "paper", seed=0, **SMALL)


def test_paper_fails_box_bound_with_two_constant_objectives(paper):
    assert not paper.passed
    o = paper.tables["objectives"].set_index("objective")
    assert list(o.index[o["dead"]]) == ["IAE_4", "IAE_6"]
    assert (o.loc[["IAE_4", "IAE_6"], "span_random"] < 1e-12).all()            # exactly zero up to round-off
    assert any(r.startswith("dead objective: IAE_4 spans") for r in paper.reasons)
    assert any(r.startswith("dead objective: IAE_6 spans") for r in paper.reasons)
    # continuous loop, perfect model: e'' + kd e' + kp e = 0, IAE_j falls monotonically with kp_j
    s = paper.tables["sweeps"].set_index("gain")
    for j in (1, 2, 3, 5):
        assert s.loc[f"kp{j}", "own_min_side"] == 1 and s.loc[f"kp{j}", "argmin_own"] == 100.0
        assert any(r.startswith(f"box binding: sweeping kp{j} over [0, 100]") for r in paper.reasons)
    # and gains beyond the box do better still
    p = paper.tables["probes"].set_index("probe")
    assert p.loc["kp=10*kp_max, kd=2*sqrt(kp)", "front_dominated"] > 0


def test_same_arguments_same_output(paper):
    again = v.check_validity("puma560", "paper", seed=0, **SMALL)
    assert v.format_text(again) == v.format_text(paper)
    for key, df in paper.tables.items():
        assert df.equals(again.tables[key]), key


def test_text_and_markdown_renderings(paper):
    text = v.format_text(paper)
    lines = text.splitlines()
    assert lines[0].startswith("validity of robot=puma560 scenario=paper seed=0")
    assert [ln[6:] for ln in lines if ln.startswith("FAIL: ")] == list(paper.reasons)
    assert "nan" not in text.lower() and "inf " not in text
    md = v.validity_section(paper, level=3)
    assert md.startswith("### Validity of the problem: puma560 x paper\n\n**FAIL**")
    assert "| objective | best_iae |" in md and "#### Trivial baselines" in md
    assert all(f"- {r}" in md for r in paper.reasons)


def test_a_loaded_scenario_variant_is_checked_under_its_own_name():
    sc = load_scenario("paper")
    res = v.check_validity("puma560", dataclasses.replace(sc, name="paper_variant"), seed=0, **SMALL)
    assert res.scenario == "paper_variant" and not res.passed
    assert v.format_text(res).splitlines()[0].startswith("validity of robot=puma560 scenario=paper_variant seed=0")


def test_baselines_are_on_the_hv_normalisation(paper):
    b = paper.tables["baselines"].set_index("baseline")
    sc = load_scenario("paper")
    corner = v.evaluate(sc.gain_upper, sc)[0] / vm.hv_reference(sc)
    inside = corner < 1
    expected = np.prod(1 - corner) if inside.all() else 0.0
    assert b.loc["corner point (all variables at the upper bound)", "hv"] == pytest.approx(expected, rel=1e-12)
    assert ((b["hv"] >= 0) & (b["hv"] <= 1)).all()


@functools.cache
def _realistic(robot):
    """The default check of ``robot`` x realistic, once per test session (two tests read it)."""
    return v.check_validity(robot, "realistic", seed=0)


@pytest.mark.parametrize("robot", ["puma560", "ur5", "ur10", "panda", "z1"])
def test_new_realistic_passes_for_every_robot(robot):
    res = _realistic(robot)        # the default budget: the verdict is the product
    assert res.passed, "\n".join(res.reasons)
    o = res.tables["objectives"]
    assert (o["span_random"] > 0.1).all() and "box_bound" not in o   # a stable space's faces are margins
    e = res.tables["engineering"].set_index("check")
    assert (e["failing"] == 0).all() and len(e) == 4                 # (a) (b) (c) checked, (d) reported
    assert not res.tables["probes"]["in_box"].any()                   # every probe lies outside the space
    m = res.tables["margins"]
    feasible = m[m["note"] == ""]
    assert len(feasible) >= 3 and feasible["ms_max"].is_monotonic_increasing
    iae = feasible[[f"IAE_{j + 1}" for j in range(len(o))]].astype(float).to_numpy()
    assert (np.diff(iae, axis=0) < 0).all()                           # the optimum moves with the margin


def test_the_studys_kept_validity_section_is_the_checks_own(tmp_path, monkeypatch):
    """The study report's section of a problem (:func:`cached_section`): computed once, then read back, and the
    text the check itself renders."""
    monkeypatch.setenv("PUMA_BENCH_CACHE_DIR", str(tmp_path))
    md, passed = v.cached_section("ur5", "realistic")
    kept = list((tmp_path / "validity").glob("*.npz"))
    assert len(kept) == 1
    assert v.cached_section("ur5", "realistic") == (md, passed)   # read back: the file is not rewritten
    assert list((tmp_path / "validity").glob("*.npz")) == kept
    res = _realistic("ur5")
    assert (md, passed) == (v.validity_section(res, level=2), res.passed) and passed


def test_the_panda_passes_from_random_starts_at_the_study_cell():
    res = v.check_validity("panda", "realistic", seed=0, pop_size=32, n_gen=32)
    assert res.passed, "\n".join(res.reasons)


def test_the_former_problem_fails_with_what_an_engineer_checks():
    res = v.check_validity("puma560", "realistic_saturating", seed=0, pop_size=40, n_gen=20)
    text = v.format_text(res)
    for check in ("(a) unsaturated divergence", "(b) not settled after the motion", "(c) nominally unstable"):
        assert any(r.startswith(check) for r in res.reasons), check
        assert f"FAIL: {check}" in text


