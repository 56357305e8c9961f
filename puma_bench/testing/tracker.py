"""The tracker contract: the tests every :class:`puma_bench.problem.interfaces.Tracker` passes.

Subclass :class:`TrackerContract` in a test module and override ``make_tracker``::

    from puma_bench.testing import TrackerContract

    class TestMyTracker(TrackerContract):
        def make_tracker(self):
            return MyTracker()

The tracker follows one tiny real run of the app's own run function (:func:`puma_bench.run.run.execute`:
random search on the realistic PUMA 560 problem, ``pop_size`` x ``n_gen``), made once per class in a
sandbox that is also the working directory, so that a file written anywhere but the run folder shows.
"""

from __future__ import annotations

import contextlib
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from puma_bench.core import schema
from puma_bench.core.paths import load_group
from puma_bench.problem.interfaces import Generation, GenerationStats
from puma_bench.problem.problem import batch_problem
from puma_bench.run import results
from puma_bench.run.run import execute

_ARRAYS = ("X", "F", "diverged", "new_X", "new_F", "new_diverged")


def _snapshot(gen: Generation, stats: GenerationStats) -> list[np.ndarray]:
    return [np.array(getattr(gen, a), copy=True) for a in _ARRAYS] + [stats.f_min.copy(), stats.f_median.copy(),
                                                                        stats.rank.copy()]


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


class _Spy:
    """A tracker that records the calls it gets and what its tracker did to their arguments."""

    def __init__(self, tracker):
        self.tracker = tracker
        self.calls: list[tuple[str, tuple]] = []
        self.changed: list[str] = []      # "log_generation 2": the arguments were modified

    def start(self, meta) -> None:
        self.calls.append(("start", (meta,)))
        self.tracker.start(meta)

    def log_generation(self, gen, stats) -> None:
        self.calls.append(("log_generation", (gen, stats)))
        before = _snapshot(gen, stats)
        self.tracker.log_generation(gen, stats)
        if not all(np.array_equal(a, b) for a, b in zip(before, _snapshot(gen, stats))):
            self.changed.append(f"log_generation {gen.index}")

    def finish(self, result, best_gains, sim, scenario) -> None:
        self.calls.append(("finish", (result, best_gains, sim, scenario)))
        before = [np.array(result.X, copy=True), np.array(result.F, copy=True), np.array(best_gains, copy=True)]
        self.tracker.finish(result, best_gains, sim, scenario)
        if not all(np.array_equal(a, b) for a, b in zip(before, (result.X, result.F, best_gains))):
            self.changed.append("finish")

    def close(self) -> None:
        self.calls.append(("close", ()))
        self.tracker.close()

    def __getattr__(self, name):   # ``path``: the file a tracker wrote, recorded in summary.json
        return getattr(self.tracker, name)


@dataclass
class Recorded:
    """The tiny run with the tracker: its sandbox, run folder, summary and the calls made."""

    sandbox: Path
    run_dir: Path
    summary: dict
    spy: _Spy
    files_after_close: dict[str, bytes] = field(default_factory=dict)


