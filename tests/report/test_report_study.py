"""The study's report: grid view (A12 per pop x gen cell, Holm per question, sentences, heatmap), the
refusal to pool different configs, fixed-point baselines -- on synthetic runs written by the one
writer (report/synthetic.py) -- and one real `experiment=study_smoke` multirun with its resume."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from puma_bench.report import analysis as an
from puma_bench.report import build_report
from puma_bench.report import grid as gr
from puma_bench.report import headline as hl
from puma_bench.report.loading import load_runs
from puma_bench.report.pooling import PoolingError, check_pooling
from puma_bench.report.synthetic import write_run

REF = [1.2, 1.2]   # the reference point every synthetic run below records (its "textbook controller")


def _front(e: float) -> np.ndarray:
    """Two points (0, 1 + e), (1 + e, 0)."""
    return np.array([[0.0, 1.0 + e], [1.0 + e, 0.0]])


def hv_of(e: float) -> float:
    """HV of :func:`_front` on the reference REF: z = f / 1.2, two boxes [0, 1] x [a, 1] and [a, 1] x [0, 1]
    with a = (1 + e) / 1.2, overlapping in [a, 1]^2."""
    a = (1.0 + e) / 1.2
    return 2 * (1 - a) - (1 - a) ** 2


def _write(root: Path, name, e, operators="sbx_pm", pop=4, gen=4, seed=0, algorithm="nsga2", backend="pymoo", **kw):
    F = _front(e)
    kw.setdefault("summary_extra", {"hv_reference": REF, "hv_reference_source": "a test's reference controller"})
    write_run(root / name, archive_F=F, population_F=F, found_at=[1, 2], pop_size=pop, n_gen=gen, seed=seed,
              operators=operators, algorithm=algorithm, backend=backend, scenario="synthetic", **kw)


SEEDS = 10


def _grid_runs(root: Path):
    for pop in (4, 8):
        for s in range(SEEDS):
            # cells pop x 4: realvalued always better (every seed), random search worst
            _write(root, f"rv_{pop}4_{s}", 0.0 + 0.001 * s, "realvalued", pop=pop, seed=s)
            _write(root, f"sb_{pop}4_{s}", 0.05 + 0.001 * s, "sbx_pm", pop=pop, seed=s)
            _write(root, f"rnd_{pop}4_{s}", 0.08 + 0.001 * s, "realvalued", pop=pop, algorithm="random",
                   backend="random", seed=s)
            # cells pop x 8: the same values in both families
            _write(root, f"rv_{pop}8_{s}", 0.02 + 0.001 * s, "realvalued", pop=pop, gen=8, seed=s)
            _write(root, f"sb_{pop}8_{s}", 0.02 + 0.001 * s, "sbx_pm", pop=pop, gen=8, seed=s)
    runs, skipped = load_runs([root])
    assert not skipped
    return runs


def _analyse(runs):
    return an.analyse(runs, an.Options(simulate=False, baseline={"operators": "sbx_pm"}))


def test_tests_table_known_answers(tmp_path):
    secs = _analyse(_grid_runs(tmp_path))
    sec = secs[0]
    assert sec.norm.kind == "reference" and list(sec.norm.nadir) == REF
    got = {r.run.path.name: r for r in sec.results}
    assert got["rv_44_0"].hv_archive == pytest.approx(hv_of(0.0), abs=1e-12)
    assert got["sb_44_9"].hv_archive == pytest.approx(hv_of(0.059), abs=1e-12)
    df = hl.tests_table(sec.comparisons)
    # one question, one family: realvalued vs the baseline sbx_pm only, 4 cells x 4 indicators
    assert set(zip(df.level_a, df.level_b)) == {("realvalued", "sbx_pm")} and set(df.family) == {"operators"}
    assert len(df) == 16 and (df.holm_m == 16).all()
    a = df[(df.n_gen == 4) & (df.pop_size == 4)].set_index("indicator")
    # same seeds and the same first generation (the archives' first rows): paired; every one of the
    # 10 differences favours realvalued, so the exact two-sided signed-rank p is 2 / 2^10
    assert (a.test == "signed-rank").all() and a.p.tolist() == pytest.approx([2 / 2 ** 10] * 4)
    # Holm over the 16 tests of the family: the four smallest p of each separated cell (8 of them) first
    assert a.p_holm.tolist() == pytest.approx([16 * 2 / 2 ** 10] * 4) and (a.verdict == "win").all()
    assert a.loc["hv_archive", "diff"] == pytest.approx(np.median([hv_of(0.001 * s) - hv_of(0.05 + 0.001 * s)
                                                                   for s in range(SEEDS)]))
    # best IAE sum 1 + e: every seed-wise difference is -0.05 rad, so is its interval
    assert (a.loc["best_iae_sum", ["diff", "diff_lo", "diff_hi"]].to_numpy() == pytest.approx([-0.05] * 3))
    assert a.loc["chebyshev", "diff"] == pytest.approx(-0.05)     # max_j (f_j - ideal_j) = 1 + e, ideal (0, 0)
    b = df[(df.n_gen == 8) & (df.pop_size == 4)]
    assert (b.p == 1.0).all() and (b.verdict == "undecided").all()     # equal values: undecided, never "level"
    lines = hl.family_lines(df)
    assert lines == ["**Family `operators`**: 16 tests = 4 cells × 1 pair(s) × 4 indicators (rows 1–16); two-sided "
                     "Wilcoxon signed-rank by seed in 16 (paired: at every seed both groups start from the same first "
                     "generation, checked on the archives), rank-sum in 0; Holm over all 16 at α = 0.05."]
    # random search: a family of its own, each algorithm group against it in the same cell
    r = hl.tests_table(hl.random_search_tests(secs, an.Options(simulate=False)))
    assert set(r.family) == {"vs random search"} and len(r) == 2 * 2 * 4 and (r.holm_m == 16).all()
    assert (r.verdict == "win").all()


def test_sentences_cite_rows_and_say_undecided(tmp_path):
    secs = _analyse(_grid_runs(tmp_path))
    df = hl.tests_table(secs[0].comparisons)
    (s, scale) = hl.sentences(df)
    assert s.startswith("On synthetic / puma560 with nsga2 (pymoo), `realvalued` against `sbx_pm` over 4 cells")
    assert "HV 2▲ 0▼, IGD+ 2▲ 0▼, best IAE sum 2▲ 0▼, best Chebyshev 2▲ 0▼" in s
    assert "at pymoo/nsga2/8×4 (40 evaluations) the best IAE sum differs by -0.05 rad [-0.05 rad, -0.05 rad]" in s
    assert s.endswith("(rows 1–16).")
    assert scale.startswith("0 of 4 HV verdicts change")
    assert "equivalent" not in s and "level" not in s
    assert hl.equivalence_line(df).startswith("Equivalence: not tested. TOST on A12 at ±0.06 needs n ≥ 397")


def test_heatmap_of_a_grid_block(tmp_path):
    df = hl.tests_table(_analyse(_grid_runs(tmp_path / "runs"))[0].comparisons)
    ((key, block),) = gr.grid_blocks(df)
    assert key == ("synthetic / puma560", "pymoo", "nsga2", "realvalued", "sbx_pm") and len(block) == 16
    p = gr.heatmap(block, "igd_plus_archive", tmp_path / "h.png", "IGD+")
    assert p.is_file() and p.stat().st_size > 5000 and p.read_bytes()[:4] == b"\x89PNG"


def _misleading_runs(root: Path):
    """A tuner's truth: `balanced` finds controllers better than the reference on both joints; `extremes`
    only controllers excellent on one joint and unacceptable on the other (each point is worse than the
    reference (1, 1) somewhere). `extremes` sets the pooled nadir at 40 rad, so on the pooled scale HV
    counts its per-joint minima (0.01 rad) and prefers it."""
    for s in range(10):
        j = 1e-4 * s
        bal = np.array([[0.3, 0.3], [0.2, 0.5], [0.5, 0.2]]) + j
        ext = np.array([[0.01, 40.0], [40.0, 0.01], [0.05, 2.0], [2.0, 0.05]]) + j
        for name, F in (("balanced", bal), ("extremes", ext)):
            write_run(root / f"{name}_{s}", archive_F=F, population_F=F, found_at=[50] * len(F), pop_size=4,
                      n_gen=24, n_evals=100, seed=s, operators=name,
                      summary_extra={"hv_reference": [1.0, 1.0], "hv_reference_source": "the textbook controller"})


def test_the_headline_is_right_where_the_pooled_scale_misleads(tmp_path):
    _misleading_runs(tmp_path / "runs")
    runs, _ = load_runs([tmp_path / "runs"])
    pooled = an.analyse(runs, an.Options(simulate=False, hv_scale="pooled", baseline={"operators": "extremes"}))
    hv = [c for c in pooled[0].comparisons if c.indicator == "hv_archive"][0]
    assert hv.verdict == "loss" and hv.a12 == 0.0          # the pooled-nadir HV prefers the extremes
    out = build_report([tmp_path / "runs"], tmp_path / "r.md", simulate=False, baseline={"operators": "extremes"})
    df = pd.read_csv(out.with_name("r_tests.csv"), index_col="row").set_index("indicator")
    assert (df.verdict == "win").all()                     # the truth, on every headline indicator
    assert df.loc["hv_archive", "verdict_pooled"] == "loss" and bool(df.loc["hv_archive", "scale_dependent"])
    assert df.loc["hv_archive", "median_b"] == 0.0         # no `extremes` point beats the reference everywhere
    text = out.read_text()
    assert "HV 1▲ 0▼, IGD+ 1▲ 0▼, best IAE sum 1▲ 0▼, best Chebyshev 1▲ 0▼" in text
    assert "1 of 1 HV verdicts change on the pooled ideal–nadir or the log scale (scale-dependent: rows 1)" in text
    assert "r = (1, 1) rad: the textbook controller" in text
    assert len(text.splitlines()) <= 300 and text.index("## The answer") < text.index("## Design")


def test_a_run_listed_under_two_names_is_counted_once(tmp_path):
    """Two folders with one config digest (seed included) are one run: the second is left out as a
    duplicate, so a cell has n = 2, not 3 (a study's suite arm once repeated the grid's PUMA 560 cell)."""
    _write(tmp_path, "a", 0.0, "realvalued", seed=0, pop=2, summary_extra={"config_digest": "d0"})
    _write(tmp_path, "b", 0.01, "realvalued", seed=1, pop=2, summary_extra={"config_digest": "d1"})
    _write(tmp_path, "c_same_as_a", 0.0, "realvalued", seed=0, pop=2, summary_extra={"config_digest": "d0"})
    runs, skipped = load_runs([tmp_path])
    assert sorted(r.path.name for r in runs) == ["a", "b"]
    (dup,) = skipped
    assert dup.path.name == "c_same_as_a" and dup.reason.startswith(f"duplicate of {tmp_path / 'a'}")
    # a digest copied into another run's summary (other bits: another archive) does not drop that run
    _write(tmp_path, "d_copied_digest", 0.02, "realvalued", seed=2, pop=2, summary_extra={"config_digest": "d0"})
    runs, skipped = load_runs([tmp_path])
    assert sorted(r.path.name for r in runs) == ["a", "b", "d_copied_digest"] and len(skipped) == 1


def test_runs_differing_in_a_non_factor_key_are_grouped_never_pooled(tmp_path):
    _write(tmp_path, "a", 0.0, "realvalued", seed=0)
    _write(tmp_path, "b", 0.01, "realvalued", seed=1, config_extra={"operators": {"repair": "reflect"}})
    _write(tmp_path, "c", 0.02, "sbx_pm", seed=0)
    runs, _ = load_runs([tmp_path])
    with pytest.raises(PoolingError, match=r"operators\.repair") as err:   # the rule, on the five factors
        check_pooling(runs, an.GROUP_FACTORS)
    assert "operators=realvalued" in str(err.value)
    # the report makes the key a factor: runs a and b are two groups, and its first line says so
    out = tmp_path / "rep" / "r.md"
    res = subprocess.run([sys.executable, "-m", "puma_bench.report", str(tmp_path), "--out", str(out), "--no-simulate"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert out.read_text().splitlines()[2].startswith("**Not compared: `operators.repair`.**")
    df = pd.read_csv(out.with_suffix(".csv"))
    groups = df.drop_duplicates("run").groupby(["operators", "operators.repair"], dropna=False).run.nunique()
    assert sorted(groups.tolist()) == [1, 1, 1]   # realvalued/clip, realvalued/reflect, sbx_pm: never pooled


def test_refuses_a_key_differing_across_groups_but_accepts_factors(tmp_path):
    _write(tmp_path, "a", 0.0, "realvalued", seed=0, config_extra={"evaluator": "numba"})
    _write(tmp_path, "b", 0.01, "sbx_pm", seed=0, config_extra={"evaluator": "pinocchio"})
    runs, _ = load_runs([tmp_path])
    with pytest.raises(PoolingError, match="across groups: evaluator"):
        check_pooling(runs, an.GROUP_FACTORS)
    # operators' own settings differ with the level, the seed and tracking differ freely: accepted
    d = tmp_path / "ok"
    _write(d, "a", 0.0, "realvalued", seed=0, config_extra={"operators": {"d": 0.25}, "tracking": {"enabled": True}})
    _write(d, "b", 0.01, "sbx_pm", seed=3, config_extra={"operators": {"eta": 20}})
    runs, _ = load_runs([d])
    assert check_pooling(runs, an.GROUP_FACTORS) == []


def test_fixed_baselines_are_rows_of_the_long_table(tmp_path):
    _grid_runs(tmp_path / "runs")
    point = np.array([0.05, 0.05])     # on the reference (1.2, 1.2): HV = (1 - 0.05 / 1.2)^2
    with pytest.raises(ValueError, match="the grid view compares each operator family with a baseline"):
        build_report([tmp_path / "runs"], tmp_path / "r.md", simulate=False, grid=True)
    assert not (tmp_path / "r.md").exists() and not (tmp_path / "r_files").exists()  # refused before writing
    out = build_report(
        [tmp_path / "runs"],
        tmp_path / "r.md",
        simulate=False,
        grid=True,
        baseline={"operators": "sbx_pm"},
        fixed_baselines={("synthetic", "puma560"): {"uniform": point}},
        preamble="## First\n\nvalidity here",
        appendix={"validity": ("the validity check", "# Validity\n\nall of it")},
    )
    df = pd.read_csv(out.with_suffix(".csv"))
    row = df[df.algorithm == "uniform"]
    assert len(row) == 1 and row["value"].iloc[0] == pytest.approx((1 - 0.05 / 1.2) ** 2)
    assert row["backend"].iloc[0] == "fixed"
    text = out.read_text()
    assert text.index("## The answer") < text.index("## Design") < text.index("## First") < text.index("## Baselines")
    # per configuration: no front (0, 1 + e), (1 + e, 0) is below 0.05 on both joints, so no run dominates
    # the point (0.05, 0.05); every run dominates the reference (1.2, 1.2)
    shares = pd.read_csv(out.with_name("r_baselines.csv"))
    assert set(shares.baseline) == {"uniform", "the HV reference controller"}
    assert (shares[shares.baseline == "uniform"].share == 0).all()
    assert (shares[shares.baseline == "the HV reference controller"].share == 1).all()
    assert len(shares) == 2 * 10        # every configuration (group), never pooled
    assert "[r_validity.md](r_validity.md): the validity check" in text
    assert (tmp_path / "r_validity.md").read_text().endswith("# Validity\n\nall of it\n")
    assert len(gr.grid_blocks(pd.read_csv(out.with_name("r_tests.csv"), index_col="row"))) == 1
    assert text.count("![HV grid") == 1 and text.count("![IGD+ grid") == 1


def test_study_smoke_multirun_and_resume(tmp_path):
    """The real command at toy size: 2 x 2 cells x 3 families x 3 seeds + NSGA-III (2 families) + random."""
    sweep = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "puma_bench", "experiment=study_smoke", f"output_root={tmp_path}",
           f"hydra.sweep.dir={sweep}"]
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=1200)
    assert res.returncode == 0, res.stderr[-2000:]
    runs, skipped = load_runs([sweep])
    assert not skipped and len(runs) == 12 * 3 + 2 * 3 + 4 * 3
    assert sum(r.get("algorithm") == "random" for r in runs) == 12
    assert {r.n_evals for r in runs if r.get("algorithm") == "random"} == {6 * 2, 6 * 3, 8 * 2, 8 * 3}
    report = (sweep / "report.md").read_text()
    assert "## The answer: does each operators level beat `sbx_pm`?" in report and "## Baselines" in report
    assert "- Power: the headline family holds m = " in report and len(report.splitlines()) <= 300
    g = pd.read_csv(sweep / "report_tests.csv", index_col="row")
    assert len(g) == (4 * 2 + 1) * 4           # (2 families x 4 cells + NSGA-III's 1) x 4 indicators
    assert set(g.level_b) == {"sbx_pm"} and (g.verdict == "untested").all()   # 3 seeds: fewer than 5
    r = pd.read_csv(sweep / "report_random_tests.csv", index_col="row")
    assert set(r.level_b) == {"random"}
    csv = pd.read_csv(sweep / "report.csv")
    # the paper's Table 1 lies outside realistic's stable gain space (tests/problem): no baseline row for it
    assert {"random", "best uniform gains"} <= set(csv["algorithm"]) and "paper Table 1" not in set(csv["algorithm"])
    # its last line: the wall, every run's evaluations, the kernel's speed beside it and the share it makes
    clock = res.stdout.strip().splitlines()[-1]
    assert clock.startswith(f"study: {len(runs)} runs and {sum(r.n_evals for r in runs):,} simulated evaluations in ")
    speeds = dict(re.findall(r"(\w+ realistic) ([\d,]+)/s", clock))
    assert set(speeds) == {"puma560 realistic"}, clock     # the smoke study has no suite arm
    share = re.search(r"needs ([\d.]+) s for them: simulation is (\d+)% of the wall", clock)
    need = sum(r.n_evals / float(speeds[f"{r.robot} realistic"].replace(",", "")) for r in runs)
    assert share and abs(float(share[1]) - need) <= 0.05 + 0.01 * need and 0 <= int(share[2]) < 100, clock
    # resume: the same command recomputes nothing
    res2 = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=1200)
    assert res2.returncode == 0
    assert "no run was simulated in it (every run was complete already)" in res2.stdout.strip().splitlines()[-1]
    assert res2.stdout.count("skipping") == len(runs) and "done:" not in res2.stdout
    # the report alone, from the finished folder: the same grid table, no job started
    res3 = subprocess.run([sys.executable, "-m", "puma_bench.study", str(sweep), "--out", str(tmp_path / "again.md")],
                          capture_output=True, text=True, cwd=tmp_path, timeout=1200)
    assert res3.returncode == 0, res3.stderr[-2000:]
    assert pd.read_csv(tmp_path / "again_tests.csv", index_col="row").equals(g)
    assert "## The answer" in (tmp_path / "again.md").read_text() and "row" in (tmp_path / "again.md").read_text()
    # a study folder whose multirun.yaml does not hold the report's question (one made before it was
    # recorded): conf/config.yaml's is used, and said; a bad or incomplete --baseline: one line
    mr = sweep / "multirun.yaml"
    cfg = OmegaConf.load(mr)
    assert OmegaConf.to_container(cfg.hydra.callbacks.sweep_outputs) == {
        "_target_": "puma_bench.app.study.StudyOutputs", "compare": ["operators"], "baseline": {"operators": "sbx_pm"}}
    del cfg.hydra.callbacks.sweep_outputs.compare
    del cfg.hydra.callbacks.sweep_outputs.baseline
    OmegaConf.save(cfg, mr)
    again = [sys.executable, "-m", "puma_bench.study", str(sweep), "--out", str(tmp_path / "old.md")]
    for extra, line in [
        (
            ["--baseline", "algorithm=nsga2"],
            "puma_bench.study: error: hydra.callbacks.sweep_outputs.baseline.operators "
            "is missing: the study sets every operator family against one (e.g. sbx_pm)",
        ),
        (
            ["--baseline", "pop_size=8"],
            "puma_bench.study: error: --baseline must be a mapping {factor: level}, factors "
            "out of backend, algorithm, operators or dotted config keys, got {'pop_size': '8'}",
        ),
    ]:
        res4 = subprocess.run(again + extra, capture_output=True, text=True, cwd=tmp_path, timeout=600)
        assert res4.returncode == 2 and res4.stderr.strip().splitlines() == [line], res4.stderr[-2000:]
        assert not (tmp_path / "old.md").exists()
    res5 = subprocess.run(again, capture_output=True, text=True, cwd=tmp_path, timeout=1200)
    assert res5.returncode == 0, res5.stderr[-2000:]
    assert res5.stderr.strip().splitlines() == [
        f"puma_bench.study: note: {sweep} records no report question (not a sweep, or one made before it was "
        "recorded): conf/config.yaml's is used, compare operators, baseline operators=sbx_pm"]
    assert pd.read_csv(tmp_path / "old_tests.csv", index_col="row").equals(g)


def test_the_study_command_on_a_plain_sweep_says_so_in_one_line(tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / "multirun.yaml").write_text("hydra:\n  mode: MULTIRUN\nseed: 0\n")   # a sweep's, no study block
    res = subprocess.run([sys.executable, "-m", "puma_bench.study", str(sweep)], capture_output=True, text=True,
                         timeout=300, cwd=tmp_path)
    assert res.returncode == 2 and res.stderr.strip().splitlines() == [
        f"puma_bench.study: error: {sweep} is a sweep, not a study (its multirun.yaml has no study block); its "
        f"report: python -m puma_bench.report {sweep}"], res.stderr
    assert sorted(p.name for p in sweep.iterdir()) == ["multirun.yaml"]
