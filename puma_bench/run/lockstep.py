"""Runs batched across seeds: several runs of one problem advance in lockstep, one thread each, and every
round of their candidates is simulated in one kernel call.

Why threads. A back end (pymoo, DEAP, Optuna, a plugin) calls ``problem.evaluate(X)`` and waits for the
result; that call is the only place where a run needs the others. So each run keeps its own thread, its
own back end, seeded generators, observer, trackers and folder, exactly as it runs alone, and its
evaluate goes through :class:`Lockstep`: it hands in its X and waits; when every run that is still going
has handed in one, the last one to arrive simulates them all in one call (rows concatenated in member
order) and hands each its rows back. The kernel computes every row on its own (lanes of 8 rows, padding
repeats a row; :mod:`puma_bench.dynamics.kernel`), so a run's results are the same bits in a batch as
alone (``tests/run/test_lockstep.py``, on every back end).

What a run's ``eval_time`` means in a batch: the time its evaluate call waited, i.e. its share of the
round's simulation plus the other runs' work before the round started.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from puma_bench.model.scenario import load_scenario
from puma_bench.problem.problem import batch_problem

Evaluate = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

# One evaluation call at a time in a process, whichever Lockstep makes it: a group may hold runs of two
# problems, and numba's default threading layer (workqueue) aborts when two threads call a parallel
# kernel at once; each call already uses every kernel thread the runs were given.
_ONE_CALL_AT_A_TIME = threading.Lock()


class Lockstep:
    """One evaluation call per round for ``members`` threads; each member calls :meth:`evaluate` from its
    thread and :meth:`leave` once, when it has no more to evaluate (also when it failed)."""

    def __init__(self, evaluate: Evaluate, members: int):
        if members < 1:
            raise ValueError(f"Lockstep: members must be >= 1, got {members}")
        self._evaluate = evaluate
        self._active = members
        self._cond = threading.Condition()
        self._pending: list[tuple[int, np.ndarray]] = []
        self._done: dict[int, tuple[np.ndarray, np.ndarray] | BaseException] = {}
        self._next = 0
        self.calls = 0   # evaluation calls made (rounds)
        self.rows = 0    # rows evaluated

    def _take_round(self) -> list[tuple[int, np.ndarray]] | None:
        """Under the lock: the pending requests if every active member has one in, else None."""
        if self._pending and len(self._pending) >= self._active:
            batch, self._pending = self._pending, []
            return batch
        return None

    def _run_round(self, batch: list[tuple[int, np.ndarray]]) -> None:
        """Outside the lock: one call for the whole round, then every member's rows handed back."""
        try:
            X = np.concatenate([x for _, x in batch]) if len(batch) > 1 else batch[0][1]
            with _ONE_CALL_AT_A_TIME:
                F, D = self._evaluate(X)
            F, D = np.asarray(F), np.asarray(D)
            cuts = np.cumsum([len(x) for _, x in batch])[:-1]
            out: list = list(zip(np.split(F, cuts), np.split(D, cuts)))
        except BaseException as err:   # every member of the round gets the error, none waits forever
            out = [err] * len(batch)
        with self._cond:
            self.calls += 1
            self.rows += sum(len(x) for _, x in batch)
            for (token, _), r in zip(batch, out):
                self._done[token] = r
            self._cond.notify_all()

    def evaluate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The member's batch X, evaluated in the round it joins: (F, diverged) of its rows."""
        X = np.asarray(X, dtype=float)
        with self._cond:
            token, self._next = self._next, self._next + 1
            self._pending.append((token, X))
            batch = self._take_round()
        if batch is not None:
            self._run_round(batch)
        with self._cond:
            self._cond.wait_for(lambda: token in self._done)
            r = self._done.pop(token)
        if isinstance(r, BaseException):
            raise r
        return r

    def leave(self) -> None:
        """The calling member is done: the others no longer wait for it."""
        with self._cond:
            self._active -= 1
            batch = self._take_round()
        if batch is not None:
            self._run_round(batch)


def problem_key(cfg: Mapping[str, Any]) -> str:
    """What runs must share to be simulated together: the robot, the scenario and the evaluator."""
    return json.dumps([cfg["robot"], cfg["scenario"], cfg["evaluator"]], sort_keys=True, default=str)


@dataclass
class Member:
    """One run of a batch: ``work(evaluate)`` runs it with the batch's evaluate (e.g. ``run.execute`` with
    ``evaluate=``); afterwards ``result`` holds what it returned, or ``error`` what it raised."""

    key: str
    work: Callable[[Evaluate], Any]
    result: Any = None
    error: BaseException | None = field(default=None, repr=False)


def run_batch(members: Sequence[Member], evaluator_for: Callable[[str], Evaluate]) -> dict[str, Lockstep]:
    """Run ``members`` in lockstep, one thread each, one :class:`Lockstep` per problem key (members of
    different problems are never simulated together); ``evaluator_for(key)`` gives the batched evaluate of
    a key's problem. Returns when every member has finished (their results and errors are on them), with
    each key's :class:`Lockstep` (its ``calls`` and ``rows``)."""
    groups: dict[str, list[Member]] = {}
    for m in members:
        groups.setdefault(m.key, []).append(m)
    steps = {key: Lockstep(evaluator_for(key), len(ms)) for key, ms in groups.items()}

    def go(m: Member) -> None:
        step = steps[m.key]
        try:
            m.result = m.work(step.evaluate)
        except BaseException as err:   # noqa: BLE001 - kept on the member, re-raised or reported by its caller
            m.error = err
        finally:
            step.leave()

    threads = [threading.Thread(target=go, args=(m,), name=f"puma_bench-run-{i}", daemon=True)
               for i, m in enumerate(members)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return steps


def shared_evaluate(cfg: Mapping[str, Any]) -> Evaluate:
    """The batched evaluate of ``cfg``'s problem (robot, scenario, evaluator; ``num_threads`` kernel threads),
    which a batch of its runs shares."""
    scenario = load_scenario(cfg["scenario"], robot=cfg["robot"])
    return batch_problem(scenario, evaluator=cfg["evaluator"], num_threads=int(cfg["num_threads"])).evaluate
