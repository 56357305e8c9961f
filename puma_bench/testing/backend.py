"""The back-end contract (docs/backend.md): the tests every back end passes, ours and a plugin's.

Subclass :class:`BackendContract` in a test module, name the back end (``backend_name``, an
installed entry point, or override ``make_backend``) and what it runs; pytest collects the
inherited tests::

    from puma_bench.testing import BackendContract

    class TestMine(BackendContract):
        backend_name = "mine"
        combinations = [("nsga2", "sbx_pm")]
        min_pop_size = 2

Every run is a small real one: the realistic PUMA 560 problem (:func:`batch_problem`), whose
variables are each joint's unit square (``problem.decode`` maps them to gains), ``pop_size``
individuals and ``n_gen`` generations. The runs are made once per class and shared by its tests.
"""

from __future__ import annotations

import dataclasses
import random
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from puma_bench.core.paths import load_group
from puma_bench.optimise.backends import get_backend
from puma_bench.problem.interfaces import BatchProblem, Generation, RunResult, RunSpec
from puma_bench.problem.problem import batch_problem
from puma_bench.run.lockstep import Member, run_batch


@dataclass
class Outcome:
    """One run as the contract saw it: the result, the reports, every batch evaluated."""

    result: RunResult
    reports: list[Generation] = field(default_factory=list)
    evaluated_at_report: list[int] = field(default_factory=list)   # rows evaluated when each report came
    batches: list[np.ndarray] = field(default_factory=list)        # every evaluate() call's X, in order
    global_state_kept: bool = True                                 # random's and numpy's global state

    @property
    def evaluated(self) -> np.ndarray:
        return np.vstack(self.batches) if self.batches else np.empty((0, 0))


class _Watch:
    """The problem's evaluate and the observer, recording what the back end does with them."""

    def __init__(self, problem: BatchProblem):
        self.problem = problem
        self.batches: list[np.ndarray] = []
        self.reports: list[Generation] = []
        self.evaluated_at_report: list[int] = []
        self.watched = dataclasses.replace(problem, evaluate=self.evaluate)

    def evaluate(self, X):
        self.batches.append(np.array(X, dtype=float, copy=True))
        return self.problem.evaluate(X)

    def on_generation(self, gen: Generation) -> None:
        self.reports.append(gen)
        self.evaluated_at_report.append(sum(len(b) for b in self.batches))


def _sorted_rows(X: np.ndarray) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    return X[np.lexsort(X.T[::-1])] if len(X) else X


def _same_bits(a: Outcome, b: Outcome) -> None:
    for name in ("X", "F", "diverged", "nondominated"):
        np.testing.assert_array_equal(getattr(a.result, name), getattr(b.result, name), err_msg=f"result.{name}")
    assert a.result.n_evals == b.result.n_evals
    assert [g.index for g in a.reports] == [g.index for g in b.reports]
    for ga, gb in zip(a.reports, b.reports):
        assert ga.n_evals == gb.n_evals
        for name in ("X", "F", "diverged", "new_X", "new_F", "new_diverged"):
            np.testing.assert_array_equal(getattr(ga, name), getattr(gb, name),
                                          err_msg=f"report {ga.index}: {name}")