class TrackerContract:
    """The tracker contract as pytest tests; see the module docstring."""

    pop_size: int = 4
    n_gen: int = 2
    seed: int = 0
    scenario: str = "realistic"
    robot: str = "puma560"

    def make_tracker(self):
        """A new, unstarted instance of the tracker under test."""
        raise NotImplementedError("override make_tracker() to return the tracker under test")

    def run_config(self) -> dict[str, Any]:
        """The tiny run's resolved config, as the app hands it to :func:`execute` (no Hydra needed)."""
        n = batch_problem(self.scenario, robot=self.robot, evaluator="pinocchio").n_obj
        return {
            "robot": load_group("robot", self.robot),
            # a fixed reference point: the scenario's ``auto`` one costs a thousand simulations
            "scenario": {**load_group("scenario", self.scenario), "hv_reference": [100.0] * n},
            "algorithm": load_group("algorithm", "random"), "operators": load_group("operators", "sbx_pm"),
            "backend": load_group("backend", "random"), "evaluator": "pinocchio", "num_threads": 1,
            "pop_size": self.pop_size, "n_gen": self.n_gen, "seed": self.seed, "experiment_name": "contract",
            "archive_mc_samples": 256, "print_every": 0,
        }

    def run(self, sandbox: Path, trackers: list) -> tuple[Path, dict]:
        """The tiny run in ``sandbox`` (also the working directory): its run folder and summary.json."""
        run_dir = sandbox / "runs" / "0_seed=0"
        (sandbox / "cwd").mkdir(parents=True, exist_ok=True)
        with contextlib.chdir(sandbox / "cwd"):
            execute(self.run_config(), run_dir, trackers=trackers, say=None)
        return run_dir, results.read_summary(run_dir)

    @pytest.fixture(scope="class")
    @classmethod
    def recorded(cls, tmp_path_factory) -> Recorded:
        self, sandbox = cls(), tmp_path_factory.mktemp("tracker_contract")
        spy = _Spy(self.make_tracker())
        run_dir, summary = self.run(sandbox, [spy])
        return Recorded(sandbox, run_dir, summary, spy, _files(run_dir))

    # -- the calls ---------------------------------------------------------------------------------
    def test_called_in_order_on_a_real_run(self, recorded):
        names = [name for name, _ in recorded.spy.calls]
        assert names == ["start"] + ["log_generation"] * (self.n_gen + 1) + ["finish", "close"]
        (meta,) = recorded.spy.calls[0][1]
        assert Path(meta.run_dir) == recorded.run_dir and meta.n_gen == self.n_gen
        gens = [args for name, args in recorded.spy.calls if name == "log_generation"]
        assert [g.index for g, _ in gens] == [s.generation for _, s in gens] == list(range(self.n_gen + 1))
        assert recorded.summary["status"] == "complete"

    def test_leaves_what_it_is_given_unchanged(self, recorded):
        assert recorded.spy.changed == [], f"the tracker modified its arguments in {recorded.spy.changed}"

    # -- close -------------------------------------------------------------------------------------
    def test_close_is_idempotent(self, recorded):
        recorded.spy.tracker.close()
        recorded.spy.tracker.close()
        assert _files(recorded.run_dir) == recorded.files_after_close, "a second close() changed the run folder"

    def test_close_before_start_does_nothing(self, tmp_path):
        with contextlib.chdir(tmp_path):
            tracker = self.make_tracker()
            tracker.close()
            tracker.close()
        assert not any(tmp_path.iterdir())

    def test_close_without_finish_after_a_failed_run(self, recorded, tmp_path):
        """A run that stopped after generation 1: close() still ends cleanly, once or twice, and
        leaves no temporary file."""
        (meta,) = recorded.spy.calls[0][1]
        run_dir = tmp_path / "failed"
        tracker = self.make_tracker()
        with contextlib.chdir(tmp_path):
            tracker.start(dataclasses.replace(meta, run_dir=run_dir))
            for _, (gen, stats) in recorded.spy.calls[1:3]:
                tracker.log_generation(gen, stats)
            tracker.close()
            tracker.close()
        assert sorted(p.name for p in tmp_path.iterdir()) in ([], ["failed"])
        assert not list(tmp_path.rglob(f"*{results.TMP_SUFFIX}"))

    # -- files -------------------------------------------------------------------------------------
    def test_writes_nothing_outside_the_run_folder(self, recorded):
        """Neither the working directory nor beside the run folder; no temporary file left. (The
        user's own configuration, e.g. rerun's analytics opt-out, is not watched.)"""
        assert not any((recorded.sandbox / "cwd").iterdir()), "wrote into the working directory"
        assert [p.name for p in (recorded.sandbox / "runs").iterdir()] == [recorded.run_dir.name]
        assert not list(recorded.run_dir.rglob(f"*{results.TMP_SUFFIX}")), "left a temporary file"
        path = getattr(recorded.spy.tracker, "path", None)
        if path is not None:   # its recording: in the run folder, recorded in summary.json
            assert Path(path).parent == recorded.run_dir and Path(path).is_file()
            assert Path(path).name in recorded.summary["files"], "its file is not in summary.json's files"

    def test_the_run_is_the_same_without_it(self, recorded, tmp_path):
        run_dir, _ = self.run(tmp_path, [])
        n = recorded.summary["n_obj"]
        for table in schema.TABLES:
            a, b = results.read_table(recorded.run_dir, table, n), results.read_table(run_dir, table, n)
            times = [c for c in ("wall_time", "eval_time") if c in a]
            assert a.drop(columns=times).equals(b.drop(columns=times)), f"{table} differs with the tracker"

