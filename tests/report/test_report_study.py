"""The study's report: grid view (A12 per pop x gen cell, Holm per question, sentences, heatmap), the
refusal to pool different configs, fixed-point baselines -- on synthetic runs written by the one
writer (report/synthetic.py) -- and one real `experiment=study_smoke` multirun with its resume."""

from __future__ import annotations

import subprocess
import sys
from math import comb
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from puma_bench.report import analysis as an
from puma_bench.report import build_report
from puma_bench.report import grid as gr
from puma_bench.report.loading import load_runs
from puma_bench.report.pooling import PoolingError, check_pooling
from puma_bench.report.synthetic import write_run


def _front(e: float) -> np.ndarray:
    """Two points (0, 1 + e), (1 + e, 0): with the pooled front (0, 1), (1, 0) (e = 0) the normalised
    HV is 2 * 1.1 * (0.1 - e) - (0.1 - e)^2, decreasing in e."""
    return np.array([[0.0, 1.0 + e], [1.0 + e, 0.0]])


def hv_of(e: float) -> float:
    return 2 * 1.1 * (0.1 - e) - (0.1 - e) ** 2


def _write(root: Path, name, e, operators="sbx_pm", pop=4, gen=4, seed=0, algorithm="nsga2", backend="pymoo", **kw):
    F = _front(e)
    write_run(root / name, archive_F=F, population_F=F, found_at=[1, 2], pop_size=pop, n_gen=gen, seed=seed,
              operators=operators, algorithm=algorithm, backend=backend, scenario="synthetic", **kw)


def _grid_runs(root: Path):
    for s in range(6):
        # cell 4x4: realvalued always better (complete separation), random search worst
        _write(root, f"rv_44_{s}", 0.0 + 0.001 * s, "realvalued", seed=s)
        _write(root, f"sb_44_{s}", 0.05 + 0.001 * s, "sbx_pm", seed=s)
        _write(root, f"rnd_44_{s}", 0.08 + 0.001 * s, "realvalued", algorithm="random", backend="random", seed=s)
        # cell 4x8: the same six values in both families
        _write(root, f"rv_48_{s}", 0.02 + 0.001 * s, "realvalued", gen=8, seed=s)
        _write(root, f"sb_48_{s}", 0.02 + 0.001 * s, "sbx_pm", gen=8, seed=s)
    runs, skipped = load_runs([root])
    assert not skipped
    return runs


def test_grid_table_known_answers(tmp_path):
    runs = _grid_runs(tmp_path)
    secs = an.analyse(runs, an.Options(simulate=False))
    df = gr.grid_table(secs, "sbx_pm")
    assert set(df["family"]) == {"realvalued"} and set(df["algorithm"]) == {"nsga2"}
    a = df[(df.n_gen == 4) & (df.indicator == "hv_archive")].iloc[0]
    hv = secs[0].results
    got = {r.run.path.name: r.hv_archive for r in hv}
    assert got["rv_44_0"] == pytest.approx(hv_of(0.0), abs=1e-9) and got["sb_44_5"] == pytest.approx(
        hv_of(0.055), abs=1e-9
    )
    # complete separation, 6 vs 6: exact two-sided p = 2 / C(12, 6); Holm over the 2 cells of the question
    assert a["a12"] == 1.0 and a["p"] == pytest.approx(2 / comb(12, 6), rel=1e-9)
    assert a["p_holm"] == pytest.approx(2 * 2 / comb(12, 6), rel=1e-9) and a["holm_m"] == 2 and a["mark"] == "▲"
    assert a["a12_lo"] == 1.0 and a["a12_hi"] == 1.0          # every bootstrap resample is separated too
    assert not a["equivalent"] and a["vs_random_a12"] == 1.0 and a["vs_random_mark"] == "▲"
    b = df[(df.n_gen == 8) & (df.indicator == "hv_archive")].iloc[0]
    assert b["a12"] == 0.5 and b["p"] == pytest.approx(1.0) and b["mark"] == "="
    assert not b["equivalent"]                # 6 runs: no evidence of equivalence either
    assert np.isnan(b["vs_random_a12"])       # no random search in that cell
    pop = df[(df.n_gen == 4) & (df.indicator == "hv_population")].iloc[0]
    assert pop["mark"] == "▲"                 # population = archive here


def test_winner_sentences_and_heatmap(tmp_path):
    secs = an.analyse(_grid_runs(tmp_path / "runs"), an.Options(simulate=False))
    df = gr.grid_table(secs, "sbx_pm")
    (s,) = gr.winner_sentences(df)
    assert "on the archive HV `realvalued` beats `sbx_pm` in 1 of 2 cells (4×4), loses in 0" in s
    assert "1 are undecided (neither a significant difference nor equivalence)" in s
    assert "disagree" not in s
    # a cell where the indicators disagree is named
    df2 = df.copy()
    df2.loc[(df2.n_gen == 4) & (df2.indicator == "hv_population"), "mark"] = "▼"
    assert "The two indicators disagree" in gr.winner_sentences(df2)[0] and "in 4×4" in gr.winner_sentences(df2)[0]
    p = gr.heatmap(df, tmp_path / "h.png", df["problem"].iloc[0], "nsga2", "realvalued")
    assert p.is_file() and p.stat().st_size > 5000


