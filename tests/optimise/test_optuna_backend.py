"""The Optuna back end beyond the contract (tests/optimise/test_backend_contract.py: same seed ->
same bits, refusals up front): ask-tell with one batch per generation for every supported
combination, the app's files, and BLX-alpha vs GEATbx intermediate recombination."""

import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

optuna = pytest.importorskip("optuna")

from puma_bench.core.paths import load_group  # noqa: E402
from puma_bench.optimise.backends import get_backend  # noqa: E402
from puma_bench.optimise.backends.base import BatchProblem, RunSpec  # noqa: E402
from puma_bench.optimise.operators import intermediate_recombination, repair  # noqa: E402
from puma_bench.problem.problem import batch_problem  # noqa: E402

PROBLEM = batch_problem("realistic", evaluator="pinocchio")
COMBOS = [("nsga2", "sbx_pm"), ("nsga2", "realvalued"), ("nsga3", "sbx_pm"), ("nsga3", "realvalued"),
          ("tpe", "sbx_pm")]


def spec(algorithm="nsga2", operators="sbx_pm", pop_size=8, n_gen=2, seed=0, **ops):
    o = load_group("operators", operators)
    for k, v in ops.items():
        o[k] = v
    return RunSpec(algorithm=load_group("algorithm", algorithm), operators=o, pop_size=pop_size, n_gen=n_gen,
                   seed=seed)


class Recorder:
    def __init__(self):
        self.gens = []

    def on_generation(self, gen):
        self.gens.append(gen)


def counting(calls: list) -> BatchProblem:
    def evaluate(X):
        calls.append(len(X))
        return PROBLEM.evaluate(X)

    return BatchProblem(evaluate=evaluate, xl=PROBLEM.xl, xu=PROBLEM.xu, n_obj=PROBLEM.n_obj)


@pytest.mark.parametrize("algorithm, operators", COMBOS)
def test_one_batched_evaluation_per_generation_and_the_reports(algorithm, operators):
    calls, rec = [], Recorder()
    res = get_backend("optuna").run(counting(calls), spec(algorithm, operators, n_gen=3), rec)
    assert calls == [8, 8, 8, 8]                       # initial population + 3 generations, one call each
    assert [g.index for g in rec.gens] == [0, 1, 2, 3]
    assert [g.n_evals for g in rec.gens] == [8, 16, 24, 32] and res.n_evals == 32
    evaluated = np.vstack([g.new_X for g in rec.gens])
    assert len(evaluated) == 32   # (not all distinct: a mating without crossover or mutation copies a parent)
    for g in rec.gens:
        assert g.X.shape == (8, 12) and g.F.shape == (8, 6)
        assert np.all(g.X >= PROBLEM.xl) and np.all(g.X <= PROBLEM.xu)
        # the population is made of evaluated solutions, with the objectives they were evaluated to
        i = [int(np.flatnonzero((evaluated == x).all(1))[0]) for x in g.X]
        np.testing.assert_array_equal(np.vstack([h.new_F for h in rec.gens])[i], g.F)
    np.testing.assert_array_equal(res.F, rec.gens[-1].F)
    assert res.nondominated.any()


