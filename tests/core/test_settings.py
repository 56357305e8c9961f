"""The settings schema (puma_bench.core.settings): every config file holds exactly the keys its group's
schema names and passes it; the rules accept what they say and refuse the rest with a message that
names the key; no module carries a numeric default for a key the YAML files hold."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import pytest
import yaml

from puma_bench.core import settings as S
from puma_bench.core.paths import conf_dir, group_options, load_group
from puma_bench.core.robot_schema import ROBOT

PKG = Path(__file__).resolve().parents[2] / "puma_bench"


def test_every_group_file_passes_its_schema_and_holds_every_key():
    for group, schema in (("scenario", S.SCENARIO), ("operators", S.OPERATORS)):
        for name in group_options(group):
            cfg = load_group(group, name)
            out = S.check(cfg, schema, group)
            assert set(out) == set(cfg) == set(schema), (group, name)
    for name in group_options("tracking"):
        cfg = load_group("tracking", name)
        assert S.TRACKING(cfg, "tracking") == cfg   # the files hold checked values: nothing converted
    root = yaml.safe_load((conf_dir() / "config.yaml").read_text())
    assert set(root) - {"defaults", "hydra"} == set(S.RUN)
    S.check({k: root[k] for k in S.RUN}, S.RUN, "")
    study = yaml.safe_load((conf_dir() / "experiment" / "study.yaml").read_text())["study"]
    assert S.check(study, S.STUDY, "study") == study
    validity = yaml.safe_load((conf_dir() / "validity.yaml").read_text())
    assert S.check(validity, S.VALIDITY, "validity") == validity
    callback = yaml.safe_load((conf_dir() / "config.yaml").read_text())["hydra"]["callbacks"]["sweep_outputs"]
    assert S.check(callback, S.REPORT, "hydra.callbacks.sweep_outputs", ignore=("_target_",)) == callback


def test_a_missing_or_unknown_key_is_named_with_what_is_allowed():
    cfg = load_group("operators", "realvalued")
    del cfg["mutation"]["precision"]
    with pytest.raises(S.ConfigError) as err:
        S.check(cfg, S.OPERATORS, "operators")
    assert str(err.value) == ("operators.mutation.precision is missing (operators.mutation.type = realvalued); "
                              "it must be a finite number in (0, inf)")
    cfg = load_group("scenario", "realistic")
    cfg["plant"]["paylod"] = 1.0
    with pytest.raises(S.ConfigError) as err:
        S.check(cfg, S.SCENARIO, "scenario")
    assert str(err.value) == "unknown key 'scenario.plant.paylod': nothing reads it; did you mean payload?"
    with pytest.raises(S.ConfigError,
                       match=r"^scenario.gains.box must be one of fixed, stability, stable, got 'loose'$"):
        S.check({**load_group("scenario", "paper"), "gains": {"box": "loose"}}, S.SCENARIO, "scenario")


@pytest.mark.parametrize("rule, good, bad", [
    (S.Int(1), [1, 2**40], [0, True, 1.0, "1", None]),
    (S.Int(0, 3), [0, 3], [-1, 4]),
    (S.Num(0, lo_open=True), [1e-300, 5, 2.5], [0, -1, math.inf, math.nan, True, "1", None]),
    (S.Num(0, 1), [0, 1, 0.5], [1.0000001, -0.0001]),
    (S.OneOf((True, False, "viscous")), [True, False, "viscous"], [1, 0, "true", None]),
    (S.Flag(), [True, False], [1, "yes", None]),
    (S.Text(name=True), ["run.rrd", "a b"], ["", "../x", "a/b", ".", " x", "a\\b"]),
    (S.Text(name=True, suffix=".rrd"), ["run.rrd", "mine.rrd"], [".rrd", "history.parquet", "summary.json", ".hydra",
                                                                 "x.rrd/", "../x.rrd"]),
    (S.Ints(3, 1), [[1, 2, 3], [4, 5, 6]], [[1, 1, 2], [0, 1, 2], [1, 2], [1, 2, 3.0], "123", [[1], [2], [3]]]),
    (S.Nums(), [[1.0, 2], [3]], [[], [0, 1], [1, math.inf], [True]]),
    (S.Num(None), [-1e300, 0, 7], [math.nan, math.inf, -math.inf, True, None]),
    (S.Num(None, 0), [-5, 0], [1e-9, math.nan, -math.inf]),
    (S.Vec(S.Num(None), 3), [[0, 1, 2], (1.0, 2.0, 3.0)], [[0, 1], [0, 1, 2, 3], "abc", None]),
    (S.Either((S.OneOf(("auto",)), S.Int(1))), ["auto", 1, 8], ["Auto", 0, 1.5]),
    (S.Names(("operators", "pop_size")), [["operators"], ["operators", "pop_size"]],
     [[], ["operators", "operators"], "operators", ["operatrs"], [""], [1]]),
    (S.Levels(("operators",)), [{}, {"operators": "sbx_pm"}], [{"operators": 8}, {"pop_size": "8"}, {"operators": ""},
                                                               ["operators"], None]),
])
def test_rules_accept_what_they_say_and_name_the_key(rule, good, bad):
    for v in good:
        rule(v, "k")
    for v in bad:
        with pytest.raises(S.ConfigError) as err:
            rule(v, "some.key")
        assert str(err.value).startswith("some.key must be ") and str(err.value).endswith(f", got {v!r}")


def test_a_list_names_its_item_at_fault_and_an_optional_key_may_be_left_out():
    with pytest.raises(S.ConfigError, match=r"^g.1 must be a finite number, got nan$"):
        S.Vec(S.Num(None), 3)([0.0, math.nan, 1.0], "g")
    with pytest.raises(S.ConfigError, match=r"^t.2 must be a finite number in \(0, inf\), got 0$"):   # inside Either
        S.Either((S.OneOf(("from_urdf",)), S.Vec(S.Num(0, lo_open=True))))([1, 2, 0], "t")
    schema = {"a": S.Int(0), "b": S.Optional(S.Int(0), "none")}
    assert S.check({"a": 1}, schema, "x") == {"a": 1}
    assert S.check({"a": 1, "b": 2}, schema, "x") == {"a": 1, "b": 2}
    with pytest.raises(S.ConfigError, match=r"^x.b must be an integer >= 0, got -1$"):
        S.check({"a": 1, "b": -1}, schema, "x")
    with pytest.raises(S.ConfigError, match=r"^x.a is missing; it must be an integer >= 0$"):
        S.check({"b": 1}, schema, "x")


def test_either_names_every_alternative():
    with pytest.raises(S.ConfigError) as err:
        S.RUN["num_threads"](0, "num_threads")
    assert str(err.value) == "num_threads must be auto or an integer >= 1, got 0"


def _schema_keys(schema) -> set[str]:
    items = schema.variants.values() if isinstance(schema, S.Tagged) else [schema]
    out: set[str] = set()
    for sc in items:
        for key, rule in sc.items():
            out.add(key)
            if isinstance(rule, (S.Section, S.Tagged)):
                out |= _schema_keys(rule.schema if isinstance(rule, S.Section) else rule)
    return out


def test_no_module_holds_a_numeric_default_of_a_configured_key():
    """``cfg.get("print_every", 1)`` would be a second source of a value conf/ holds (and could drift)."""
    keys = set().union(*(_schema_keys(s) for s in (S.RUN, S.SCENARIO, S.OPERATORS, S.TRACKING, S.REPORT,
                                                    S.VALIDITY, S.STUDY, ROBOT)))
    assert {"print_every", "max_jobs", "margin", "dt", "flush_every"} <= keys
    found = []
    for path in sorted(PKG.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and len(node.args) == 2 \
                    and node.func.attr in ("get", "pop", "setdefault"):
                key, default = node.args
                if isinstance(key, ast.Constant) and key.value in keys and isinstance(default, ast.Constant) \
                        and isinstance(default.value, (int, float)) and not isinstance(default.value, bool):
                    found.append(f"{path.relative_to(PKG)}:{node.lineno}: {ast.unparse(node)}")
    assert not found, found