def test_headline_cites_the_grid_rows_and_both_indicators(tmp_path):
    secs = an.analyse(_grid_runs(tmp_path / "runs"), an.Options(simulate=False))
    df = gr.grid_table(secs, "sbx_pm").reset_index(drop=True)
    lines = gr.headline(df)
    text = "\n".join(lines)
    assert "archive HV: `realvalued` wins 1 of 2 cells, `sbx_pm` 0" in text
    assert "The two indicators agree in every cell." in text
    (row44,) = [ln for ln in lines if ln.startswith("| 4×4 |")]
    i = int(df.index[(df.n_gen == 4) & (df.indicator == "hv_archive")][0]) + 1
    assert f"**realvalued** (A12 1.00 [1.00, 1.00], Holm p {df.loc[i - 1, 'p_holm']:.2g}; row {i})" in row44
    assert "| 1.00 ▲ |" in row44                         # random search beaten in that cell
    (row48,) = [ln for ln in lines if ln.startswith("| 4×8 |")]
    assert row48.count("undecided") == 2 and "level" not in text and "| — |" in row48
    # one indicator significant, the other not: named as a disagreement, never as agreement
    df2 = df.copy()
    df2.loc[(df2.n_gen == 4) & (df2.indicator == "hv_population"), "mark"] = "="
    t2 = "\n".join(gr.headline(df2))
    assert "different verdicts in 1 of 2 cells (4×4)" in t2 and "| **no** |" in t2
    prob = df["problem"].iloc[0]
    t3 = "\n".join(gr.headline(df, {prob: "this problem **fails the validity check**"}))
    assert "Note: this problem **fails the validity check**." in t3


def test_a_run_listed_under_two_names_is_counted_once(tmp_path):
    """Two folders with one config digest (seed included) are one run: the second is left out as a
    duplicate, so a cell has n = 2, not 3 (a study's suite arm once repeated the grid's PUMA 560 cell)."""
    _write(tmp_path, "a", 0.0, "realvalued", seed=0, summary_extra={"config_digest": "d0"})
    _write(tmp_path, "b", 0.01, "realvalued", seed=1, summary_extra={"config_digest": "d1"})
    _write(tmp_path, "c_same_as_a", 0.0, "realvalued", seed=0, summary_extra={"config_digest": "d0"})
    runs, skipped = load_runs([tmp_path])
    assert sorted(r.path.name for r in runs) == ["a", "b"]
    (dup,) = skipped
    assert dup.path.name == "c_same_as_a" and dup.reason.startswith(f"duplicate of {tmp_path / 'a'}")


def test_refuses_to_pool_runs_that_differ_in_a_non_factor_key(tmp_path):
    _write(tmp_path, "a", 0.0, "realvalued", seed=0)
    _write(tmp_path, "b", 0.01, "realvalued", seed=1, config_extra={"operators": {"repair": "reflect"}})
    _write(tmp_path, "c", 0.02, "sbx_pm", seed=0)
    runs, _ = load_runs([tmp_path])
    with pytest.raises(PoolingError, match=r"operators\.repair") as err:
        check_pooling(runs, an.GROUP_FACTORS)
    assert "operators=realvalued" in str(err.value)
    # the report refuses on the command line: one line, exit 2, no report written
    out = tmp_path / "rep" / "r.md"
    res = subprocess.run([sys.executable, "-m", "puma_bench.report", str(tmp_path), "--out", str(out), "--no-simulate"],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "operators.repair" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not out.exists() and not (tmp_path / "rep").exists()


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
    point = np.array([0.05, 0.05])     # normalised the same (ideal 0, nadir 1): HV = (1.1 - 0.05)^2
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
    )
    df = pd.read_csv(out.with_suffix(".csv"))
    row = df[df.algorithm == "uniform"]
    assert len(row) == 1 and row["value"].iloc[0] == pytest.approx(1.05 ** 2) and row["backend"].iloc[0] == "fixed"
    text = out.read_text()
    assert (
        text.index("## First") < text.index("## Fixed-point baselines") < text.index("## Where does each family win?")
    )
    assert "| synthetic / puma560 | uniform | 1.1025 |" in text
    g = pd.read_csv(out.with_name("r_grid.csv"))
    assert len(g) == 4 and set(g["indicator"]) == {"hv_archive", "hv_population"}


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
    assert "## Where does each family win?" in report and "## Fixed-point baselines" in report
    assert "## Design: seeds from a power calculation" in report
    g = pd.read_csv(sweep / "report_grid.csv")
    assert len(g) == (4 * 2 + 1) * 2            # (2 families x 4 cells + NSGA-III's 1) x 2 indicators
    assert g["vs_random_a12"].notna().sum() == 9
    csv = pd.read_csv(sweep / "report.csv")
    # the paper's Table 1 lies outside realistic's stable gain space (tests/problem): no baseline row for it
    assert {"random", "best uniform gains"} <= set(csv["algorithm"]) and "paper Table 1" not in set(csv["algorithm"])
    # resume: the same command recomputes nothing
    res2 = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=1200)
    assert res2.returncode == 0
    assert res2.stdout.count("skipping") == len(runs) and "done:" not in res2.stdout
    # the report alone, from the finished folder: the same grid table, no job started
    res3 = subprocess.run([sys.executable, "-m", "puma_bench.study", str(sweep), "--out", str(tmp_path / "again.md")],
                          capture_output=True, text=True, cwd=tmp_path, timeout=1200)
    assert res3.returncode == 0, res3.stderr[-2000:]
    assert pd.read_csv(tmp_path / "again_grid.csv").equals(g)
    assert "## Headline" in (tmp_path / "again.md").read_text() and "row " in (tmp_path / "again.md").read_text()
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
            "out of backend, algorithm, operators, got {'pop_size': '8'}",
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
    assert pd.read_csv(tmp_path / "old_grid.csv").equals(g)