class BackendContract:
    """The back-end contract as pytest tests; see the module docstring. Class attributes to set:"""

    #: the back end's entry-point name (``backend=<name>``); or override :meth:`make_backend`
    backend_name: str = ""
    #: (algorithm, operators) pairs it runs, names of conf/algorithm/ and conf/operators/ (or override
    #: :meth:`make_spec`); each is run once and its result and reports checked
    combinations: Sequence[tuple[str, str]] = (("nsga2", "sbx_pm"),)
    #: the pairs also run again (same seed: same bits; no observer: same result) and with another
    #: seed; None: the first of ``combinations``
    reproduced: Sequence[tuple[str, str]] | None = None
    #: its ``backend.*`` settings (``RunSpec.options``); None: conf/backend/<backend_name>.yaml if
    #: puma_bench ships one, else none
    options: Mapping[str, Any] | None = None
    #: the smallest pop_size check() accepts; one fewer must be refused, naming ``pop_size``
    min_pop_size: int = 1
    #: other specs check() must refuse: {what its message names (the key, or any part of the message):
    #: overrides of the spec (for algorithm or operators a config name, or a mapping merged into the
    #: spec's; for options a mapping merged into them)}
    refusals: Mapping[str, Mapping[str, Any]] = {"algorithm": {"algorithm": {"name": "no-such-algorithm"}}}
    pop_size: int = 8
    n_gen: int = 2
    seed: int = 3
    scenario: str = "realistic"
    evaluator: str = "numba"   # the app's evaluator (the compiled kernel: cached on disk after its first run)

    # -- what an author may override --------------------------------------------------------------
    def make_backend(self):
        """A new instance of the back end under test."""
        if not self.backend_name:
            raise NotImplementedError("set backend_name (the entry point's name) or override make_backend()")
        return get_backend(self.backend_name)

    def make_problem(self) -> BatchProblem:
        return batch_problem(self.scenario, evaluator=self.evaluator)

    def make_spec(self, combination: tuple[str, str] | None = None, **overrides) -> RunSpec:
        algorithm, operators = combination or self.combinations[0]
        options = self.options
        if options is None:
            try:
                options = load_group("backend", self.backend_name)
            except ValueError:   # a plugin's own config is not in puma_bench's conf/
                options = {}
        spec = RunSpec(algorithm=load_group("algorithm", algorithm), operators=load_group("operators", operators),
                       pop_size=self.pop_size, n_gen=self.n_gen, seed=self.seed, options=dict(options))
        for key, value in overrides.items():
            if key in ("algorithm", "operators") and isinstance(value, str):
                value = load_group(key, value)
            elif isinstance(value, Mapping):
                value = {**getattr(spec, key), **value}
            spec = dataclasses.replace(spec, **{key: value})
        return spec

    # -- the runs ----------------------------------------------------------------------------------
    def run_once(self, problem: BatchProblem, spec: RunSpec, observe: bool = True) -> Outcome:
        watch = _Watch(problem)
        state = (random.getstate(), np.random.get_state())
        result = self.make_backend().run(watch.watched, spec, watch if observe else None)
        after = (random.getstate(), np.random.get_state())
        kept = state[0] == after[0] and all(np.array_equal(a, b) for a, b in zip(state[1], after[1]))
        return Outcome(result, watch.reports, watch.evaluated_at_report, watch.batches, kept)

    def pytest_generate_tests(self, metafunc):
        pairs = {"combination": self.combinations, "reproduced": self.reproduced or self.combinations[:1]}
        for name, values in pairs.items():
            if name in metafunc.fixturenames:
                metafunc.parametrize(name, [tuple(c) for c in values], ids=[f"{a}-{o}" for a, o in values])

    @pytest.fixture(scope="class")
    @classmethod
    def problem(cls) -> BatchProblem:
        return cls().make_problem()

    @pytest.fixture
    def backend(self):
        return self.make_backend()

    @pytest.fixture(scope="class")
    @classmethod
    def runs(cls, problem):
        """(combination, seed) -> its Outcome, each run once per class."""
        self, cache = cls(), {}

        def get(combination=None, seed=None) -> Outcome:
            combination = tuple(combination or self.combinations[0])
            key = (combination, self.seed if seed is None else seed)
            if key not in cache:
                cache[key] = self.run_once(problem, self.make_spec(combination, seed=key[1]))
            return cache[key]

        return get

    # -- the result -------------------------------------------------------------------------------
    def test_variables_inside_the_box(self, runs, problem, combination):
        out = runs(combination)
        X = np.asarray(out.result.X, dtype=float)
        assert X.ndim == 2 and X.shape[1] == problem.n_var and len(X) >= 1
        assert np.all(X >= problem.xl) and np.all(X <= problem.xu), "result.X outside [xl, xu]"
        assert np.isfinite(X).all()
        problem.decode(X)    # the problem's own check of its variables

    def test_objectives_belong_to_the_variables(self, runs, problem, combination):
        res = runs(combination).result
        F, D = problem.evaluate(res.X)
        np.testing.assert_array_equal(res.F, F, err_msg="result.F is not problem.evaluate(result.X)[0]")
        np.testing.assert_array_equal(np.asarray(res.diverged, bool), D)

    def test_nondominated_mask(self, runs, combination):
        res = runs(combination).result
        mask = np.asarray(res.nondominated)
        assert mask.dtype == bool and mask.shape == (len(res.F),) and mask.any()
        F = np.asarray(res.F)
        # the definition, brute force: row i is dominated if some row is <= everywhere and < somewhere
        dominated = ((F[None, :, :] <= F[:, None, :]).all(2) & (F[None, :, :] < F[:, None, :]).any(2)).any(1)
        np.testing.assert_array_equal(mask, ~dominated, err_msg="result.nondominated is not the non-dominated rows")

    # -- the reports ------------------------------------------------------------------------------
    def test_one_report_for_the_initial_population_and_one_per_generation(self, runs, problem, combination):
        out = runs(combination)
        assert [g.index for g in out.reports] == list(range(self.n_gen + 1))
        for g in out.reports:
            n = len(g.X)
            assert n >= 1 and g.X.shape == (n, problem.n_var) and g.F.shape == (n, problem.n_obj)
            assert g.diverged.shape == (n,) and np.isfinite(g.F).all()
            assert np.all(g.X >= problem.xl) and np.all(g.X <= problem.xu), f"report {g.index}: X outside the box"
            assert g.new_X.shape[1:] == (problem.n_var,) and len(g.new_F) == len(g.new_X) == len(g.new_diverged)
            assert 0 <= g.eval_time <= g.wall_time

    def test_evaluations_counted(self, runs, combination):
        out = runs(combination)
        counts = [g.n_evals for g in out.reports]
        assert counts == out.evaluated_at_report, "Generation.n_evals is not the evaluations made so far"
        assert out.result.n_evals == len(out.evaluated) == counts[-1]
        assert counts[0] >= 1 and all(b > a for a, b in zip(counts, counts[1:]))
        # new_X: every solution evaluated since the previous report, each once (the app's archive)
        assert [len(g.new_X) for g in out.reports] == list(np.diff([0] + counts))
        new = np.vstack([g.new_X for g in out.reports])
        np.testing.assert_array_equal(_sorted_rows(new), _sorted_rows(out.evaluated))

    # -- determinism ------------------------------------------------------------------------------
    def test_same_seed_same_bits(self, runs, problem, reproduced):
        again = self.run_once(problem, self.make_spec(reproduced))   # a new back-end instance
        _same_bits(runs(reproduced), again)

    def test_runs_without_an_observer(self, runs, problem, reproduced):
        alone = self.run_once(problem, self.make_spec(reproduced), observe=False)
        _same_bits(dataclasses.replace(runs(reproduced), reports=[]), alone)

    def test_same_bits_in_a_lockstep_batch(self, runs, problem, reproduced):
        """Three seeds run together, one thread each, every round of their candidates evaluated in one call
        (:mod:`puma_bench.run.lockstep`, as the app's launcher batches a sweep): each the same bits as alone."""
        seeds = (self.seed, self.seed + 1, self.seed + 2)
        members = [Member(key="one problem", work=lambda evaluate, s=s: self.run_once(
            dataclasses.replace(problem, evaluate=evaluate), self.make_spec(reproduced, seed=s))) for s in seeds]
        steps = run_batch(members, lambda key: problem.evaluate)
        for s, m in zip(seeds, members):
            assert m.error is None, f"seed {s}: {m.error!r}"
            _same_bits(runs(reproduced, seed=s), m.result)
        step = steps["one problem"]
        alone = [len(runs(reproduced, seed=s).batches) for s in seeds]
        assert step.rows == sum(len(m.result.evaluated) for m in members)
        assert max(alone) <= step.calls < sum(alone), "the runs' evaluations were not batched"

    def test_different_seed_different_result(self, runs, reproduced):
        a, b = runs(reproduced), runs(reproduced, seed=self.seed + 1)
        assert not np.array_equal(a.evaluated, b.evaluated), "seed changes nothing"
        assert not np.array_equal(a.result.X, b.result.X)

    def test_global_random_state_left_alone(self, runs, combination):
        assert runs(combination).global_state_kept, "the run changed random's or numpy.random's global state"

    # -- refusals ---------------------------------------------------------------------------------
    def _refused(self) -> dict[str, dict[str, Any]]:
        return {"pop_size": {"pop_size": self.min_pop_size - 1}, **{k: dict(v) for k, v in self.refusals.items()}}

    def test_check_refuses_bad_specs_naming_the_key(self, problem):
        for key, overrides in self._refused().items():
            spec = self.make_spec(**overrides)
            with pytest.raises(ValueError, match=re.escape(key)):
                self.make_backend().check(problem, spec)
            watch = _Watch(problem)
            with pytest.raises(ValueError, match=re.escape(key)):
                self.make_backend().run(watch.watched, spec, watch)
            assert watch.batches == [], f"{key}: refused only after evaluating"

    def test_check_accepts_what_it_runs(self, problem):
        for combination in self.combinations:
            self.make_backend().check(problem, self.make_spec(combination))
        self.make_backend().check(problem, self.make_spec(pop_size=self.min_pop_size))   # the first combination
