"""Benchmarks of the suite: ``python -m puma_bench.bench [--only kernel,compile] [--scenario realistic]``.

Sections (each a small function registered in ``SECTIONS``; add more, e.g. optimizer or tracking
overhead, by appending a function that takes the parsed args and prints its table):

* ``kernel``: closed-loop simulations/s at N = 100 and N = 1000 for the numba kernel (1, 2 threads),
  Pinocchio's batched path ``simulation.closed_loop`` (1, 2 threads) and a plain per-individual
  Pinocchio loop (``loop_closed_loop``: same algorithm, pin.rnea/pin.aba per individual in Python),
  best of ``--repeats``, with the ratios kernel/batched and batched/loop.
* ``compile``: cold compile (fresh NUMBA_CACHE_DIR) and cached start of the kernel, in subprocesses.
* ``optimizer``, ``tracking``: optimiser overhead per generation; a default run with tracking on / off.
* ``api``: ``evaluate(X, "realistic")`` by name against a loaded Scenario at N = 200.
* ``load``: a report's loading of a sweep, every run from its folder against the sweep's table.
* ``hv``: the Monte Carlo HV of one set (report, run archive): sorted-prefix dominance against the in-order scan.
* ``e2e``: ``python -m puma_bench experiment=realvalued seed=0..9`` as typed (the app's launcher, its jobs in
  lockstep groups), then one job after another (``hydra.launcher.lockstep=1``: the launcher before lockstep),
  with ``hydra/launcher=basic`` and ``hydra/launcher=joblib``, against the kernel's one-thread time for
  the same simulations, and their ratio (``--e2e-python``: other checkouts side by side).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from puma_bench.core.paths import conf_dir, load_group
from puma_bench.core.threads import resolve_num_threads
from puma_bench.dynamics.simulation import RowDynamics, SimResult, closed_loop
from puma_bench.model.scenario import Scenario, load_scenario
from puma_bench.optimise.backends import get_backend
from puma_bench.optimise.backends.base import RunSpec
from puma_bench.problem.problem import batch_problem, decode, evaluate, variable_box
from puma_bench.tracking.rerun_tracker import RerunTracker


def loop_closed_loop(scenario: Scenario, X: np.ndarray) -> SimResult:
    """The naive baseline: the one closed loop (``simulation.closed_loop``), one individual at a time,
    with pin.rnea / pin.aba per call (``RowDynamics``): same algorithm, same numbers, no batching."""
    runs = [closed_loop(scenario, X[i:i + 1], dynamics=RowDynamics) for i in range(X.shape[0])]
    return SimResult(np.vstack([r.iae for r in runs]), np.concatenate([r.diverged for r in runs]))


def sample_gains(sc: Scenario, n: int, rng: np.random.Generator) -> np.ndarray:
    """n gain vectors as a run draws them: uniform in the optimisers' variables, decoded."""
    lo, hi = variable_box(sc)
    return decode(rng.uniform(lo, hi, (n, sc.n_var)), sc)


