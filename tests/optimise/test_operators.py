"""Tests of puma_bench.optimise.operators: GEATbx real-valued recombination/mutation, repair, configs, pymoo glue.

Statistical tests use fixed seeds and reject at p <= 1e-3, with sample sizes large enough that
the plausible bugs (wrong alpha interval, shared alpha, wrong step law, individual-level mutation
prob != 1, crossover prob ignored) give p-values many orders of magnitude below that.
"""

from __future__ import annotations

import copy
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy import stats

from puma_bench.optimise import operators as ops

P_MIN = 1e-3
N_VAR = 12
XL = np.zeros(N_VAR)
XU = np.full(N_VAR, 100.0)

SETTINGS = settings(max_examples=60, deadline=None)


def _parents(rng, m, n=N_VAR, min_gap=1.0):
    """Random parents in [0, 100] with |P2 - P1| >= min_gap everywhere (so alpha is recoverable)."""
    P1 = rng.uniform(0, 100, (m, n))
    gap = rng.uniform(min_gap, 50, (m, n)) * rng.choice([-1.0, 1.0], (m, n))
    return P1, P1 + gap


def _alpha(C, P1, P2):
    return (C - P1) / (P2 - P1)


# ---------------------------------------------------------------------------------------------
# recombination
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("d", [0.25, 0.6])
def test_intermediate_alpha_range_uniform_and_per_variable(d):
    rng = np.random.default_rng(1)
    P1, P2 = _parents(rng, 3000)
    C1, C2 = ops.intermediate_recombination(P1, P2, d, rng)
    for C in (C1, C2):
        a = _alpha(C, P1, P2)
        assert a.min() >= -d - 1e-9 and a.max() <= 1 + d + 1e-9
        # the whole interval is used, not only [0, 1]
        assert a.min() < -0.9 * d and a.max() > 1 + 0.9 * d
        assert stats.kstest(a.ravel(), "uniform", args=(-d, 1 + 2 * d)).pvalue > P_MIN
        # a fresh alpha per variable: within a row the alphas differ (not line recombination)
        assert np.all(np.ptp(a, axis=1) > 1e-6)
    # the two offspring have independent alphas
    a1, a2 = _alpha(C1, P1, P2).ravel(), _alpha(C2, P1, P2).ravel()
    assert stats.pearsonr(a1, a2).pvalue > P_MIN
    assert not np.allclose(a1, a2)


def test_line_one_alpha_per_offspring_independent_offspring():
    d = 0.25
    rng = np.random.default_rng(2)
    P1, P2 = _parents(rng, 5000)
    C1, C2 = ops.intermediate_recombination(P1, P2, d, rng, line=True)
    alphas = []
    for C in (C1, C2):
        a = _alpha(C, P1, P2)
        assert np.all(np.ptp(a, axis=1) < 1e-9)  # all variables of an offspring share one alpha
        a = a[:, 0]
        assert a.min() >= -d - 1e-9 and a.max() <= 1 + d + 1e-9
        assert stats.kstest(a, "uniform", args=(-d, 1 + 2 * d)).pvalue > P_MIN
        alphas.append(a)
    assert stats.pearsonr(alphas[0], alphas[1]).pvalue > P_MIN
    assert np.mean(np.abs(alphas[0] - alphas[1]) > 1e-9) > 0.99


def test_recombination_one_mating_1d_and_reproducible():
    P1, P2 = np.full(N_VAR, 10.0), np.full(N_VAR, 20.0)
    a = ops.intermediate_recombination(P1, P2, 0.25, np.random.default_rng(5))
    b = ops.intermediate_recombination(P1, P2, 0.25, np.random.default_rng(5))
    assert a[0].shape == (N_VAR,) and a[1].shape == (N_VAR,)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    # d = 0: offspring between the parents
    c1, c2 = ops.intermediate_recombination(P1, P2, 0.0, np.random.default_rng(5))
    assert np.all((c1 >= 10) & (c1 <= 20) & (c2 >= 10) & (c2 <= 20))


