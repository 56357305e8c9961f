"""Write synthetic runs in the exact per-run format of ``experiments/README.md`` (for tests and timing).

:func:`write_run` writes one run folder from given objective arrays; :func:`write_sweep` writes a
Hydra-like sweep of runs with random fronts of a chosen size. ``python -m puma_bench.report.synthetic
OUT --runs 40 --archive 2000`` writes a sweep and times ``build_report`` on it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from puma_bench.core import schema
from puma_bench.indicators.hypervolume import hypervolume
from puma_bench.indicators.pareto import nondominated_mask
from puma_bench.run import results

from . import build_report

# the reference point a synthetic run records (summary.json hv_reference) when it has the scenario's PUMA 560
# objectives: realistic's is its textbook PD's IAE (conf/scenario/realistic.yaml), rounded
HV_REFERENCE = {
    "realistic": [1.43, 3.87, 23.4, 3.02, 2.60, 1.75],
    "paper": [38.397, 115.192, 230.383, 1.0, 57.596, 1.0],
    "ideal": [38.397, 115.192, 230.383, 1.0, 57.596, 1.0],
}


def _hv_reference(scenario: str, n: int, A: np.ndarray) -> np.ndarray:
    """The scenario's PUMA 560 reference point when it has ``n`` objectives, else 1.1 x the largest finite value."""
    ref = HV_REFERENCE.get(scenario)
    if ref is not None and len(ref) == n:
        return np.asarray(ref, dtype=float)
    top = float(np.max(A[np.isfinite(A)])) if np.isfinite(A).any() else 1.0
    return np.full(n, max(1.0, top * 1.1))


def _scale(scale, n_obj: int) -> np.ndarray:
    """``scale`` for ``n_obj`` objectives (cycled when it has another length)."""
    return np.resize(np.asarray(scale, dtype=float), n_obj)


def _gains(n_rows: int, n: int, rng) -> np.ndarray:
    return rng.uniform(0.0, 100.0, size=(n_rows, 2 * n))


def _tables(A, P, AX, PX, found_at, div, var, obj):
    """(archive, population, finite rows of P): the two tables as the run writer stores them."""
    arch = pd.DataFrame(np.hstack([AX, A]), columns=var + obj)
    arch["found_at"] = found_at.astype(np.int64)
    arch["dominated_at"] = np.zeros(len(A), dtype=np.int64)   # given fronts: nothing evicted
    arch["final"] = True
    pop = pd.DataFrame(np.hstack([PX, P]), columns=var + obj)
    finite = np.isfinite(P).all(1)
    nd = np.zeros(len(P), bool)
    if finite.any():
        nd[finite] = nondominated_mask(P[finite])
    pop["nondominated"] = nd
    pop["diverged"] = div
    pop["rank"] = np.where(nd, 0, 1).astype(np.int64)
    return arch, pop, finite


def _history(A, found_at, href, n_evals, pop_size, n_gen, wall_time, obj) -> pd.DataFrame:
    """One row per generation: the archive found by then, its HV, sizes and per-objective min / median."""
    rows = []
    exact = len(A) <= 150  # the stored hv of big synthetic archives is a cheap stand-in (the report recomputes HV)
    hv = (lambda S: hypervolume(S, href) if len(S) else 0.0) if exact else (lambda S: len(S) / max(1, len(A)))
    for g in range(n_gen + 1):
        ne = n_evals if g == n_gen else min(n_evals, pop_size * (g + 1))   # the last row: the run's evaluations
        sub = A[found_at <= ne]
        ok = sub[np.isfinite(sub).all(1)]
        row = {"generation": g, "n_evals": ne, "hv": hv(ok), "archive_hv": hv(ok), "archive_hv_se": 0.0,
               "archive_size": len(ok), "n_diverged": 0, "wall_time": wall_time * (g + 1) / (n_gen + 1),
               "eval_time": 0.8 * wall_time * (g + 1) / (n_gen + 1)}
        for j in range(len(obj)):
            row[f"{obj[j]}_min"] = float(ok[:, j].min()) if len(ok) else 0.0
            row[f"{obj[j]}_median"] = float(np.median(ok[:, j])) if len(ok) else 0.0
        rows.append(row)
    return pd.DataFrame(rows)