def _best_time(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def section_kernel(args) -> None:
    from puma_bench.dynamics import kernel

    sc = load_scenario(args.scenario)
    rng = np.random.default_rng(0)
    V = len(sc.plant_models)
    print(f"== closed-loop evaluations/s, scenario {sc.name!r} ({sc.control}, RK4 x {sc.substeps} substeps, "
          f"{sc.n_samples} samples, {V} plant variant(s): one evaluation = {V} simulations), best of "
          f"{args.repeats} (round robin); machine: {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f} at start")
    t_warm = kernel.warmup() + kernel.warmup(parallel=True)
    print(f"   (kernel warm-up / cache load: {t_warm:.2f} s, not timed below)")
    rows = []
    for N in args.sizes:
        X = sample_gains(sc, N, rng)
        n_loop = min(N, args.loop_subset)
        runs = {
            "kernel 1t": (N, lambda: kernel.closed_loop(sc, X, num_threads=1)),
            "kernel 2t": (N, lambda: kernel.closed_loop(sc, X, num_threads=2)),
            "pin-batched 1t": (N, lambda: closed_loop(sc, X, num_threads=1)),
            "pin-batched 2t": (N, lambda: closed_loop(sc, X, num_threads=2)),
        }
        best = {k: np.inf for k in runs}
        for _ in range(args.repeats):  # round robin: a burst of load on the shared machine hits all alike
            for k, (_, fn) in runs.items():
                best[k] = min(best[k], _best_time(fn, 1))
        res = {k: runs[k][0] / best[k] for k in runs}
        res["pin-loop 1t"] = n_loop / _best_time(lambda: loop_closed_loop(sc, X[:n_loop]), 1)
        rows.append((N, n_loop, res))
    names = list(rows[0][2])
    print(f"{'N':>6} " + " ".join(f"{k:>16}" for k in names) + f" {'kernel/batched':>15} {'batched/loop':>13}")
    for N, n_loop, res in rows:
        line = f"{N:>6} " + " ".join(f"{res[k]:>16.0f}" for k in names)
        r1 = res["kernel 1t"] / res["pin-batched 1t"]
        r2 = res["kernel 2t"] / res["pin-batched 2t"]
        r3 = res["pin-batched 1t"] / res["pin-loop 1t"]
        print(line + f" {r1:>6.1f}x/{r2:>4.1f}x {r3:>12.1f}x")
        if n_loop < N:
            print(f"{'':>6}  pin-loop at N={N}: timed on the first {n_loop} individuals (once), "
                  "per-individual cost extrapolated (it is linear in N)")
    print(
        f"   kernel/batched: 1 thread / 2 threads; batched/loop: 1 thread; load average {os.getloadavg()[0]:.1f} at end"
    )
    k1 = rows[-1][2]["kernel 1t"]
    print(f"   per evaluation: {V} simulations x {sc.n_samples} samples; kernel 1 thread at N = {rows[-1][0]}: "
          f"{k1:.0f} evaluations/s = {V * k1:.0f} simulations/s = {V * k1 * sc.n_samples / 1e6:.2f} M samples/s")


_COMPILE_SNIPPET = (
    "import time; t0 = time.perf_counter(); "
    "from puma_bench.dynamics import kernel; t1 = time.perf_counter(); "
    "cached = kernel.is_compiled_cached(); t2 = time.perf_counter(); "
    "w = kernel.warmup(); print(cached, t1 - t0, t2 - t1, w)"
)


def _compile_run(cache_dir: str) -> tuple[bool, float, float, float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env, capture_output=True, text=True, check=True)
    cached, t_import, t_check, t_warm = out.stdout.split()
    return cached == "True", float(t_import), float(t_check), float(t_warm)


def section_compile(args) -> None:
    print("== kernel compile time (subprocess, fresh NUMBA_CACHE_DIR; serial kernel = what the default run needs)")
    with tempfile.TemporaryDirectory(prefix="numba_cache_") as d:
        for label in ("cold", "cached"):
            cached, t_import, t_check, t_warm = _compile_run(d)
            print(f"   {label:>6}: import kernel {t_import:5.2f} s, is_compiled_cached() = {cached!s:5} "
                  f"({t_check:.3f} s), warmup() {t_warm:6.2f} s")


def _default_cfg(**overrides) -> dict:
    """The app's default run config (conf/config.yaml + experiment=realvalued), composed by Hydra, with
    ``num_threads: auto`` resolved as for a single run (every core), as the app does at job start."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose("config", overrides=["experiment=realvalued", *[f"{k}={v}" for k, v in overrides.items()]])
    cfg = OmegaConf.to_container(cfg, resolve=True)
    cfg["num_threads"] = resolve_num_threads(cfg["num_threads"])
    return cfg


def section_optimizer(args) -> None:
    """Optimiser overhead per generation (all but the batched evaluation) at pop 100: pymoo, DEAP and
    Optuna (ask-tell, one batch per generation; skipped if the optional extra is not installed)."""
    print(f"== optimiser overhead per generation, NSGA-II, pop 100 x {args.generations} generations, "
          f"scenario {args.scenario!r}, numba evaluator, best of 3")
    print(f"  {'back end':>8} {'operators':>11} {'eval ms/gen':>12} {'overhead ms/gen':>16} {'overhead/eval':>14}")
    problem = batch_problem(args.scenario)
    problem.evaluate(np.full((8, problem.n_var), 50.0))  # compile / load the kernel outside the timing
    backends = ["pymoo", "deap"] + (["optuna"] if importlib.util.find_spec("optuna") else [])
    for backend in backends:
        for ops in ("sbx_pm", "realvalued"):
            spec = RunSpec(algorithm=load_group("algorithm", "nsga2"), operators=load_group("operators", ops),
                           pop_size=100, n_gen=args.generations, seed=0, options=load_group("backend", backend))
            best = None
            for _ in range(3):
                res = get_backend(backend).run(problem, spec)
                if best is None or res.wall_time < best.wall_time:
                    best = res
            gens = args.generations + 1
            ev, over = best.eval_time / gens * 1e3, (best.wall_time - best.eval_time) / gens * 1e3
            print(f"  {backend:>8} {ops:>11} {ev:12.2f} {over:16.2f} {over / ev:13.2f}x")
    if "optuna" not in backends:
        print("   optuna: not installed (pip install -e '.[optuna]')")


def section_tracking(args) -> None:
    """A default run (experiment=realvalued, 100 x 100) with the rerun recording on and off."""
    from puma_bench.run.run import execute

    cfg = _default_cfg(n_gen=args.generations)
    print(f"== tracking overhead: experiment=realvalued, pop 100 x {args.generations} generations, "
          f"rerun recording on vs off, alternating, best of {args.repeats}")
    times = {"off": [], "on": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            for mode in ("off", "on"):
                trackers = [RerunTracker(cfg["tracking"])] if mode == "on" else []
                t0 = time.perf_counter()
                summary = execute(cfg, Path(tmp) / f"{mode}{i}", trackers=trackers, say=None)
                times[mode].append(time.perf_counter() - t0)
    off, on = min(times["off"]), min(times["on"])
    print(f"  tracking off {off:6.2f} s   on {on:6.2f} s   overhead {100 * (on - off) / off:5.1f} %   "
          f"(tracker's own time in the last run: {summary['tracking_time']:.2f} s)")


def section_api(args) -> None:
    """``evaluate(X, "realistic")`` (a scenario name) against ``evaluate(X, loaded_scenario)`` at N = 200."""
    sc = load_scenario(args.scenario)
    X = sample_gains(sc, 200, np.random.default_rng(0))
    evaluate(X, args.scenario)   # kernel loaded, name cached: what every later call sees
    best = {"name": np.inf, "loaded": np.inf}
    for _ in range(max(args.repeats, 5)):   # alternating: load bursts on the shared machine hit both alike
        best["name"] = min(best["name"], _best_time(lambda: evaluate(X, args.scenario), 1))
        best["loaded"] = min(best["loaded"], _best_time(lambda: evaluate(X, sc), 1))
    print(f"== evaluate at N = 200, scenario {args.scenario!r}: by name {best['name'] * 1e3:.1f} ms, loaded "
          f"Scenario {best['loaded'] * 1e3:.1f} ms, name / loaded {best['name'] / best['loaded']:.3f} "
          f"(best of {max(args.repeats, 5)}, load average {os.getloadavg()[0]:.1f})")


def _kernel_time(n_runs: int, pop_size: int, n_gen: int, scenario: str) -> float:
    """Seconds the kernel takes on one thread for a sweep's simulations: n_runs x (n_gen + 1) batches of
    pop_size gain vectors uniform in the box (as a run evaluates them: one batch per generation)."""
    from puma_bench.dynamics import kernel

    sc = load_scenario(scenario)
    kernel.warmup()
    rng = np.random.default_rng(0)
    batches = [sample_gains(sc, pop_size, rng) for _ in range(n_gen + 1)]
    t0 = time.perf_counter()
    for _ in range(n_runs):
        for X in batches:
            kernel.closed_loop(sc, X, num_threads=1)
    return time.perf_counter() - t0


def _sweep_time(python: str, n_runs: int, extra: list[str]) -> tuple[float, int, str, float]:
    """Wall time of ``python -m puma_bench experiment=realvalued seed=0..n-1 [extra]`` as a user types it
    (tracking on, merge and report included), in a fresh folder; (seconds, runs done, status, MB written)."""
    with tempfile.TemporaryDirectory(prefix="puma_e2e_") as tmp:
        cmd = [python, "-m", "puma_bench", "experiment=realvalued", f"seed=0..{n_runs - 1}", *extra,
               f"output_root={tmp}"]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
        wall = time.perf_counter() - t0
        runs = len(list(Path(tmp).rglob("summary.json")))
        ok = proc.returncode == 0 and any(Path(tmp).rglob("report.md"))
        mb = sum(p.stat().st_size for p in Path(tmp).rglob("*.rrd")) / 1e6
        return wall, runs, "ok" if ok else f"FAILED ({proc.returncode}): {proc.stderr[-300:]}", mb


def section_e2e(args) -> None:
    """End to end: ``python -m puma_bench experiment=realvalued seed=0..9`` exactly as typed (the app's
    launcher), then with Hydra's basic and joblib launchers, against the kernel's one-thread time for the
    same simulations, in one run.
    ``--e2e-python`` adds other interpreters (e.g. another checkout's venv) measured side by side."""
    n, pop, gens = args.e2e_runs, 100, 100
    pythons = [sys.executable, *args.e2e_python]
    print(f"== end to end: python -m puma_bench experiment=realvalued seed=0..{n - 1} (tracking on, merge and "
          f"report included), {n} x {pop * (gens + 1):,} simulations; load average {os.getloadavg()[0]:.1f} "
          f"at start, {os.cpu_count()} cores")
    k0 = _kernel_time(n, pop, gens, args.scenario)
    print(f"  kernel alone, 1 thread, {n * pop * (gens + 1):,} simulations in batches of {pop}: {k0:.1f} s")
    launchers = {"as typed": [], "one by one": ["hydra.launcher.lockstep=1"], "basic": ["hydra/launcher=basic"],
                 "joblib": ["hydra/launcher=joblib"]}
    unknown = sorted(set(args.e2e_variants) - set(launchers))
    if unknown:
        raise SystemExit(f"--e2e-variants: unknown {', '.join(unknown)}; allowed: {', '.join(launchers)}")
    variants = [(python, " ".join(launchers[v]) or v, launchers[v]) for python in pythons
                for v in launchers if v in args.e2e_variants]
    # This shared machine's speed drifts by 20-40 % within minutes, so each sweep is set against the
    # kernel timed right before and right after it (one run's simulations, 1/n of the sweep's, scaled
    # by n; the mean of the two), and the rounds alternate their order.
    best: dict[tuple[str, str], tuple] = {}
    for rep in range(args.e2e_repeats):
        for python, label, extra in (variants if rep % 2 == 0 else variants[::-1]):
            before = n * _kernel_time(1, pop, gens, args.scenario)
            wall, runs, status, mb = _sweep_time(python, n, extra)
            after = n * _kernel_time(1, pop, gens, args.scenario)
            kernel_s = (before + after) / 2
            ratio = wall / kernel_s
            print(f"  {python}: {label:<22} {wall:6.1f} s wall, {runs} runs, recordings {mb:5.1f} MB, {status}; "
                  f"kernel beside it {before:.1f} / {after:.1f} s: {ratio:.2f}x"
                  + (f" (repeat {rep + 1})" if args.e2e_repeats > 1 else ""), flush=True)
            prev = best.get((python, label))   # the best ratio of a sweep that succeeded (a failed one never wins)
            if prev is None or (status == "ok", -ratio) > (prev[4] == "ok", -prev[6]):
                best[python, label] = (python, label, wall, runs, status, mb, ratio)
    print("  ratio sweep wall / kernel beside it"
          + (f", the best of {args.e2e_repeats} sweeps each:" if args.e2e_repeats > 1 else ":"))
    for python, label, wall, _runs, _status, _mb, ratio in best.values():
        print(f"    {python}: {label:<22} {ratio:5.2f}x ({wall:.1f} s)")
    print(f"  load average {os.getloadavg()[0]:.1f} at end")


def section_hv(args) -> None:
    """The Monte Carlo HV of one set, as the report and a run's archive compute it: which of 2^16 uniform
    samples some point weakly dominates. The report's kernel (``weakly_dominated(parallel=True)``: bitsets of
    the rows, every core) against the sorted-prefix row scan (``weakly_dominated``, the calling thread: a run's
    archive, and the report's kernel before the bitsets) and the plain in-order scan (``first_dominators >= 0``,
    every core: the kernel before both), on random six-objective fronts of a study archive's sizes; the answers
    are checked equal."""
    from puma_bench.indicators.dominance import first_dominators, weakly_dominated

    rng = np.random.default_rng(0)
    S = rng.uniform(0.0, 1.1, size=(2 ** 16, 6))
    for n in (100, 1000, 3000):
        U = np.abs(rng.normal(size=(n, 6)))
        Z = 0.3 + 0.7 * U / np.linalg.norm(U, axis=1, keepdims=True)   # a front near a sphere, inside the box
        want = first_dominators(Z, S, parallel=True) >= 0
        assert (weakly_dominated(Z, S, parallel=True) == want).all() and (weakly_dominated(Z, S) == want).all()
        old = _best_time(lambda: first_dominators(Z, S, parallel=True), args.repeats)
        prefix = _best_time(lambda: weakly_dominated(Z, S), args.repeats)
        new = _best_time(lambda: weakly_dominated(Z, S, parallel=True), args.repeats)
        print(f"== MC HV, {n} points x 2^16 samples: in-order scan {old * 1e3:.1f} ms (every core), sorted prefix "
              f"{prefix * 1e3:.1f} ms (one thread), bitsets {new * 1e3:.1f} ms (every core): bitsets "
              f"{old / new:.1f}x the in-order scan (best of {args.repeats}, load average {os.getloadavg()[0]:.1f})")


def section_load(args) -> None:
    """A report's loading of a sweep (``load_runs``): every run from its folder (its tables hashed against
    summary.json, parsed and checked) against the sweep's table (:mod:`puma_bench.report.runs_table`, in a
    temporary cache folder), on ``--load-runs`` synthetic runs with archives of a study run's size (about 1,000
    points); the loaded runs are checked equal."""
    from puma_bench.report.loading import load_runs
    from puma_bench.report.synthetic import write_sweep

    with tempfile.TemporaryDirectory() as tmp:
        root = write_sweep(Path(tmp) / "sweep", n_runs=args.load_runs, archive=1000, pop_size=16, n_gen=32)
        old = time.time() - 60   # settled runs only are kept in a table (a sweep's runs, once it ran)
        for p in root.rglob("*"):
            os.utime(p, (old, old))
        before, os.environ["PUMA_BENCH_CACHE_DIR"] = os.environ.get("PUMA_BENCH_CACHE_DIR"), str(Path(tmp) / "cache")
        try:
            folders = _best_time(lambda: load_runs([root], table_min_runs=args.load_runs + 1), args.repeats)
            t0 = time.perf_counter()
            built = load_runs([root], table_min_runs=1)
            build = time.perf_counter() - t0
            table = _best_time(lambda: load_runs([root], table_min_runs=1), args.repeats)
            fresh = load_runs([root], table_min_runs=args.load_runs + 1)[0]
            again = load_runs([root], table_min_runs=1)[0]
        finally:
            if before is None:
                del os.environ["PUMA_BENCH_CACHE_DIR"]
            else:
                os.environ["PUMA_BENCH_CACHE_DIR"] = before
        assert len(fresh) == len(again) == len(built[0]) == args.load_runs
        assert all(a.archive_F.tobytes() == b.archive_F.tobytes() and a.summary == b.summary and a.config == b.config
                   and a.history.equals(b.history) for a, b in zip(fresh, again))
    print(f"== loading {args.load_runs} runs: from their folders {folders:.2f} s, from the sweep's table "
          f"{table:.2f} s: {folders / table:.1f}x (the first load, which writes the table, {build:.2f} s; best of "
          f"{args.repeats}, load average {os.getloadavg()[0]:.1f})")


SECTIONS = {"kernel": section_kernel, "compile": section_compile, "optimizer": section_optimizer,
            "tracking": section_tracking, "api": section_api, "e2e": section_e2e, "hv": section_hv,
            "load": section_load}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m puma_bench.bench", description=__doc__.split("\n")[0])
    ap.add_argument("--only", default=",".join(SECTIONS), help=f"comma-separated sections: {', '.join(SECTIONS)}")
    ap.add_argument("--scenario", default="realistic")
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 1000])
    ap.add_argument("--repeats", type=int, default=5, help="best-of-k repeats")
    ap.add_argument("--loop-subset", type=int, default=50, help="individuals timed for the per-individual loop")
    ap.add_argument("--generations", type=int, default=100, help="generations for the optimizer/tracking sections")
    ap.add_argument("--load-runs", type=int, default=300, help="synthetic runs of the load section")
    ap.add_argument("--e2e-runs", type=int, default=10, help="seeds of the end-to-end sweep (seed=0..n-1)")
    ap.add_argument(
        "--e2e-repeats",
        type=int,
        default=1,
        help="sweeps per variant, rounds in alternating order (the best ratio is kept)",
    )
    ap.add_argument("--e2e-variants", nargs="+", default=["as typed", "one by one", "basic", "joblib"],
                    help="launchers of the end-to-end sweep: 'as typed' (the app's), 'one by one' (its jobs one "
                         "after another), basic, joblib")
    ap.add_argument("--e2e-python", nargs="*", default=[],
                    help="more interpreters for the end-to-end section (e.g. another checkout's .venv/bin/python)")
    args = ap.parse_args(argv)
    for name in args.only.split(","):
        if name not in SECTIONS:
            ap.error(f"unknown section {name!r}; allowed: {', '.join(SECTIONS)}")
        SECTIONS[name](args)


if __name__ == "__main__":
    main()