@SETTINGS
@given(
    data=st.data(),
    m=st.integers(1, 20),
    n=st.integers(1, 15),
    d=st.floats(0.0, 2.0),
    line=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_offspring_inside_extended_parent_box_before_repair(data, m, n, d, line, seed):
    elem = st.floats(-1e3, 1e3, allow_nan=False)
    P1 = data.draw(arrays(float, (m, n), elements=elem))
    P2 = data.draw(arrays(float, (m, n), elements=elem))
    C1, C2 = ops.intermediate_recombination(P1, P2, d, np.random.default_rng(seed), line=line)
    span = np.abs(P2 - P1)
    lo = np.minimum(P1, P2) - d * span
    hi = np.maximum(P1, P2) + d * span
    tol = 1e-9 * (1.0 + np.abs(P1) + np.abs(P2))
    for C in (C1, C2):
        assert C.shape == (m, n)
        assert np.all(C >= lo - tol) and np.all(C <= hi + tol)


# ---------------------------------------------------------------------------------------------
# mutation
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("r,k", [(0.1, 16), (0.05, 6)])
def test_mutation_step_law(r, k):
    rng = np.random.default_rng(3)
    X = np.full((5000, N_VAR), 50.0)  # centre: steps <= r * 100 never leave [0, 100]
    Xm = ops.realvalued_mutation(X, XL, XU, 1.0, r, k, rng)
    step = (Xm - X).ravel()
    rel = np.abs(step) / (r * 100.0)
    assert rel.min() >= 2.0**-k * (1 - 1e-9) and rel.max() <= 1 + 1e-9
    assert stats.kstest(np.log2(rel), "uniform", args=(-k, k)).pvalue > P_MIN
    n_pos = int(np.sum(step > 0))
    assert n_pos + int(np.sum(step < 0)) == step.size
    assert stats.binomtest(n_pos, step.size, 0.5).pvalue > P_MIN


def test_mutation_step_scales_with_each_variables_width():
    rng = np.random.default_rng(4)
    xl, xu = np.array([0.0, -1.0]), np.array([1000.0, 1.0])
    X = np.tile((xl + xu) / 2, (4000, 1))
    step = np.abs(ops.realvalued_mutation(X, xl, xu, 1.0, 0.1, 16, rng) - X)
    assert step[:, 0].max() <= 100 + 1e-9 and step[:, 0].max() > 90
    assert step[:, 1].max() <= 0.2 + 1e-12 and step[:, 1].max() > 0.18


def test_mutation_rate_is_one_over_n_and_unmutated_untouched():
    rng = np.random.default_rng(5)
    M = 20000
    X = rng.uniform(20, 80, (M, N_VAR))
    Xm = ops.realvalued_mutation(X, XL, XU, None, 0.1, 16, rng)
    changed = Xm != X
    assert stats.binomtest(int(changed.sum()), changed.size, 1 / N_VAR).pvalue > P_MIN
    # per column too (no variable favoured)
    for j in range(N_VAR):
        assert stats.binomtest(int(changed[:, j].sum()), M, 1 / N_VAR).pvalue > P_MIN / N_VAR
    # an explicit rate is honoured
    Xm2 = ops.realvalued_mutation(X, XL, XU, 0.3, 0.1, 16, rng)
    assert stats.binomtest(int((Xm2 != X).sum()), X.size, 0.3).pvalue > P_MIN


# ---------------------------------------------------------------------------------------------
# repair
# ---------------------------------------------------------------------------------------------


@st.composite
def _box_and_points(draw):
    n = draw(st.integers(1, 8))
    m = draw(st.integers(1, 10))
    xl = draw(arrays(float, n, elements=st.floats(-100, 100)))
    w = draw(arrays(float, n, elements=st.floats(0, 100)))
    X = draw(arrays(float, (m, n), elements=st.floats(-1e4, 1e4)))
    return X, xl, xl + w


@SETTINGS
@given(case=_box_and_points(), rule=st.sampled_from(ops.REPAIR_RULES), seed=st.integers(0, 2**32 - 1))
def test_repair_always_inside_and_inbounds_untouched(case, rule, seed):
    X, xl, xu = case
    Y = ops.repair(X, xl, xu, rule, np.random.default_rng(seed))
    assert Y.shape == X.shape
    assert np.all(Y >= xl) and np.all(Y <= xu)
    inside = (X >= xl) & (X <= xu)
    np.testing.assert_array_equal(Y[inside], X[inside])
    if rule == "clip":
        np.testing.assert_array_equal(Y[X < xl], np.broadcast_to(xl, X.shape)[X < xl])
        np.testing.assert_array_equal(Y[X > xu], np.broadcast_to(xu, X.shape)[X > xu])


def test_reflect_mirrors_at_the_violated_bound():
    xl, xu = np.array([0.0, 10.0]), np.array([100.0, 20.0])
    X = np.array([[-3.0, 22.5], [104.0, 9.0], [-130.0, 45.0], [50.0, 15.0]])
    Y = ops.repair(X, xl, xu, "reflect")
    # single overshoot: x = xl - e -> xl + e, x = xu + e -> xu - e; larger ones fold again
    np.testing.assert_allclose(Y, [[3.0, 17.5], [96.0, 11.0], [70.0, 15.0], [50.0, 15.0]])
    # zero-width box
    np.testing.assert_array_equal(ops.repair([[3.0]], [1.0], [1.0], "reflect"), [[1.0]])


def test_random_repair_uniform_in_bounds_and_uses_the_generator():
    X = np.concatenate([np.full(3000, -5.0), np.full(3000, 150.0), [20.0]])[:, None]
    Y1 = ops.repair(X, [10.0], [30.0], "random", np.random.default_rng(7))
    Y2 = ops.repair(X, [10.0], [30.0], "random", np.random.default_rng(7))
    Y3 = ops.repair(X, [10.0], [30.0], "random", np.random.default_rng(8))
    np.testing.assert_array_equal(Y1, Y2)
    assert not np.array_equal(Y1, Y3)
    assert Y1[-1, 0] == 20.0  # in bounds: untouched
    assert stats.kstest(Y1[:-1, 0], "uniform", args=(10.0, 20.0)).pvalue > P_MIN
    with pytest.raises(ValueError, match="random"):
        ops.repair(X, [10.0], [30.0], "random", None)


def test_unknown_repair_rule_and_non_generator_rng():
    with pytest.raises(ValueError, match="clip, reflect, random"):
        ops.repair(np.zeros((1, 2)), XL[:2], XU[:2], "wrap")
    with pytest.raises(TypeError, match="Generator"):
        ops.intermediate_recombination(np.zeros((1, 2)), np.ones((1, 2)), 0.25, np.random.RandomState(0))
    with pytest.raises(TypeError, match="Generator"):
        ops.realvalued_mutation(np.zeros((1, 2)), XL[:2], XU[:2], None, 0.1, 16, 0)


# ---------------------------------------------------------------------------------------------
# configs and factories
# ---------------------------------------------------------------------------------------------


def test_shipped_configs():
    assert {"realvalued", "realvalued_line", "sbx_pm"} <= set(ops.operator_options())
    c = ops.resolve_config("realvalued", N_VAR)
    assert c["crossover"] == {"type": "intermediate", "prob": 0.9, "d": 0.25}
    assert c["mutation"] == {"type": "realvalued", "prob_var": 1 / 12, "range": 0.1, "precision": 16}
    assert c["repair"] == "clip"
    assert ops.resolve_config("realvalued_line", N_VAR)["crossover"]["type"] == "line"


def test_realvalued_pymoo_operators_attributes():
    cx, mu = ops.make_pymoo_operators("realvalued", N_VAR)
    assert type(cx) is ops.IntermediateRecombination and not cx.line
    assert cx.n_parents == 2 and cx.n_offsprings == 2
    assert cx.prob.value == 0.9 and cx.d == 0.25 and cx.repair_rule == "clip"
    assert isinstance(mu, ops.RealValuedMutation)
    assert mu.prob.value == 1.0  # individual-level: every individual enters the per-variable draw
    assert mu.prob_var.value == pytest.approx(1 / 12) and mu.mut_range == 0.1 and mu.precision == 16
    cx, _ = ops.make_pymoo_operators("realvalued_line", N_VAR)
    assert isinstance(cx, ops.LineRecombination) and cx.line


def test_sbx_pm_builds_pymoo_sbx_pm_as_deb_2002():
    from pymoo.operators.crossover.sbx import SBX
    from pymoo.operators.mutation.pm import PM

    cx, mu = ops.make_pymoo_operators("sbx_pm", N_VAR)
    assert isinstance(cx, SBX) and isinstance(mu, PM)
    assert cx.prob.value == 0.9
    assert cx.prob_var.value == 0.5
    assert cx.eta.value == 20
    assert cx.prob_bin.value == 0.5 and cx.prob_exch.value == 1.0
    assert mu.prob.value == 1.0
    assert mu.prob_var.value == pytest.approx(1 / 12)
    assert mu.eta.value == 20 and mu.at_least_once is False
    # overridable
    cfg = ops.load_operators_config("sbx_pm")
    cfg["crossover"]["eta"] = 15
    cfg["crossover"]["prob_var"] = 0.7
    cfg["crossover"]["prob"] = 0.8
    cfg["mutation"]["prob_var"] = 0.2
    cfg["mutation"]["eta"] = 30
    cx, mu = ops.make_pymoo_operators(cfg, N_VAR)
    assert cx.eta.value == 15 and cx.prob_var.value == 0.7 and cx.prob.value == 0.8
    assert mu.prob_var.value == 0.2 and mu.eta.value == 30


def test_null_prob_var_is_exactly_one_over_n_even_where_pymoo_caps_at_half():
    # pymoo's own fallback is min(0.5, 1/n); ours is 1/n for every n (n = 1 -> every variable)
    for name in ("realvalued", "sbx_pm"):
        assert ops.resolve_config(name, 1)["mutation"]["prob_var"] == 1.0
        assert ops.resolve_config(name, 3)["mutation"]["prob_var"] == pytest.approx(1 / 3)
    mu = ops.RealValuedMutation(prob_var=None, mut_range=0.1, precision=16, repair="clip")
    X = np.full((200, 1), 50.0)
    Xm = mu.do(_box_problem(1), _pop(X), random_state=np.random.default_rng(0)).get("X")
    assert np.all(Xm != X)
    assert np.all(ops.realvalued_mutation(X, [0.0], [100.0], None, 0.1, 16, np.random.default_rng(0)) != X)


def _set(cfg, path, value):
    cfg = copy.deepcopy(cfg)
    *head, last = path
    node = cfg
    for k in head:
        node = node[k]
    if value is _DELETE:
        del node[last]
    else:
        node[last] = value
    return cfg


_DELETE = object()

BAD = [
    ("realvalued", ("crossover", "type"), "blend", "operators.crossover.type", "intermediate, line, sbx"),
    ("realvalued", ("mutation", "type"), "gauss", "operators.mutation.type", "realvalued, polynomial"),
    ("realvalued", ("repair",), "wrap", "operators.repair", "clip, reflect, random"),
    ("realvalued", ("crossover", "prob"), 1.5, "operators.crossover.prob", r"\[0, 1\]"),
    ("realvalued", ("crossover", "prob"), -0.1, "operators.crossover.prob", r"\[0, 1\]"),
    ("realvalued", ("crossover", "d"), -0.25, "operators.crossover.d", r"\[0, inf\)"),
    ("realvalued", ("mutation", "prob_var"), 2.0, "operators.mutation.prob_var", "null"),
    ("realvalued", ("mutation", "range"), 0.0, "operators.mutation.range", r"\(0, inf\)"),
    ("realvalued", ("mutation", "range"), -1.0, "operators.mutation.range", r"\(0, inf\)"),
    ("realvalued", ("mutation", "precision"), 0, "operators.mutation.precision", r"\(0, inf\)"),
    ("realvalued", ("mutation", "precision"), "16", "operators.mutation.precision", "number"),
    ("realvalued", ("mutation", "precision"), _DELETE, "operators.mutation.precision", "missing"),
    ("realvalued", ("mutation", "presicion"), 16, "operators.mutation", "presicion"),
    ("realvalued", ("crossover", "prob"), True, "operators.crossover.prob", "number"),
    ("sbx_pm", ("crossover", "eta"), 0, "operators.crossover.eta", r"\(0, inf\)"),
    ("sbx_pm", ("mutation", "eta"), -5, "operators.mutation.eta", r"\(0, inf\)"),
    ("sbx_pm", ("crossover", "prob_var"), 1.1, "operators.crossover.prob_var", r"\[0, 1\]"),
    ("sbx_pm", ("repair",), "reflect", "operators.repair", "clip"),
    ("sbx_pm", ("crossover", "d"), 0.25, "operators.crossover", "d"),
]


@pytest.mark.parametrize("base,path,value,key,allowed", BAD)
def test_bad_config_raises_naming_key_and_allowed(base, path, value, key, allowed):
    cfg = _set(ops.load_operators_config(base), path, value)
    for build in (lambda: ops.make_pymoo_operators(cfg, N_VAR), lambda: ops.make_numpy_operators(cfg, XL, XU)):
        with pytest.raises(ValueError, match=key.replace(".", r"\.")) as exc:
            build()
        assert re.search(allowed, str(exc.value)), str(exc.value)


def test_unknown_config_name():
    with pytest.raises(ValueError, match="realvalued"):
        ops.make_pymoo_operators("nope", N_VAR)


# ---------------------------------------------------------------------------------------------
# pymoo integration
# ---------------------------------------------------------------------------------------------


def _box_problem(n=N_VAR):
    from pymoo.core.problem import Problem

    return Problem(n_var=n, n_obj=2, xl=0.0, xu=100.0)


def _pop(X):
    from pymoo.core.population import Population

    return Population.new("X", X)


@pytest.mark.parametrize("name", ["realvalued", "realvalued_line"])
def test_pymoo_crossover_prob_per_mating(name):
    rng = np.random.default_rng(11)
    N = 5000
    X = rng.uniform(0, 100, (2 * N, N_VAR))
    parents = np.arange(2 * N).reshape(N, 2)
    for prob in (0.9, 0.3):
        cfg = _set(ops.load_operators_config(name), ("crossover", "prob"), prob)
        cx, _ = ops.make_pymoo_operators(cfg, N_VAR)
        off = cx.do(_box_problem(), _pop(X), parents, random_state=np.random.default_rng(12)).get("X")
        assert off.shape == (2 * N, N_VAR)
        assert np.all((off >= 0) & (off <= 100))  # repaired
        O1, O2 = off[:N], off[N:]  # pymoo: first offspring of every mating, then the second ones
        P1, P2 = X[parents[:, 0]], X[parents[:, 1]]
        same = np.all(O1 == P1, axis=1) & np.all(O2 == P2, axis=1)
        changed = np.any(O1 != P1, axis=1) & np.any(O2 != P2, axis=1)
        assert np.all(same | changed)  # a mating either recombines both offspring or copies both parents
        assert stats.binomtest(int(changed.sum()), N, prob).pvalue > P_MIN


@pytest.mark.parametrize("name", ["realvalued", "sbx_pm"])
def test_pymoo_mutation_per_variable_rate_is_exactly_prob_var(name):
    _, mu = ops.make_pymoo_operators(name, N_VAR)
    M = 20000
    X = np.full((M, N_VAR), 50.0)
    Xm = mu.do(_box_problem(), _pop(X), random_state=np.random.default_rng(13)).get("X")
    changed = Xm != X
    assert np.all((Xm >= 0) & (Xm <= 100))
    assert stats.binomtest(int(changed.sum()), changed.size, 1 / N_VAR).pvalue > P_MIN


def test_pymoo_mutation_repairs_with_configured_rule():
    cfg = _set(ops.load_operators_config("realvalued"), ("mutation", "prob_var"), 1.0)
    cfg["mutation"]["range"] = 1.0
    X = np.full((4000, N_VAR), 99.0)
    for rule in ops.REPAIR_RULES:
        cfg["repair"] = rule
        _, mu = ops.make_pymoo_operators(cfg, N_VAR)
        Xm = mu.do(_box_problem(), _pop(X), random_state=np.random.default_rng(14)).get("X")
        assert np.all((Xm >= 0) & (Xm <= 100))
        at_bound = np.mean(Xm == 100.0)
        if rule == "clip":
            # a step goes up (p = 1/2) by more than 1 = 100 * 2^(-16 u) iff u < log2(100) / 16
            assert abs(at_bound - 0.5 * np.log2(100) / 16) < 0.02
        else:
            assert at_bound < 0.01


@pytest.mark.parametrize("name", ["realvalued", "realvalued_line", "sbx_pm"])
def test_nsga2_runs_and_is_reproducible(name):
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize
    from pymoo.problems import get_problem

    problem = get_problem("zdt1")

    def run(seed, n_gen=12):
        cx, mu = ops.make_pymoo_operators(name, problem.n_var)
        algo = NSGA2(pop_size=24, crossover=cx, mutation=mu)
        return minimize(problem, algo, ("n_gen", n_gen), seed=seed, verbose=False)

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.F, b.F)
    assert not np.array_equal(a.pop.get("X"), c.pop.get("X"))
    X = a.pop.get("X")
    assert np.all((X >= problem.xl) & (X <= problem.xu))
    # it optimised: ZDT1's distance term g = 1 + 9 mean(x_2..x_n) fell below the initial population's
    g = lambda X: 1 + 9 * X[:, 1:].mean(axis=1)  # noqa: E731
    assert g(X).min() < g(run(1, n_gen=1).pop.get("X")).min() - 0.1