def test_app_run_writes_the_usual_files_and_is_reproducible(tmp_path):
    """The issue's command, twice with one seed: identical tables; moead: one line, exit 2."""
    cmd = [sys.executable, "-m", "puma_bench", "backend=optuna", "algorithm=nsga2", "operators=sbx_pm",
           "experiment=smoke", "print_every=0"]
    dirs = []
    for i, backend in enumerate(("optuna", "optuna", "pymoo")):
        out = tmp_path / f"r{i}"
        proc = subprocess.run(cmd + [f"output_root={out}", f"backend={backend}"], capture_output=True, text=True,
                              cwd=tmp_path, env=dict(os.environ), timeout=600)
        assert proc.returncode == 0, proc.stderr
        (summary,) = out.rglob("summary.json")
        dirs.append(summary.parent)
    files = [sorted(p.name for p in d.rglob("*") if p.is_file()) for d in dirs]
    assert files[0] == files[1] == files[2]            # the usual files: the same as a pymoo run's
    assert {"archive.parquet", "history.parquet", "population.parquet", "summary.json"} <= set(files[0])
    s = json.loads((dirs[0] / "summary.json").read_text())
    assert (s["backend"], s["algorithm"], s["operators"], s["n_evals"]) == ("optuna", "nsga2", "sbx_pm", 32)
    for table in ("history.parquet", "population.parquet", "archive.parquet"):
        a, b = pd.read_parquet(dirs[0] / table), pd.read_parquet(dirs[1] / table)
        times = [c for c in ("wall_time", "eval_time") if c in a]
        pd.testing.assert_frame_equal(a.drop(columns=times), b.drop(columns=times))
    proc = subprocess.run([sys.executable, "-m", "puma_bench", "backend=optuna", "algorithm=moead", "experiment=smoke",
                           f"output_root={tmp_path / 'refused'}"], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2 and not (tmp_path / "refused").exists()
    assert proc.stderr.strip().splitlines() == [
        "puma_bench: error: algorithm='moead' is not available in backend=optuna; allowed: nsga2, nsga3, tpe "
        "(use backend=pymoo for moead, smsemoa, agemoea)"]


def test_blx_alpha_vs_geatbx_intermediate_child_distribution():
    """BLX-0.25 (Optuna) and intermediate recombination with d = 0.25 (ours): the same uniform law
    on [min - d|P2-P1|, max + d|P2-P1|] when that interval is inside the box; at a bound, Optuna
    redraws (truncated uniform, no mass on the bound) while ours clips (an atom on the bound of
    exactly the overshooting mass). Parents 0.05 and 0.45: the interval is [-0.05, 0.55]."""
    from optuna.distributions import FloatDistribution
    from optuna.samplers.nsgaii import BLXAlphaCrossover
    from optuna.samplers.nsgaii._crossover import perform_crossover
    from optuna.study._multi_objective import _dominates
    from scipy import stats

    n, p1, p2 = 10000, 0.05, 0.45

    def optuna_children(lo, hi):
        dist = FloatDistribution(lo, hi)
        study = optuna.create_study(directions=["minimize", "minimize"])
        for x, f in ((p1, [0.0, 1.0]), (p2, [1.0, 0.0])):   # mutually non-dominated parents
            study.add_trial(optuna.trial.create_trial(params={"x": x}, distributions={"x": dist}, values=f))
        parents = study.get_trials()
        rng = np.random.RandomState(2)
        with pytest.warns(optuna.exceptions.ExperimentalWarning):
            blx = BLXAlphaCrossover(alpha=0.25)
        return np.array([perform_crossover(blx, study, parents, {"x": dist}, rng, 0.5, _dominates)["x"]
                         for _ in range(n)])

    def our_children(lo, hi):
        C1, C2 = intermediate_recombination(np.full((n // 2, 1), p1), np.full((n // 2, 1), p2), 0.25,
                                            np.random.default_rng(1))
        return repair(np.vstack([C1, C2]), [lo], [hi], "clip")[:, 0]

    # inside a wide box: one law, uniform on [-0.05, 0.55]
    wide_o, wide_g = optuna_children(-10.0, 10.0), our_children(-10.0, 10.0)
    assert stats.ks_2samp(wide_o, wide_g).pvalue > 1e-3
    assert stats.kstest(wide_o, stats.uniform(-0.05, 0.6).cdf).pvalue > 1e-3
    # in the box [0, 1]: Optuna truncates, ours clips
    box_o, box_g = optuna_children(0.0, 1.0), our_children(0.0, 1.0)
    assert box_o.min() > 0.0 and box_o.max() <= 0.55
    assert stats.kstest(box_o, stats.uniform(0.0, 0.55).cdf).pvalue > 1e-3
    at_bound = np.mean(box_g == 0.0)
    assert abs(at_bound - 0.05 / 0.6) < 4 * np.sqrt((1 / 12) * (11 / 12) / n)      # the atom: 1/12 of the children
    assert stats.kstest(box_g[box_g > 0], stats.uniform(0.0, 0.55).cdf).pvalue > 1e-3
    assert stats.ks_2samp(box_o, box_g).pvalue < 1e-6                              # and the two laws differ
