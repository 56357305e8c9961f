"""The back-end contract (puma_bench.testing.BackendContract) for each of our back ends: every
algorithm x operators it runs gives a valid result and reports, same seed -> same bits (the
reports' populations, hence their HVs, included), another seed -> another result, refusals before
any evaluation. What a back end does beyond the contract: the other files here."""

import pytest

from puma_bench.core.paths import load_group
from puma_bench.optimise.backends import available_backends
from puma_bench.testing import BackendContract

OPERATORS = ("realvalued", "realvalued_line", "sbx_pm")
NO_SUCH = BackendContract.refusals


class TestPymoo(BackendContract):
    backend_name = "pymoo"
    combinations = [(a, o) for a in ("nsga2", "nsga3", "moead", "smsemoa", "agemoea") for o in OPERATORS]
    reproduced = [("nsga2", "sbx_pm"), ("nsga2", "realvalued")]
    min_pop_size = 2
    refusals = {**NO_SUCH, "algorithm=nsga3 needs pop_size >= n_obj = 6": {"algorithm": "nsga3", "pop_size": 4},
                "backend=pymoo": {"algorithm": "random"}}


class TestDeap(BackendContract):
    backend_name = "deap"
    combinations = [("nsga2", o) for o in OPERATORS]
    reproduced = [("nsga2", "sbx_pm"), ("nsga2", "realvalued")]
    min_pop_size = 4
    refusals = {"algorithm='moead' is not available in backend=deap; allowed: nsga2": {"algorithm": "moead"},
                "pop_size a multiple of 4": {"pop_size": 10},
                "backend.nondominated_sort": {"options": {"nondominated_sort": "fast"}}}


class TestOptuna(BackendContract):
    backend_name = "optuna"
    combinations = [("nsga2", "sbx_pm"), ("nsga2", "realvalued"), ("nsga3", "sbx_pm"), ("nsga3", "realvalued"),
                    ("tpe", "sbx_pm")]
    reproduced = [("nsga2", "realvalued"), ("nsga3", "sbx_pm"), ("tpe", "sbx_pm")]
    min_pop_size = 2
    refusals = {
        "algorithm='moead' is not available in backend=optuna; allowed: nsga2, nsga3, tpe": {"algorithm": "moead"},
        "no equivalent of operators.crossover.type='line'": {"operators": "realvalued_line"},
        "operators.repair must be clip, got 'reflect'": {"operators": {**load_group("operators", "realvalued"),
                                                                        "repair": "reflect"}},
        "algorithm.ref_dirs.method must be das-dennis, got 'energy'": {
            "algorithm": {"name": "nsga3", "ref_dirs": {"method": "energy"}}},
    }

    @pytest.fixture(scope="class", autouse=True)
    @classmethod
    def _needs_optuna(cls):
        pytest.importorskip("optuna")


class TestRandom(BackendContract):
    backend_name = "random"
    combinations = [("random", "sbx_pm")]
    refusals = {"algorithm='nsga2' is not available in backend=random; allowed: random": {"algorithm": "nsga2"}}


def test_every_back_end_of_ours_runs_the_contract():
    ours = {"pymoo", "deap", "optuna", "random"}
    assert ours <= set(available_backends())
    assert {c.backend_name for c in (TestPymoo, TestDeap, TestOptuna, TestRandom)} == ours