# ---------------------------------------------------------------------------------------------
# numpy factory (DEAP back end)
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["realvalued", "realvalued_line", "sbx_pm"])
def test_numpy_operators(name):
    cx, mu = ops.make_numpy_operators(name, XL, XU)
    rng = np.random.default_rng(21)
    N = 5000
    P1, P2 = rng.uniform(0, 100, (N, N_VAR)), rng.uniform(0, 100, (N, N_VAR))
    C1, C2 = cx(P1, P2, np.random.default_rng(22))
    D1, D2 = cx(P1, P2, np.random.default_rng(22))
    np.testing.assert_array_equal(C1, D1)
    np.testing.assert_array_equal(C2, D2)
    for C in (C1, C2):
        assert C.shape == (N, N_VAR) and np.all((C >= 0) & (C <= 100))
    changed = np.any(C1 != P1, axis=1) | np.any(C2 != P2, axis=1)
    assert stats.binomtest(int(changed.sum()), N, 0.9).pvalue > P_MIN
    cx_all, _ = ops.make_numpy_operators(name, XL, XU, apply_crossover_prob=False)
    E1, E2 = cx_all(P1, P2, np.random.default_rng(22))
    changed_all = np.any(E1 != P1, axis=1) | np.any(E2 != P2, axis=1)
    # SBX crosses each variable w.p. 0.5, so a mating is left unchanged w.p. 0.5^12
    assert changed_all.mean() == 1.0 if name != "sbx_pm" else changed_all.mean() > 0.998
    # one mating as 1-D arrays (DEAP individuals)
    c1, c2 = cx(P1[0], P2[0], np.random.default_rng(23))
    assert c1.shape == (N_VAR,) and c2.shape == (N_VAR,)

    X = np.full((N, N_VAR), 50.0)
    Xm = mu(X, np.random.default_rng(24))
    assert np.all((Xm >= 0) & (Xm <= 100))
    assert stats.binomtest(int((Xm != X).sum()), X.size, 1 / N_VAR).pvalue > P_MIN
    np.testing.assert_array_equal(Xm, mu(X, np.random.default_rng(24)))
    assert mu(X[0], np.random.default_rng(25)).shape == (N_VAR,)
    if name.startswith("realvalued"):
        d = Xm - X
        rel = np.abs(d[d != 0]) / (0.1 * 100)
        assert rel.min() >= 2.0**-16 * (1 - 1e-9) and rel.max() <= 1 + 1e-9
        assert stats.kstest(np.log2(rel), "uniform", args=(-16, 16)).pvalue > P_MIN


def test_numpy_and_pymoo_share_the_core():
    """The pymoo mutation's _do and the numpy mutation are the same computation for the same stream."""
    cx_np, mu_np = ops.make_numpy_operators("realvalued", XL, XU)
    _, mu_pm = ops.make_pymoo_operators("realvalued", N_VAR)
    X = np.random.default_rng(31).uniform(0, 100, (500, N_VAR))
    a = mu_np(X, np.random.default_rng(32))
    b = mu_pm._do(_box_problem(), X, random_state=np.random.default_rng(32))
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", ["realvalued", "realvalued_line", "sbx_pm"])
def test_resolve_config_idempotent_and_accepts_dictconfig(name):
    from omegaconf import OmegaConf

    raw = ops.load_operators_config(name)
    c = ops.resolve_config(raw, N_VAR)
    assert ops.resolve_config(c, N_VAR) == c  # the back ends re-resolve an already resolved config
    assert ops.resolve_config(OmegaConf.create(raw), N_VAR) == c
    assert raw["mutation"]["prob_var"] is None  # the input is not mutated