def _write_config(path: Path, cfg: dict, config_extra: dict | None, overrides: str) -> None:
    """``.hydra/config.yaml`` (``cfg`` with ``config_extra`` merged into the groups it names) and overrides.yaml."""
    for key, value in (config_extra or {}).items():   # e.g. {"operators": {"repair": "reflect"}}
        if isinstance(value, dict) and isinstance(cfg.get(key), dict):
            cfg[key] = {**cfg[key], **value}
        else:
            cfg[key] = value
    (path / ".hydra" / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    (path / ".hydra" / "overrides.yaml").write_text(overrides)


def write_run(path, *, archive_F, found_at=None, population_F=None, scenario: str = "realistic",
              robot: str = "puma560", algorithm: str = "nsga2", operators: str = "sbx_pm",
              backend: str = "pymoo", pop_size: int = 10, n_gen: int = 5, seed: int = 0,
              n_evals: int | None = None, wall_time: float = 1.0, diverged=None, archive_X=None,
              population_X=None, status: str | None = "complete", error: dict | None = None,
              summary_extra: dict | None = None, write_history: bool = True,
              config_extra: dict | None = None) -> Path:
    """Write one run folder. ``status=None`` writes no summary.json (an incomplete run); ``error``
    writes error.json ({type, message, traceback}). ``config_extra``: more keys of .hydra/config.yaml
    (merged into the groups it names)."""
    path = Path(path)
    (path / ".hydra").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed + 12345)
    A = np.asarray(archive_F, dtype=float)
    n = A.shape[1]
    n_evals = int(n_evals if n_evals is not None else pop_size * (n_gen + 1))
    found_at = (np.sort(rng.integers(1, n_evals + 1, size=len(A))) if found_at is None
                else np.asarray(found_at, dtype=np.int64))
    P = A[: pop_size] if population_F is None else np.asarray(population_F, dtype=float)
    div = np.zeros(len(P), bool) if diverged is None else np.asarray(diverged, bool)
    AX = _gains(len(A), n, rng) if archive_X is None else np.asarray(archive_X, float)
    PX = _gains(len(P), n, rng) if population_X is None else np.asarray(population_X, float)
    var, obj = schema.variable_names(n), schema.objective_names(n)

    arch, pop, finite = _tables(A, P, AX, PX, found_at, div, var, obj)
    href = _hv_reference(scenario, n, A)
    history = _history(A, found_at, href, n_evals, pop_size, n_gen, wall_time, obj) if write_history else None
    cfg = {"seed": seed, "scenario": {"name": scenario}, "robot": {"name": robot}, "algorithm": {"name": algorithm},
           "pop_size": pop_size, "n_gen": n_gen, "operators": {"name": operators}, "backend": {"name": backend}}
    _write_config(path, cfg, config_extra, f"- operators={operators}\n- seed={seed}\n")
    if error is not None:
        results.write_json(error, path / schema.ERROR)
    summary = None
    if status is not None:
        ok = A[np.isfinite(A).all(1)]
        bc = int(np.argmin(np.linalg.norm(ok / np.where(ok.max(0) > 0, ok.max(0), 1.0), axis=1))) if len(ok) else 0
        summary = {
            "seed": seed, "experiment": "synthetic", "scenario": scenario, "robot": robot,
            "algorithm": algorithm, "operators": operators, "backend": backend,
            "evaluator": str(cfg.get("evaluator", "numba")),   # as its config says (a run's labels are checked)
            "pop_size": pop_size, "n_gen": n_gen, "n_evals": n_evals,
            "final_hv": hypervolume(P[finite], href) if finite.any() and finite.sum() <= 150 else 0.5,
            "final_archive_hv": hypervolume(ok, href) if 0 < len(ok) <= 150 else 0.5, "final_archive_hv_se": 0.0,
            "archive_size": len(ok), "hv_reference": list(map(float, href)), "n_obj": n,
            "objective_names": obj, "variable_names": var, "wall_time": wall_time, "eval_time": 0.8 * wall_time,
            "tracking_time": 0.0, "n_diverged_total": int(div.sum()),
            "best_compromise": {"gains": dict(zip(var, map(float, AX[bc]))) if len(AX) else {},
                                "iae": dict(zip(obj, map(float, ok[bc]))) if len(ok) else {}},
            "versions": {"puma-bench": "0.1.0", "pymoo": "0.6.2", "numpy": np.__version__},
            "git_commit": "0000000synthetic", "status": status, "platform": "synthetic",
            "command": f"python -m puma_bench operators={operators} seed={seed} pop_size={pop_size} n_gen={n_gen}",
        }
        summary.update(summary_extra or {})
    results.write_run(path, n, history=history, population=pop, archive=arch, summary=summary)
    return path


def random_front(n_points: int, n_obj: int, rng, scale, quality: float = 1.0, spread: float = 0.1) -> np.ndarray:
    """A random mutually non-dominated set near the sphere of radius ``quality`` (x ``scale``)."""
    U = np.abs(rng.normal(size=(n_points, n_obj)))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    U *= quality * rng.uniform(1.0, 1.0 + spread, size=(n_points, 1))
    U = U[nondominated_mask(U)]
    return U * _scale(scale, n_obj) * 0.5


