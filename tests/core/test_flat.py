"""core.flat.flatten: the one walk from a nested config to dotted keys (run table, report, MLflow params)."""

from puma_bench.core.flat import flatten


def test_leaves_in_order_lists_whole_empty_mappings_kept():
    cfg = {"seed": 3, "operators": {"name": "sbx", "mutation": {"range": 0.05, "prob_var": None}},
           "scatter": [1, 2, 3], "backend": {}, "robot": {"joints": {"kp": [1.0]}}}
    assert flatten(cfg) == {"seed": 3, "operators.name": "sbx", "operators.mutation.range": 0.05,
                            "operators.mutation.prob_var": None, "scatter": [1, 2, 3], "backend": None,
                            "robot.joints.kp": [1.0]}
    assert list(flatten(cfg)) == ["seed", "operators.name", "operators.mutation.range",
                                  "operators.mutation.prob_var", "scatter", "backend", "robot.joints.kp"]
    assert flatten({}) == {} and flatten(7, "x") == {"x": 7} and flatten({1: {"a": 2}}) == {"1.a": 2}
