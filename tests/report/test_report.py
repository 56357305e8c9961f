"""puma_bench.report on small synthetic runs written in the experiments/README.md format."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from puma_bench.indicators import hypervolume as hvm
from puma_bench.report import analysis as an
from puma_bench.report import build_report
from puma_bench.report import indicators as ind
from puma_bench.report import statistics as st
from puma_bench.report.loading import Run, load_run, load_runs
from puma_bench.report.synthetic import write_run

# Two 2-D runs. Pooled front = A's three points (B's are dominated) -> ideal (1, 1), nadir (4, 4).
A2 = np.array([[1.0, 4.0], [2.0, 2.0], [4.0, 1.0]])
B2 = np.array([[3.0, 3.0], [1.5, 5.0]])
# normalised: A -> (0, 1), (1/3, 1/3), (1, 0); B -> (2/3, 2/3), (1/6, 4/3) (outside the 1.1 box in z2)
HV_A = (1 / 3) * 0.1 + (2 / 3) * (1.1 - 1 / 3) + 0.1 * 1.1
HV_B = (1.1 - 2 / 3) ** 2
IGD_B = (math.sqrt(5) / 6 + math.sqrt(2) / 3 + 2 / 3) / 3


def _two_runs(tmp_path, **kw):
    write_run(tmp_path / "a", archive_F=A2, population_F=A2, found_at=[10, 20, 30], pop_size=3, n_gen=9,
              n_evals=30, operators="realvalued", seed=0, **kw)
    write_run(tmp_path / "b", archive_F=B2, population_F=B2, found_at=[5, 30], pop_size=3, n_gen=9,
              n_evals=30, operators="sbx_pm", seed=0, **kw)
    runs, skipped = load_runs([tmp_path])
    assert not skipped
    return runs


def _section(runs, **opts):
    """The one section of ``runs``; on the pooled scale unless asked (the hand-computed numbers below)."""
    opts.setdefault("hv_scale", "pooled")
    secs = an.analyse(runs, an.Options(simulate=False, **opts))
    assert len(secs) == 1
    return secs[0]


def _all_text(out):
    """The report and every appendix it links (``<stem>_*.md`` beside it)."""
    return "\n".join(p.read_text() for p in [out, *sorted(out.parent.glob(f"{out.stem}_*.md"))])


def _by_name(sec):
    return {r.run.path.name: r for r in sec.results}


# ------------------------------------------------------------------------------ normalisation, HV, IGD+

def test_pooled_normalisation_numbers(tmp_path):
    sec = _section(_two_runs(tmp_path))
    norm = sec.norm
    np.testing.assert_allclose(norm.ideal, [1, 1])
    np.testing.assert_allclose(norm.nadir, [4, 4])
    assert norm.kept.all() and norm.k == 2
    np.testing.assert_allclose(np.sort(norm.front, axis=0), np.sort(A2, axis=0))
    np.testing.assert_allclose(norm.transform(B2), [[2 / 3, 2 / 3], [1 / 6, 4 / 3]])
    assert norm.n_pooled == 10


def test_hv_and_igd_plus_hand_computed_2d(tmp_path):
    sec = _section(_two_runs(tmp_path))
    assert sec.hv_method == "exact"
    r = _by_name(sec)
    assert r["a"].hv_archive == pytest.approx(HV_A, abs=1e-12)
    assert r["b"].hv_archive == pytest.approx(HV_B, abs=1e-12)
    assert r["a"].hv_population == pytest.approx(HV_A, abs=1e-12)
    assert r["a"].igd_plus_archive == pytest.approx(0.0, abs=1e-12)
    # IGD+ is in the objectives' own units (rad), so B's is the normalised one times the range 3
    assert r["b"].igd_plus_archive == pytest.approx(3 * IGD_B, abs=1e-12)
    assert r["a"].n_nd_archive == 3 and r["b"].n_nd_population == 2


def test_exact_hv_3d_by_inclusion_exclusion():
    assert hvm.exact_hv(np.array([[0.1, 0.2, 0.3]])) == pytest.approx(1.0 * 0.9 * 0.8)
    two = np.array([[0.1, 0.2, 0.3], [0.5, 0.0, 0.1]])
    box = lambda p: np.prod(1.1 - p)  # noqa: E731
    expected = box(two[0]) + box(two[1]) - box(np.maximum(two[0], two[1]))
    assert hvm.exact_hv(two) == pytest.approx(expected)
    # a point outside the reference box contributes nothing
    assert hvm.exact_hv(np.vstack([two, [[1.2, 0.0, 0.0]]])) == pytest.approx(expected)


def test_monte_carlo_hv_agrees_with_exact_within_its_standard_error():
    rng = np.random.default_rng(3)
    Z = np.abs(rng.normal(size=(60, 4)))
    Z /= np.linalg.norm(Z, axis=1, keepdims=True)
    exact = hvm.exact_hv(Z)
    eng = hvm.HVEngine(4, "mc", n_samples=2 ** 16, seed=1)
    hv, se = eng.value(Z)
    assert 0 < se < 0.01
    assert abs(hv - exact) < 4 * se
    assert hv != exact  # it is an estimate, not the exact value by accident


def test_anytime_curve_exact_and_mc_and_evals_to_target():
    Z = np.array([[0.0, 1.0], [1 / 3, 1 / 3], [1.0, 0.0]])
    found = np.array([10, 20, 30])
    ex = hvm.HVEngine(2, "exact").curve(Z, found)
    assert ex.at(9) == 0.0
    assert ex.at(15) == pytest.approx(1.1 * 0.1)                       # only (0, 1)
    assert ex.at(25) == pytest.approx(hvm.exact_hv(Z[:2]))
    assert ex.at(30) == pytest.approx(HV_A) and ex.final == pytest.approx(HV_A)
    assert ex.evals_to(0.05) == 10 and ex.evals_to(0.5) == 20 and ex.evals_to(HV_A) == 30
    assert ex.evals_to(HV_A + 0.01) is None
    mc = hvm.HVEngine(2, "mc", n_samples=2 ** 16, seed=0).curve(Z, found)
    for b in (15, 25, 30):
        assert abs(mc.at(b) - ex.at(b)) < 4 * mc.se_at(b) + 1e-12
    assert mc.evals_to(0.05) == 10 and mc.evals_to(0.5) == 20 and mc.evals_to(HV_A + 0.05) is None


def test_ecdf_counts_run_target_pairs():
    grid = np.array([0, 10, 20, 100])
    y = ind.ecdf([[5, 15, None], [10, None, None]], 3, grid)
    np.testing.assert_allclose(y, [0, 2 / 6, 3 / 6, 3 / 6])


def test_igd_plus_chunking_matches_one_call():
    rng = np.random.default_rng(0)
    R, Z = rng.random((500, 3)), rng.random((40, 3))
    from pymoo.indicators.igd_plus import IGDPlus

    assert ind.igd_plus(Z, R, chunk_elems=300) == pytest.approx(float(IGDPlus(R).do(Z)), rel=1e-12)


def test_degenerate_objective_is_reported_and_left_out(tmp_path):
    A3 = np.column_stack([A2, [1e-15, 3e-15, 2e-15]])
    # dominated in the two real objectives, non-dominated only through the noise of objective 3:
    # it must not set the nadir once objective 3 is dropped
    B3 = np.array([[5.0, 5.0, 0.0]])
    write_run(tmp_path / "a", archive_F=A3, population_F=A3, found_at=[10, 20, 30], pop_size=3, n_gen=9, n_evals=30)
    write_run(tmp_path / "b", archive_F=B3, population_F=B3, found_at=[5], pop_size=3, n_gen=9, n_evals=30, seed=1)
    runs, _ = load_runs([tmp_path])
    sec = _section(runs)
    assert sec.norm.kept.tolist() == [True, True, False]
    assert sec.norm.degenerate == ["iae3"]
    np.testing.assert_allclose(sec.norm.nadir[:2], [4, 4])
    assert _by_name(sec)["a"].hv_archive == pytest.approx(HV_A, abs=1e-12)
    out = build_report([tmp_path], tmp_path / "rep" / "r.md", simulate=False, hv_scale="pooled")
    text = _all_text(out)
    assert "degenerate: left out" in text and "Degenerate objectives: iae3" in text


def test_non_finite_rows_make_a_run_corrupt(tmp_path):
    # the run never writes NaN or inf (the schema forbids them), so a table holding one was damaged:
    # the run is listed as corrupt with the reason, never filtered and used (issue 15)
    bad = np.vstack([A2, [[np.nan, 1.0], [np.inf, 0.5]]])
    write_run(tmp_path / "a", archive_F=bad, population_F=bad, found_at=[10, 20, 30, 31, 32], pop_size=5,
              n_gen=9, n_evals=50, diverged=[False, False, False, False, True])
    write_run(tmp_path / "b", archive_F=A2, population_F=A2, found_at=[10, 20, 30], pop_size=3, n_gen=9)
    run = load_run(tmp_path / "a")
    assert not isinstance(run, Run) and run.reason.startswith("corrupt: ") and "non-finite" in run.reason
    text = _all_text(build_report([tmp_path], tmp_path / "r.md", simulate=False))
    assert "corrupt: " in text and "non-finite" in text
    assert "nan" not in text.lower().replace("nanosecond", "").replace("non-finite", "") and "inf " not in text


# ------------------------------------------------------------------------------------------ statistics

def test_a12_known_answers():
    assert st.a12([5, 6, 7], [1, 2, 3]) == 1.0
    assert st.a12([1, 2, 3], [5, 6, 7]) == 0.0
    assert st.a12([1, 2, 3], [1, 2, 3]) == 0.5
    assert st.a12([3, 4], [1, 2, 3.5]) == pytest.approx(5 / 6)
    x, y = [0.3, 1.2, 2.2, 2.2, 5.0], [0.1, 2.2, 3.0, 4.0]
    u = stats.mannwhitneyu(x, y, alternative="two-sided").statistic
    assert st.a12(x, y) == pytest.approx(u / (len(x) * len(y)))


def test_a12_magnitude_thresholds():
    assert st.a12_magnitude(0.55) == "negligible" and st.a12_magnitude(0.45) == "negligible"
    assert st.a12_magnitude(0.56) == "small" and st.a12_magnitude(0.40) == "small"
    assert st.a12_magnitude(0.70) == "medium" and st.a12_magnitude(0.30) == "medium"
    assert st.a12_magnitude(0.71) == "large" and st.a12_magnitude(0.0) == "large"


def test_holm_by_hand():
    p = [0.01, 0.04, 0.03, 0.005]
    # sorted 0.005*4 = 0.02, 0.01*3 = 0.03, 0.03*2 = 0.06, 0.04*1 -> max(0.06, 0.04) = 0.06
    np.testing.assert_allclose(st.holm(p), [0.03, 0.06, 0.06, 0.02])
    np.testing.assert_allclose(st.holm([0.5, 0.9]), [1.0, 1.0])
    assert len(st.holm([])) == 0


def test_rank_sum_is_scipy_two_sided_and_describe_matches_numpy():
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=7), rng.normal(0.8, size=9)
    u, p = st.rank_sum(x, y)
    ref = stats.mannwhitneyu(x, y, alternative="two-sided")
    assert (u, p) == (pytest.approx(ref.statistic), pytest.approx(ref.pvalue))
    assert p != pytest.approx(stats.mannwhitneyu(x, y, alternative="less").pvalue)
    d = st.describe(x)
    assert d["median"] == pytest.approx(np.median(x)) and d["std"] == pytest.approx(np.std(x, ddof=1))
    assert d["iqr"] == pytest.approx(np.subtract(*np.percentile(x, [75, 25])))
    assert d["best"] == x.max() and st.describe(x, higher_is_better=False)["best"] == x.min()
    assert st.mark(0.01, 0.9) == "▲" and st.mark(0.01, 0.1) == "▼" and st.mark(0.2, 0.9) == "="
    assert st.mark(0.01, 0.1, higher_is_better=False) == "▲"


def test_friedman_matches_scipy_and_ranks_by_hand():
    B = np.array([[3.0, 2.0, 1.0], [3.0, 1.0, 2.0], [3.0, 2.0, 1.0], [2.0, 3.0, 1.0], [3.0, 2.0, 1.0]])
    out = st.friedman(B)
    ref = stats.friedmanchisquare(B[:, 0], B[:, 1], B[:, 2])
    assert out["statistic"] == pytest.approx(ref.statistic) and out["pvalue"] == pytest.approx(ref.pvalue)
    np.testing.assert_allclose(
        out["avg_ranks"], [(1 + 1 + 1 + 2 + 1) / 5, (2 + 3 + 2 + 1 + 2) / 5, (3 + 2 + 3 + 3 + 3) / 5]
    )
    assert st.nemenyi_cd(3, 10) == pytest.approx(2.343 * math.sqrt(12 / 60), rel=1e-3)  # Demsar 2006, q_0.05 = 2.343


# ---------------------------------------------------------------------------- a whole synthetic report

def _grid_sweep(root, n_good=6, n_bad=6, n_few=3, third=0):
    """realvalued clearly better than sbx_pm (every front scaled 0.8 vs 1.0), plus a second cell with
    only ``n_few`` runs per operator, and optionally ``third`` runs of realvalued_line."""
    base = np.array([[1.0, 4.0, 2.0], [2.0, 2.0, 3.0], [4.0, 1.0, 2.5], [3.0, 3.0, 1.0]])
    rng = np.random.default_rng(0)
    i = 0
    for ops, n, q in (("realvalued", n_good, 0.8), ("sbx_pm", n_bad, 1.0), ("realvalued_line", third, 0.9)):
        for s in range(n):
            F = base * (q + 0.01 * rng.random())
            write_run(root / f"{i}_operators={ops},seed={s}", archive_F=F, population_F=F, operators=ops, seed=s,
                      pop_size=4, n_gen=24, n_evals=100, found_at=[5, 30, 60, 100])
            i += 1
    for ops, q in (("realvalued", 0.8), ("sbx_pm", 1.0)):
        for s in range(n_few):
            F = base * (q + 0.01 * rng.random())
            write_run(root / f"{i}_small_{ops},seed={s}", archive_F=F, population_F=F, operators=ops, seed=s,
                      pop_size=2, n_gen=49, n_evals=100, found_at=[5, 30, 60, 100])
            i += 1
    return i


def test_report_comparisons_against_scipy_and_fewer_than_five_message(tmp_path):
    _grid_sweep(tmp_path / "sweep")
    runs, _ = load_runs([tmp_path / "sweep"])
    sec = _section(runs)
    comps = [c for c in sec.comparisons if c.indicator == "hv_archive"]
    big = [c for c in comps if c.cell["pop_size"] == 4][0]
    small = [c for c in comps if c.cell["pop_size"] == 2][0]
    assert (big.level_a, big.level_b) == ("realvalued", "sbx_pm")
    assert big.tested and big.a12 == 1.0 and big.magnitude == "large" and big.mark == "▲"
    xa = [r.hv_archive for r in sec.groups[("pymoo", "nsga2", "realvalued", 4, 24)]]
    xb = [r.hv_archive for r in sec.groups[("pymoo", "nsga2", "sbx_pm", 4, 24)]]
    assert big.p == pytest.approx(stats.mannwhitneyu(xa, xb, alternative="two-sided").pvalue)
    assert big.median_a == pytest.approx(np.median(xa)) and big.median_a > big.median_b
    tested = [c for c in sec.comparisons if c.tested]
    assert len(tested) == 4  # HV, IGD+, best IAE sum, Chebyshev in the big cell; the small cell is not tested
    np.testing.assert_allclose([c.p_holm for c in tested], st.holm([c.p for c in tested]))
    assert not small.tested and "fewer than 5" in small.reason
    igd = [c for c in sec.comparisons if c.indicator == "igd_plus_archive" and c.tested][0]
    assert igd.a12 == 0.0 and igd.mark == "▲"  # lower IGD+ is better

    out = build_report([tmp_path / "sweep"], tmp_path / "reports" / "grid.md", simulate=False)
    text = _all_text(out)
    assert "not tested: 3 vs 3 runs, fewer than 5 in a group" in text
    assert "`realvalued` against `sbx_pm` over 1 cell" in out.read_text()
    tests = pd.read_csv(out.with_name("grid_tests.csv"), index_col="row")
    hv = tests[(tests.indicator == "hv_archive") & (tests.pop_size == 4)].iloc[0]
    # unpaired: no archived row lies in the first generation, so the common start cannot be checked
    assert (hv.verdict, hv.a12, hv.test) == ("win", 1.0, "rank-sum") and hv.p == pytest.approx(big.p)


def test_friedman_runs_for_three_operator_families(tmp_path):
    _grid_sweep(tmp_path / "s", n_good=5, n_bad=5, n_few=0, third=5)
    runs, _ = load_runs([tmp_path / "s"])
    sec = _section(runs)
    assert len(sec.friedman) == 1
    fr = sec.friedman[0]
    assert fr.levels == ["realvalued", "realvalued_line", "sbx_pm"] and fr.n_blocks == 5 and not fr.reason
    assert fr.avg_ranks == pytest.approx([1.0, 2.0, 3.0])
    groups = [[r.hv_archive for r in sorted(sec.groups[("pymoo", "nsga2", lv, 4, 24)], key=lambda r: r.run.seed)]
              for lv in fr.levels]
    assert fr.pvalue == pytest.approx(stats.friedmanchisquare(*groups).pvalue)
    out = build_report([tmp_path / "s"], tmp_path / "f.md", simulate=False)
    assert any((out.parent / "f_files").glob("*_cd_*.png"))


def test_incomplete_runs_are_listed_and_skipped(tmp_path):
    root = tmp_path / "sweep"
    _two_runs(root)
    write_run(root / "failed", archive_F=A2, status=None, pop_size=3, n_gen=9,
              error={"type": "RuntimeError", "message": "boom: the kernel diverged", "traceback": "..."})
    write_run(root / "status_failed", archive_F=A2, status="failed", pop_size=3, n_gen=9)
    write_run(root / "killed", archive_F=A2, status=None, pop_size=3, n_gen=9)
    (root / "corrupt").mkdir()
    (root / "corrupt" / "summary.json").write_text("{not json")
    write_run(root / "no_archive", archive_F=A2, pop_size=3, n_gen=9)
    (root / "no_archive" / "archive.parquet").unlink()
    runs, skipped = load_runs([root])
    assert sorted(r.path.name for r in runs) == ["a", "b"]
    assert sorted(s.path.name for s in skipped) == ["corrupt", "failed", "killed", "no_archive", "status_failed"]
    by = {s.path.name: s for s in skipped}
    assert by["failed"].error == "RuntimeError: boom: the kernel diverged"
    assert "status is 'failed'" in by["status_failed"].reason
    text = build_report([root], tmp_path / "r.md", simulate=False).read_text()
    assert "**2 complete** and used, **5 left out**" in text
    assert "RuntimeError: boom: the kernel diverged" in text and "`sweep/killed`" in text   # relative to the report


def test_scenarios_and_robots_are_never_pooled(tmp_path):
    _two_runs(tmp_path / "r")
    write_run(tmp_path / "p" / "x", archive_F=A2 * 10, population_F=A2 * 10, scenario="paper", pop_size=3, n_gen=9)
    write_run(tmp_path / "q" / "y", archive_F=A2 * 3, population_F=A2 * 3, robot="other_arm", pop_size=3, n_gen=9)
    runs, _ = load_runs([tmp_path])
    secs = an.analyse(runs, an.Options(simulate=False, hv_scale="pooled"))
    assert [(s.scenario, s.robot, len(s.results)) for s in secs] == [
        ("paper", "puma560", 1), ("realistic", "other_arm", 1), ("realistic", "puma560", 2)]
    np.testing.assert_allclose(secs[0].norm.nadir, [40, 40])
    np.testing.assert_allclose(secs[2].norm.nadir, [4, 4])
    text = _all_text(build_report([tmp_path], tmp_path / "r.md", simulate=False))
    for s in ("## Scenario `paper`, robot `puma560`", "## Scenario `realistic`, robot `other_arm`",
              "## Scenario `realistic`, robot `puma560`"):
        assert s in text


def test_csv_shape_and_figures(tmp_path):
    _grid_sweep(tmp_path / "sweep", n_few=0)
    out = build_report([tmp_path / "sweep"], tmp_path / "reports" / "name.md", simulate=False)
    assert out == tmp_path / "reports" / "name.md"
    df = pd.read_csv(tmp_path / "reports" / "name.csv")
    n_runs = 12
    # per run: archive HV at 4 budgets (the last = its own final budget) + final HV pop, IGD+ x2,
    # best IAE sum, Chebyshev, two counts, wall time, evals/s (these runs record different reference
    # points, so HV is on the pooled scale and there are no other scales)
    assert len(df) == n_runs * (4 + 9)
    assert list(df.columns) == [
        "problem",
        "scenario",
        "robot",
        "n_obj",
        "backend",
        "algorithm",
        "operators",
        "pop_size",
        "n_gen",
        "seed",
        "run",
        "hv_method",
        "indicator",
        "budget",
        "budget_label",
        "value",
        "se",
    ]
    assert df.groupby(["run", "indicator", "budget"]).size().max() == 1
    assert set(df.problem) == {"realistic / puma560"} and set(df.n_obj) == {3}
    assert sorted(df[df.indicator == "hv_archive"].budget.unique()) == [10, 25, 50, 100]
    assert np.isfinite(df.value).all() and not df.isna().any().any()
    files = sorted((tmp_path / "reports" / "name_files").glob("*.png"))
    names = {p.name.split("_", 2)[-1] for p in files}
    assert {"hv_vs_evals.png", "box_hv.png", "ecdf.png", "parallel.png", "spearman.png"} <= names
    for p in files:
        assert p.stat().st_size > 1000 and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"(name_files/{p.name})" in _all_text(out)


def test_best_run_is_simulated_against_paper_table1(tmp_path):
    rng = np.random.default_rng(0)
    F = np.array([[4.0, 4.0, 14.0, 0.008, 4.5, 3e-5], [2.0, 6.0, 15.0, 0.009, 4.0, 2e-5]])
    X = np.vstack([np.full(12, 60.0), rng.uniform(20, 90, 12)])
    write_run(tmp_path / "r", archive_F=F, archive_X=X, population_F=F, population_X=X, pop_size=2, n_gen=2)
    out = build_report([tmp_path], tmp_path / "rep.md")
    text = _all_text(out)
    assert "paper Table 1 (pinocchio)" in text and "Could not simulate" not in text
    for name in ("realistic_puma560_best_angles.png", "realistic_puma560_best_iae.png"):
        p = tmp_path / "rep_files" / name
        assert p.stat().st_size > 1000 and p.read_bytes()[:4] == b"\x89PNG"
    from puma_bench.problem.problem import evaluate, reference_gains

    ref = evaluate(reference_gains("paper_table1"), "realistic", evaluator="pinocchio", allow_out_of_bounds=True)[0]
    from puma_bench.report.format import f

    assert "| paper Table 1 (pinocchio) | " + " | ".join(f(v, 4) for v in ref) + " |" in text


def _report_text(path):
    """The report without what differs from one call to the next (date, timings, its own file names)."""
    keep = [line for line in path.read_text().splitlines() if not line.startswith(("Generated ", "Report time"))]
    return "\n".join(keep).replace(path.stem, "STEM")


def test_figure_workers_write_the_same_bytes_as_drawing_here(tmp_path):
    """Figures pickled to forked workers before their first draw come out as the same PNG bytes, the best
    run's constrained-layout figure included, and the report says it waited for the workers. Both
    reports are built in fresh interpreters: workers are forked only from a process with one thread,
    and the comparison is then about the workers alone, not about what earlier tests left in this one."""
    import difflib
    import subprocess
    import sys

    _grid_sweep(tmp_path / "sweep", n_few=0)
    X = np.random.default_rng(1).uniform(20, 90, (4, 12))
    # inside the realistic reference point (synthetic.HV_REFERENCE), so that HV > 0 and the ECDF is drawn
    F = np.array([[0.4, 1.0, 14.0, 0.8, 1.5, 0.3], [0.2, 1.6, 15.0, 0.9, 1.0, 0.2],
                  [0.3, 1.5, 13.0, 1.0, 1.2, 0.4], [0.5, 0.9, 16.0, 0.7, 1.8, 0.1]])
    write_run(tmp_path / "six" / "r", archive_F=F, archive_X=X, population_F=F, population_X=X, pop_size=4, n_gen=2)
    code = ("import sys; from pathlib import Path; from puma_bench.report import build_report; "
            "build_report([Path(sys.argv[1])], Path(sys.argv[2]), simulate=sys.argv[3] == '1', "
            "figure_workers=int(sys.argv[4]))")
    for root, sim in ((tmp_path / "sweep", False), (tmp_path / "six", True)):
        made = {}
        for label, workers in (("here", 0), ("forked", 2)):
            made[label] = tmp_path / f"{root.name}_{label}.md"
            proc = subprocess.run([sys.executable, "-c", code, str(root), str(made[label]), "1" if sim else "0",
                                   str(workers)], capture_output=True, text=True, timeout=300)
            assert proc.returncode == 0, proc.stderr[-3000:]
        here, forked = made["here"], made["forked"]
        assert "waiting for the figure workers" in forked.read_text().split("Report time")[1].splitlines()[0]
        assert "waiting for the figure workers" not in here.read_text()
        diff = list(difflib.unified_diff(_report_text(here).splitlines(), _report_text(forked).splitlines(),
                                         lineterm=""))
        assert not diff, "\n".join(diff[:40])
        a = sorted((tmp_path / f"{root.name}_here_files").glob("*.png"))
        b = sorted((tmp_path / f"{root.name}_forked_files").glob("*.png"))
        assert [p.name for p in a] == [p.name for p in b] and len(a) >= (7 if sim else 5)
        for x, y in zip(a, b):
            assert x.read_bytes() == y.read_bytes(), x.name


def test_figure_workers_auto_is_one_per_core_and_none_on_one_core():
    from puma_bench.report.figures import figure_workers

    assert [figure_workers(n) for n in (1, 2, 3, 8)] == [0, 2, 3, 4]


def test_cli_writes_markdown_csv_and_states_the_command(tmp_path):
    from puma_bench.report.__main__ import main

    _two_runs(tmp_path / "sweep")
    assert main([str(tmp_path / "sweep"), "--out", str(tmp_path / "out" / "x.md"), "--no-simulate"]) == 0
    text = _all_text(tmp_path / "out" / "x.md")
    assert (
        f"Report command: `python -m puma_bench.report {tmp_path / 'sweep'} --out {tmp_path / 'out' / 'x.md'} "
        "--no-simulate`"
        in text
    )
    assert (tmp_path / "out" / "x.csv").is_file()
    assert "python -m puma_bench operators=realvalued seed=0" in text   # summary `command`
    assert "0000000synthetic" in text                                     # runs' git commit


def test_monte_carlo_is_used_above_the_exact_limit(tmp_path):
    rng = np.random.default_rng(1)
    for i, q in enumerate((0.8, 1.0)):
        U = np.abs(rng.normal(size=(150, 4)))
        U /= np.linalg.norm(U, axis=1, keepdims=True)
        write_run(tmp_path / f"r{i}", archive_F=U * q, population_F=U[:10] * q, pop_size=10, n_gen=14, seed=i)
    runs, _ = load_runs([tmp_path])
    sec = _section(runs, exact_max=100, mc_samples=2 ** 15)
    assert sec.hv_method == "mc"
    exact = _section(runs, hv_method="exact")
    for a, b in zip(sec.results, exact.results):
        assert abs(a.hv_archive - b.hv_archive) < 4 * a.hv_archive_se
    text = _all_text(build_report([tmp_path], tmp_path / "mc.md", simulate=False, mc_samples=2 ** 15,
                                  hv_scale="pooled"))
    assert "**HV method: Monte Carlo**" in text and "32768 points" in text


def test_a_sweeps_question_is_read_back_from_its_multirun_yaml(tmp_path):
    from puma_bench.core.settings import ConfigError
    from puma_bench.report.loading import sweep_question

    assert sweep_question(tmp_path) is None                       # no multirun.yaml: a run folder
    mr = tmp_path / "multirun.yaml"
    mr.write_text("hydra:\n  callbacks:\n    sweep_outputs:\n      _target_: puma_bench.app.callbacks.SweepOutputs\n")
    assert sweep_question(tmp_path) is None                       # a sweep made before the question was configured
    mr.write_text("hydra:\n  callbacks:\n    sweep_outputs:\n      compare: [operators, pop_size]\n"
                  "      baseline: {operators: realvalued}\n")
    assert sweep_question(tmp_path) == {"compare": ["operators", "pop_size"], "baseline": {"operators": "realvalued"}}
    mr.write_text("hydra:\n  callbacks:\n    sweep_outputs:\n      compare: operators\n      baseline: {}\n")
    with pytest.raises(ConfigError) as err:
        sweep_question(tmp_path)
    assert str(err.value) == (f"{mr}: hydra.callbacks.sweep_outputs.compare must be a non-empty list of distinct "
                              "names out of backend, algorithm, operators, pop_size, n_gen or dotted config keys (e.g. "
                              "operators.mutation.range), got 'operators'")
    mr.write_text("hydra: [unclosed\n")
    with pytest.raises(ConfigError, match=r"multirun.yaml: cannot read hydra.callbacks.sweep_outputs"):
        sweep_question(tmp_path)


def test_without_a_baseline_the_levels_are_compared_in_sorted_order(tmp_path):
    _grid_sweep(tmp_path / "sweep", n_good=5, n_bad=5, n_few=0)
    text = build_report([tmp_path / "sweep"], tmp_path / "r.md", simulate=False).read_text()
    assert "## The answer: how do the operators levels compare?" in text and "`realvalued` against `sbx_pm`" in text
    text = build_report([tmp_path / "sweep"], tmp_path / "r.md", simulate=False,
                        baseline={"operators": "realvalued"}).read_text()
    assert "## The answer: does each operators level beat `realvalued`?" in text
    assert "`sbx_pm` against `realvalued`" in text


def test_nondominated_unique_is_the_unique_rows_filtered_in_their_order():
    """The same rows, bit for bit and in np.unique's order, as the definition: the unique rows of F, then the
    non-dominated ones among them; on integer grids (ties, duplicates), continuous sets and sets holding 0 and -0."""
    from puma_bench.indicators.pareto import nondominated_mask

    rng = np.random.default_rng(3)
    for trial in range(200):
        n, m = int(rng.integers(1, 600)), int(rng.integers(2, 8))
        F = rng.integers(0, 5, size=(n, m)).astype(float) + 1 if trial % 2 else rng.random((n, m))
        if trial % 3 == 0:
            F = np.vstack([F, F[rng.integers(0, n, n // 2)]])
        if trial % 10 == 0:
            F[: max(1, n // 4), 0] = -0.0 if trial % 20 else 0.0
        U = np.unique(F, axis=0)
        want = U[nondominated_mask(U)]
        got = ind.nondominated_unique(F)
        assert got.shape == want.shape and got.tobytes() == want.tobytes(), trial
    assert ind.nondominated_unique(np.zeros((0, 3))).shape == (0, 3)
