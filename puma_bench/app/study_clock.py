"""The study's own clock: how much of its wall time went to simulating.

At the end of ``python -m puma_bench experiment=study`` (:class:`puma_bench.app.study.StudyOutputs`) one
line states the wall time from the multirun's start to the report's end, the evaluations simulated in that
time, and the kernel's speed on every core of this process measured right after, per problem (robot,
scenario, evaluator). The kernel's time for those evaluations over the wall is the share of the wall spent
simulating: what the rest (Hydra's job machinery, optimisers, files, the report) costs is the remainder.

An evaluation is one gain vector simulated on every plant variant of the scenario (``problem.evaluate``).
The evaluations counted are those of the runs completed in this invocation (a verified summary.json written
after the start): a resumed study counts only the runs it ran.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from puma_bench.core.cores import available_cores
from puma_bench.model.scenario import load_scenario
from puma_bench.problem.problem import batch_problem, variable_box
from puma_bench.run.results import SUMMARY, find_runs, read_summary

#: gain vectors per timed kernel call: a lockstep round of the study holds 16 runs x 8-64 individuals
BATCH = 256


@dataclass(frozen=True)
class Problem:
    robot: str
    scenario: str
    evaluator: str


def simulated(sweep: Path, since: float) -> tuple[int, dict[Problem, int]]:
    """(runs, {problem: evaluations}) of the runs under ``sweep`` completed after ``since`` (time.time(), s):
    those whose verified summary.json was written after it."""
    counts: dict[Problem, int] = {}
    runs = 0
    for d in find_runs([sweep]):
        f = d / SUMMARY
        try:
            if f.stat().st_mtime < since:
                continue
        except OSError:
            continue
        s = read_summary(d)
        if s is None:
            continue
        p = Problem(str(s["robot"]), str(s["scenario"]), str(s.get("evaluator", "numba")))
        counts[p] = counts.get(p, 0) + int(s["n_evals"])
        runs += 1
    return runs, counts


def kernel_speed(p: Problem, threads: int, *, batch: int = BATCH, min_time: float = 1.0) -> float:
    """Evaluations per second of the batched objective on ``threads`` kernel threads: gain vectors uniform
    in the optimisers' variables (as a first generation draws them), the best of repeated calls over at
    least ``min_time`` s (this shared machine's speed drifts: the best is the kernel's own speed)."""
    sc = load_scenario(p.scenario, robot=p.robot)
    evaluate = batch_problem(sc, evaluator=p.evaluator, num_threads=threads).evaluate
    lo, hi = variable_box(sc)
    U = np.random.default_rng(0).uniform(lo, hi, (batch, lo.size))
    evaluate(U)                         # compiled or loaded once (per batch path), not timed
    best, spent = np.inf, 0.0
    while spent < min_time:
        t0 = time.perf_counter()
        evaluate(U)
        dt = time.perf_counter() - t0
        best, spent = min(best, dt), spent + dt
    return batch / best


def _duration(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    return f"{m} min {s:02d} s" if m else f"{seconds:.1f} s"


def clock_line(wall: float, runs: int, counts: dict[Problem, int], threads: int | None = None) -> str:
    """One line: wall, runs, evaluations, the kernel's speed per problem beside it and the share of the
    wall its time for those evaluations is."""
    threads = threads or available_cores()
    total = sum(counts.values())
    if not total:
        return f"study: {_duration(wall)} wall; no run was simulated in it (every run was complete already)"
    speeds = {p: kernel_speed(p, threads) for p in sorted(counts, key=lambda p: (p.robot, p.scenario))}
    need = sum(n / speeds[p] for p, n in counts.items())
    per = ", ".join(f"{p.robot} {p.scenario} {speeds[p]:,.0f}/s" for p in speeds)
    return (f"study: {runs:,} runs and {total:,} simulated evaluations in {_duration(wall)} wall; the kernel "
            f"alone beside it on {threads} thread{'s' if threads > 1 else ''} (evaluations/s: {per}) needs "
            f"{_duration(need)} for them: simulation is {need / wall:.0%} of the wall")