def write_sweep(root, *, n_runs: int = 40, archive: int = 2000, pop_size: int = 100, n_gen: int = 100,
                scenario: str = "realistic", operators=("realvalued", "sbx_pm"), seed: int = 0,
                effect: float = 0.03, robot: str = "puma560", n_obj: int = 6) -> Path:
    """A sweep of ``n_runs`` runs (alternating operators, seeds 0..), archives of about ``archive``
    points found over pop_size x (n_gen + 1) evaluations; ``operators[0]`` fronts are ``effect`` closer.
    ``robot`` and ``n_obj`` (objectives = joints) go into every run's summary and tables."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    (root / "multirun.yaml").write_text("hydra:\n  mode: MULTIRUN\n")
    rng = np.random.default_rng(seed)
    scale = np.asarray(HV_REFERENCE[scenario])
    n_evals = pop_size * (n_gen + 1)
    for i in range(n_runs):
        ops = operators[i % len(operators)]
        q = 1.0 - (effect if ops == operators[0] else 0.0) + rng.normal(0, 0.01)
        F = random_front(int(archive * 1.1), n_obj, rng, scale, quality=q)
        found = np.sort(rng.integers(1, n_evals + 1, size=len(F)))
        # earlier finds are worse: push the early half outwards, keep them non-dominated among themselves
        P = random_front(pop_size, n_obj, rng, scale, quality=q * 1.02)
        write_run(root / f"{i}_operators={ops},seed={i // len(operators)}", archive_F=F, found_at=found,
                  population_F=P, scenario=scenario, robot=robot, operators=ops, pop_size=pop_size, n_gen=n_gen,
                  seed=i // len(operators), n_evals=n_evals, wall_time=float(rng.uniform(50, 70)))
    return root


def write_suite(root, problems=(("puma560", 6), ("panda", 7), ("ur5", 6)), *, seeds: int = 5,
                operators=("realvalued", "sbx_pm"), quality=None, n_points: int = 12, pop_size: int = 4,
                n_gen: int = 24, n_evals=None, scenario: str = "realistic", seed: int = 0) -> Path:
    """A suite sweep: for each problem (robot, n_obj) x operators x ``seeds`` seeds, one run whose archive is
    the problem's base front (``n_points`` points, a fixed random front per problem) scaled by a quality factor
    (smaller = better) plus a little noise; found_at spread over the budget.

    ``quality``: {operators: [factor per problem]}; default: ``operators[0]`` 0.8 + 0.05 i on problem i, every
    other level 1.0 (so ``operators[0]`` is better on every problem, by a different margin on each).
    ``n_evals``: the budget of every run, or one per problem (default pop_size x (n_gen + 1))."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    (root / "multirun.yaml").write_text("hydra:\n  mode: MULTIRUN\n")
    rng = np.random.default_rng(seed)
    if quality is None:
        quality = {op: [(0.8 + 0.05 * i) if op == operators[0] else 1.0 for i in range(len(problems))]
                   for op in operators}
    budgets = n_evals if isinstance(n_evals, (list, tuple)) else [n_evals] * len(problems)
    job = 0
    for i, (robot, n_obj) in enumerate(problems):
        base = random_front(n_points, n_obj, rng, np.ones(n_obj), quality=1.0, spread=0.0) + 0.1
        ne = int(budgets[i] if budgets[i] is not None else pop_size * (n_gen + 1))
        # one reference point per problem, above every run's front (as a problem's own is one point)
        top = max(max(q[i] for q in quality.values()) + 0.005, 1.0)
        extra = {"hv_reference": [float(x) for x in 1.2 * top * base.max(0)]}
        for op in operators:
            for s in range(seeds):
                F = base * (quality[op][i] + 0.005 * rng.random())
                found = np.sort(rng.integers(1, ne + 1, size=len(F)))
                found[-1] = ne
                write_run(root / f"{job}_operators={op},robot={robot},seed={s}", archive_F=F, population_F=F,
                          found_at=found, scenario=scenario, robot=robot, operators=op, pop_size=pop_size,
                          n_gen=n_gen, seed=s, n_evals=ne, summary_extra=extra)
                job += 1
    return root


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--archive", type=int, default=2000)
    ap.add_argument("--no-report", action="store_true")
    a = ap.parse_args(argv)
    t = time.perf_counter()
    root = write_sweep(a.out, n_runs=a.runs, archive=a.archive)
    print(f"wrote {a.runs} runs to {root} in {time.perf_counter() - t:.1f} s")
    if not a.no_report:
        t = time.perf_counter()
        out = build_report([root], root / "report.md")
        print(f"report {out} in {time.perf_counter() - t:.1f} s")


if __name__ == "__main__":
    main()
