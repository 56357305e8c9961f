"""Runs in lockstep (puma_bench.run.lockstep) with the real kernel: every round is one evaluation call holding
every live member's rows in member order, each member gets exactly its own rows back (the same bits as
evaluating them alone), a member that fails or finishes early never blocks the others, and an error in the
call reaches every member of the round."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from puma_bench.problem.problem import batch_problem
from puma_bench.run.lockstep import Lockstep, Member, run_batch


@pytest.fixture(scope="module")
def problem():
    return batch_problem("realistic")


def _batches(seed: int, sizes: list[int], n_var: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.random((k, n_var)) for k in sizes]


def test_rounds_hold_every_member_and_give_each_its_own_rows(problem):
    calls: list[np.ndarray] = []

    def evaluate(X):
        calls.append(X.copy())
        return problem.evaluate(X)

    plans = {0: [8, 8, 8], 1: [5, 3], 2: [1, 16, 2, 7]}              # unequal sizes and lengths
    batches = {m: _batches(m, sizes, problem.n_var) for m, sizes in plans.items()}
    got: dict[int, list] = {m: [] for m in plans}

    def work(m):
        def run(ev):
            for X in batches[m]:
                got[m].append(ev(X))
            return len(batches[m])
        return run

    members = [Member(key="p", work=work(m)) for m in plans]
    steps = run_batch(members, lambda key: evaluate)
    assert [m.error for m in members] == [None] * 3 and [m.result for m in members] == [3, 2, 4]
    assert steps["p"].calls == len(calls) == 4                     # one call per round, rounds = the longest run
    assert [len(X) for X in calls] == [8 + 5 + 1, 8 + 3 + 16, 8 + 2, 7]   # every live member, in member order
    for m, outs in got.items():
        for X, (F, D) in zip(batches[m], outs):
            F1, D1 = problem.evaluate(X)                           # alone
            assert F.tobytes() == F1.tobytes() and np.array_equal(D, D1)


def test_a_failing_member_does_not_block_the_others(problem):
    def good(seed):
        def run(ev):
            return [ev(X)[0] for X in _batches(seed, [8, 8, 8], problem.n_var)]
        return run

    def bad(ev):
        ev(_batches(9, [8], problem.n_var)[0])
        raise RuntimeError("this run failed after one round")

    members = [Member("p", good(0)), Member("p", bad), Member("p", good(1))]
    done = threading.Event()
    t = threading.Thread(target=lambda: (run_batch(members, lambda key: problem.evaluate), done.set()))
    t.start()
    t.join(timeout=120)
    assert done.is_set(), "the batch hung after a member failed"
    assert isinstance(members[1].error, RuntimeError) and members[0].error is None and members[2].error is None
    for m, seed in ((members[0], 0), (members[2], 1)):
        alone = [problem.evaluate(X)[0] for X in _batches(seed, [8, 8, 8], problem.n_var)]
        assert all(a.tobytes() == b.tobytes() for a, b in zip(m.result, alone))


def test_an_error_in_the_call_reaches_every_member_of_the_round():
    def evaluate(X):
        raise ValueError("the evaluation failed")

    members = [Member("p", lambda ev: ev(np.zeros((2, 12)))) for _ in range(3)]
    run_batch(members, lambda key: evaluate)
    assert all(isinstance(m.error, ValueError) and str(m.error) == "the evaluation failed" for m in members)


def test_members_of_different_problems_are_never_simulated_together():
    seen: dict[str, list[int]] = {"a": [], "b": []}

    def for_key(key):
        def evaluate(X):
            seen[key].append(len(X))
            return np.zeros((len(X), 6)), np.zeros(len(X), bool)
        return evaluate

    members = [Member(k, lambda ev, n=n: ev(np.zeros((n, 12)))) for k, n in (("a", 1), ("b", 2), ("a", 3))]
    run_batch(members, for_key)
    assert seen == {"a": [4], "b": [2]}


def test_lockstep_needs_a_member():
    with pytest.raises(ValueError, match="members must be >= 1, got 0"):
        Lockstep(lambda X: X, 0)
