"""The settings schema: every config value the app reads, its type and its allowed range, in one place.

A schema is a mapping {key: rule}; :func:`check` walks a config mapping against it and raises one
:class:`ConfigError` whose message names the full key and what is allowed (the command line prints
it as one line). The values themselves live only in ``conf/`` (the YAML files are their single
source, with their sources beside them); a schema holds no default. What a rule cannot say, because
it needs the robot model or another key (a penalty that must dominate the worst IAE, a gain box
whose lower bound is below its upper, operators that cannot be combined), stays with the module that
knows it and raises the same error type.

One schema per config group, named after it: :data:`RUN` (``conf/config.yaml``'s own keys),
:data:`SCENARIO`, :data:`OPERATORS`, :data:`TRACKING` (per tracker), :data:`REPORT` (the sweep report's
question), :data:`VALIDITY` (conf/validity.yaml), :data:`STUDY`; the robot files' (conf/robot/) is
:data:`puma_bench.core.robot_schema.ROBOT`, with the physical rules across its keys (kept apart for the
module size budget).
``tests/core/test_settings.py`` checks that every file of those groups holds exactly the keys its schema
names. Back ends check their own options (``Backend.check``): a plugin brings its own settings.
"""

from __future__ import annotations

import difflib
import math
import numbers
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import PurePath
from typing import Any


class ConfigError(ValueError):
    """A config value out of range; the message names the key and what is allowed."""


SEED_MAX = 2**32 - 1   # the back ends' generators take 32-bit seeds; a larger one cannot be recorded as given
EVALUATORS = ("numba", "pinocchio")   # the compiled kernel, the Pinocchio reference path


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _is_num(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


# --------------------------------------------------------------------------- rules
# Every rule is the same three small methods (text, ok, convert) on purpose, so that each reads as its
# own definition of what is allowed; `duplicates` pairs some of them by shape alone.


class Rule:
    """A rule: :meth:`text` says what is allowed, :meth:`ok` whether a value is, :meth:`convert` the
    value as the code uses it (an int, a float, a list). ``rule(value, key)`` returns the converted
    value or raises ``ConfigError("<key> must be <text>, got <value>")``."""

    def text(self) -> str:
        raise NotImplementedError

    def ok(self, v) -> bool:
        raise NotImplementedError

    def convert(self, v):
        return v

    def __call__(self, v, key: str):
        if not self.ok(v):
            raise ConfigError(f"{key} must be {self.text()}, got {v!r}")
        return self.convert(v)


@dataclass(frozen=True)
class Int(Rule):
    """An integer in [lo, hi] (hi None: no upper end)."""
    lo: int
    hi: int | None = None

    def text(self) -> str:
        return f"an integer in [{self.lo}, {self.hi}]" if self.hi is not None else f"an integer >= {self.lo}"

    def ok(self, v) -> bool:
        return _is_int(v) and v >= self.lo and (self.hi is None or v <= self.hi)

    def convert(self, v) -> int:
        return int(v)


@dataclass(frozen=True)
class Num(Rule):
    """A finite number in an interval: [lo, hi], ``lo_open`` makes it (lo, ...; None: no end)."""
    lo: float | None
    hi: float | None = None
    lo_open: bool = False

    def text(self) -> str:
        if self.lo is None and self.hi is None:
            return "a finite number"
        lo = "(-inf" if self.lo is None else f"{'(' if self.lo_open else '['}{self.lo:g}"
        return f"a finite number in {lo}, {'inf)' if self.hi is None else f'{self.hi:g}]'}"

    def ok(self, v) -> bool:
        return _is_num(v) and math.isfinite(v) \
            and (self.lo is None or (v > self.lo if self.lo_open else v >= self.lo)) \
            and (self.hi is None or v <= self.hi)

    def convert(self, v) -> float:
        return float(v)


@dataclass(frozen=True)
class OneOf(Rule):
    """One of a few literal values (modes); ``True`` is not ``1``."""
    options: tuple

    def text(self) -> str:
        names = [str(o).lower() if isinstance(o, bool) else str(o) for o in self.options]
        return names[0] if len(names) == 1 else "one of " + ", ".join(names)

    def ok(self, v) -> bool:
        return any(type(v) is type(o) and v == o for o in self.options)


@dataclass(frozen=True)
class Flag(Rule):
    """true or false."""

    def text(self) -> str:
        return "true or false"

    def ok(self, v) -> bool:
        return isinstance(v, bool)


@dataclass(frozen=True)
class Text(Rule):
    """A non-empty string; ``name=True``: one file or folder name (no separator, not . or .., no
    surrounding blanks), so that what it names stays inside its folder; ``suffix``: a file name ending in it
    (a recording may then never take a results file's name)."""
    name: bool = False
    suffix: str = ""

    def text(self) -> str:
        if self.suffix:
            return f"one file name ending in {self.suffix} (no / or .., no surrounding blanks)"
        return "one file or folder name (no / or .., no surrounding blanks)" if self.name else "a non-empty string"

    def ok(self, v) -> bool:
        if not isinstance(v, str) or v.strip() == "":
            return False
        if self.suffix and not (v.endswith(self.suffix) and len(v) > len(self.suffix)):
            return False
        return not self.name or (v == v.strip() and v not in (".", "..") and "/" not in v and "\\" not in v
                                 and PurePath(v).name == v)


@dataclass(frozen=True)
class Ints(Rule):
    """A list of ``count`` distinct integers >= ``lo``."""
    count: int
    lo: int

    def text(self) -> str:
        return f"{self.count} distinct integers >= {self.lo}"

    def ok(self, v) -> bool:
        return isinstance(v, (list, tuple)) and len(v) == self.count \
            and all(_is_int(x) and x >= self.lo for x in v) and len(set(v)) == self.count

    def convert(self, v) -> list[int]:
        return [int(x) for x in v]


@dataclass(frozen=True)
class Nums(Rule):
    """A non-empty list of finite numbers > 0 (its length is the robot's: checked where it is known)."""

    def text(self) -> str:
        return "a list of finite numbers > 0"

    def ok(self, v) -> bool:
        return isinstance(v, (list, tuple)) and bool(v) and all(_is_num(x) and math.isfinite(x) and x > 0 for x in v)

    def convert(self, v) -> list[float]:
        return [float(x) for x in v]


@dataclass(frozen=True)
class Vec(Rule):
    """A list of ``size`` items (None: any length), each checked by ``item`` under its index (robot.mass.1)."""
    item: Rule
    size: int | None = None

    def text(self) -> str:
        return f"a list of {self.size if self.size is not None else 'items'} ({self.item.text()})"

    def ok(self, v) -> bool:
        return isinstance(v, (list, tuple)) and (self.size is None or len(v) == self.size) \
            and all(self.item.ok(x) for x in v)

    def __call__(self, v, key: str) -> list:
        if not isinstance(v, (list, tuple)) or (self.size is not None and len(v) != self.size):
            raise ConfigError(f"{key} must be {self.text()}, got {v!r}")
        return [self.item(x, f"{key}.{i}") for i, x in enumerate(v)]


@dataclass(frozen=True)
class Optional(Rule):
    """A key that may be left out (``absent``: what leaving it out means); present, ``rule`` checks it."""
    rule: Rule
    absent: str

    def text(self) -> str:
        return f"{self.rule.text()}, or left out ({self.absent})"

    def ok(self, v) -> bool:
        return self.rule.ok(v)

    def __call__(self, v, key: str):
        return self.rule(v, key)


#: a config key a report may group by: dotted words (operators.mutation.range), or one word (evaluator)
DOTTED_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+)*")


@dataclass(frozen=True)
class Names(Rule):
    """A non-empty list of distinct names out of ``allowed`` (e.g. the factors a report compares);
    ``dotted``: a dotted config key (``operators.mutation.range``) is a name too."""
    allowed: tuple
    dotted: bool = False

    def text(self) -> str:
        more = " or dotted config keys (e.g. operators.mutation.range)" if self.dotted else ""
        return f"a non-empty list of distinct names out of {', '.join(self.allowed)}{more}"

    def _name(self, x) -> bool:
        # a dot required: a one-word name must be one of ``allowed``, so that a typo (operatrs) is refused
        return isinstance(x, str) and (x in self.allowed or self.dotted and "." in x
                                       and DOTTED_KEY.fullmatch(x) is not None)

    def ok(self, v) -> bool:
        return isinstance(v, (list, tuple)) and bool(v) and all(self._name(x) for x in v) and len(set(v)) == len(v)

    def convert(self, v) -> list[str]:
        return list(v)


@dataclass(frozen=True)
class Levels(Rule):
    """A mapping {name: level}, each name out of ``allowed`` and each level a non-empty string
    (e.g. each factor's baseline level)."""
    allowed: tuple

    dotted: bool = False   # a config key with a dot (operators.mutation.range) is a factor too

    def text(self) -> str:
        more = " or dotted config keys" if self.dotted else ""
        return f"a mapping {{factor: level}}, factors out of {', '.join(self.allowed)}{more}"

    def _name(self, k) -> bool:
        return isinstance(k, str) and (k in self.allowed or self.dotted and "." in k
                                       and DOTTED_KEY.fullmatch(k) is not None)

    def ok(self, v) -> bool:
        return isinstance(v, Mapping) and all(self._name(k) and isinstance(x, str) and x for k, x in v.items())

    def convert(self, v) -> dict[str, str]:
        return dict(v)


@dataclass(frozen=True)
class Null(Rule):
    """null, with its meaning (in ``Either``: ``Either((Null("1/n_var"), Num(0, 1)))``)."""
    meaning: str

    def text(self) -> str:
        return f"null ({self.meaning})"

    def ok(self, v) -> bool:
        return v is None


@dataclass(frozen=True)
class Either(Rule):
    """The first of ``rules`` that accepts the value (e.g. 'auto' or an integer >= 1)."""
    rules: tuple

    def text(self) -> str:
        return " or ".join(r.text() for r in self.rules)

    def ok(self, v) -> bool:
        return any(r.ok(v) for r in self.rules)

    def convert(self, v):
        return next(r.convert(v) for r in self.rules if r.ok(v))

    def __call__(self, v, key: str):
        if isinstance(v, (list, tuple)) and not self.ok(v):   # a list's own rule names the item at fault
            for rule in (r for r in self.rules if isinstance(r, Vec)):
                rule(v, key)
        return super().__call__(v, key)


def parse_levels(items, key: str) -> dict[str, str]:
    """A command line's ``FACTOR=LEVEL`` items as {factor: level}; ConfigError naming ``key``."""
    out = {}
    for item in items:
        k, sep, v = str(item).partition("=")
        if not sep or not k or not v:
            raise ConfigError(f"{key} wants FACTOR=LEVEL, got {item!r}")
        out[k] = v
    return out


@dataclass(frozen=True)
class Section(Rule):
    """A nested mapping with its own schema."""
    schema: Mapping[str, Any]

    def text(self) -> str:
        return "a mapping"

    def ok(self, v) -> bool:
        try:
            self(v, "")
        except ConfigError:
            return False
        return True

    def __call__(self, v, key: str) -> dict:
        return check(v, self.schema, key)


@dataclass(frozen=True)
class Tagged(Rule):
    """A nested mapping whose ``tag`` key selects its schema (an operator's ``type``, a box's kind)."""
    tag: str
    variants: Mapping[str, Mapping[str, Any]]

    def text(self) -> str:
        return f"a mapping with a {self.tag!r} (one of {', '.join(self.variants)})"

    ok = Section.ok

    def __call__(self, v, key: str) -> dict:
        if not isinstance(v, Mapping):
            raise ConfigError(f"{key} must be {self.text()}, got {v!r}")
        t = v.get(self.tag)
        OneOf(tuple(self.variants))(t, f"{key}.{self.tag}")
        return {self.tag: t, **check({k: x for k, x in v.items() if k != self.tag}, self.variants[t], key,
                                     context=f" ({key}.{self.tag} = {t})")}


# --------------------------------------------------------------------------- the check


def unknown_key_error(key: str, known, where: str = "", how: str = "") -> ConfigError:
    """The error for a key nothing reads, with the closest known key or the list of them."""
    close = difflib.get_close_matches(str(key), sorted(known), n=1)
    hint = f"did you mean {close[0]}?" if close else f"allowed: {', '.join(sorted(known))}"
    full = f"{where}.{key}" if where else str(key)
    return ConfigError(f"unknown key {full!r}{how}: nothing reads it; {hint}")


def check(cfg: Any, schema: Mapping[str, Any], where: str, *, context: str = "",
          ignore: tuple[str, ...] = ()) -> dict:
    """``cfg`` checked against ``schema``: a plain dict of the checked values, every key required,
    none unknown (``ignore``: keys that may be present and are passed through unchecked).
    Raises :class:`ConfigError` naming ``where.key`` and what is allowed."""
    if not isinstance(cfg, Mapping):
        raise ConfigError(f"{where} must be a mapping, got {cfg!r}")
    for key in cfg:
        if key not in schema and key not in ignore:
            raise unknown_key_error(key, [k for k in schema], where, context)
    out = {}
    for key, rule in schema.items():
        full = f"{where}.{key}" if where else key
        if key not in cfg and isinstance(rule, Optional):
            continue
        if key not in cfg:
            raise ConfigError(f"{full} is missing{context}; it must be {rule.text()}")
        out[key] = rule(cfg[key], full)
    out.update({k: cfg[k] for k in ignore if k in cfg})
    return out


# --------------------------------------------------------------------------- the schemas

#: conf/config.yaml's own keys (the groups have their schemas below; Hydra checks ``hydra``)
RUN = {
    "experiment_name": Text(name=True),
    "seed": Int(0, SEED_MAX),
    "pop_size": Int(2),
    "n_gen": Int(1),
    "evaluator": OneOf(EVALUATORS),
    "num_threads": Either((OneOf(("auto",)), Int(1))),   # auto: resolved at job start (puma_bench.core.threads)
    "output_root": Text(),
    "archive_mc_samples": Int(1),
    "print_every": Int(0),
    "max_jobs": Int(1),
}

#: scenario.hv_reference as a named controller: ``pd``, the critically damped textbook PD of natural
#: frequency omega_n = omega_n_dt / dt on every joint (kp = omega_n^2, kd = 2 zeta omega_n).
HV_REFERENCE_CONTROLLERS = {"pd": {"omega_n_dt": Num(0, 2, lo_open=True), "zeta": Num(0, lo_open=True),
                                   "source": Text()}}

#: conf/scenario/*.yaml (puma_bench.model.scenario); cross-key rules (penalty, box, zoh) stay there
CONTROL_MODES = ("continuous", "zoh")
INITIAL_STATES = ("trajectory", "zero")
VELOCITY_MODES = ("measured", "difference")
FRICTION_MODES = (True, False, "viscous")
_MASS = Either((OneOf(("rated",)), Num(0)))   # kg, or the robot file's rated payload


@dataclass(frozen=True)
class ListOf(Rule):
    """A non-empty list whose every item ``item`` accepts (the plant variants' payloads)."""
    item: Rule

    def text(self) -> str:
        return f"a non-empty list of ({self.item.text()})"

    def ok(self, v) -> bool:
        return isinstance(v, (list, tuple)) and bool(v) and all(self.item.ok(x) for x in v)

    def convert(self, v) -> list:
        return [self.item.convert(x) for x in v]

SCENARIO = {
    "name": Text(),
    "control": OneOf(CONTROL_MODES),
    "initial_state": OneOf(INITIAL_STATES),
    "trajectory": Text(),
    "dt": Num(0, lo_open=True),                # s
    "n_samples": Int(1),
    "substeps": Int(1),
    "delay_periods": Int(0),
    "velocity": OneOf(VELOCITY_MODES),
    "encoder_resolution": Num(0),              # rad, 0 = none
    # one payload (kg, or rated) or a list: the plant variants, each objective their worst case
    "plant": Section({"payload": Either((_MASS, ListOf(_MASS))), "friction": OneOf(FRICTION_MODES),
                      "coulomb_smoothing": Num(0, lo_open=True),   # rad/s
                      "torque_saturation": Flag()}),
    "controller": Section({"payload": _MASS}),
    "gains": Tagged("box", {"fixed": {"lower": Num(0), "upper": Num(0, lo_open=True)},   # 1/s^2, 1/s
                            "stability": {"margin": Num(1)},
                            # the stable gain space (puma_bench.model.stable_gains)
                            "stable": {"ms_max": Num(1, lo_open=True), "settling_tolerance": Num(0, 1, lo_open=True)}}),
    "divergence": Section({"q_max": Num(0, lo_open=True), "penalty": Num(0, lo_open=True)}),   # rad, rad
    # rad per joint, the auto rule, or a named reference controller whose IAE is the point (problem.hv_reference)
    "hv_reference": Either((OneOf(("auto",)), Nums(), Tagged("controller", HV_REFERENCE_CONTROLLERS))),
}
GAIN_BOXES = tuple(SCENARIO["gains"].variants)

#: conf/operators/*.yaml (puma_bench.optimise.operators)
REPAIR_RULES = ("clip", "reflect", "random")
_PROB = Num(0, 1)
OPERATORS = {
    "name": Text(),
    "crossover": Tagged("type", {
        "intermediate": {"prob": _PROB, "d": Num(0)},
        "line": {"prob": _PROB, "d": Num(0)},
        "sbx": {"prob": _PROB, "prob_var": _PROB, "eta": Num(0, lo_open=True), "prob_bin": _PROB},
    }),
    "mutation": Tagged("type", {
        "realvalued": {"prob_var": Either((Null("1/n_var"), _PROB)), "range": Num(0, lo_open=True),
                       "precision": Num(0, lo_open=True)},
        "polynomial": {"prob_var": Either((Null("1/n_var"), _PROB)), "eta": Num(0, lo_open=True)},
    }),
    "repair": OneOf(REPAIR_RULES),
}
CROSSOVER_TYPES = tuple(OPERATORS["crossover"].variants)
MUTATION_TYPES = tuple(OPERATORS["mutation"].variants)

#: conf/tracking/<name>.yaml: ``name`` the tracker (its schema), ``enabled`` whether it runs
TRACKING = Tagged("name", {
    "none": {"enabled": Flag()},
    "rerun": {
        "enabled": Flag(),
        "file": Text(name=True, suffix=".rrd"),   # never a results file's name (summary.json, *.parquet)
        "population_every": Int(1),
        "scatter_objectives": Ints(3, 1),        # 1-based; checked against n_obj where it is known
        "full_recordings": Either((Null("every run full"), Int(0))),
        "flush_every": Int(1), "robot_3d": Flag(),
        "frame_axis_length": Num(0, lo_open=True),   # m
        "end_effector": Either((Null("the model's last frame"), Text())),
        "deterministic_id": Flag(),
        "live": OneOf((False, "spawn", "connect", "serve")), "url": Either((Null("rerun's default URL"), Text())),
    },
    "mlflow": {   # the URI's scheme and MLflow's presence: puma_bench.tracking.mlflow_tracker.check_settings
        "enabled": Flag(), "uri": Either((Null("$MLFLOW_TRACKING_URI, else sqlite:///mlflow.db"), Text())),
        "artifacts": Text(), "experiment": Either((Null("the run's experiment_name"), Text())), "nested": Flag(),
        "flush_every": Int(1), "log_files": Flag(),
    },
})

#: the question a sweep's report answers: the parameters of ``hydra.callbacks.sweep_outputs`` in
#: conf/config.yaml (puma_bench.app.callbacks), recorded in every sweep's multirun.yaml
#: summary.json fields that make a group of runs in a report (puma_bench.report.loading)
GROUP_FACTORS = ("backend", "algorithm", "operators", "pop_size", "n_gen")
REPORT = {
    # groups that differ only in these factors are compared pairwise: the five summary fields, or any
    # config key the runs record (a swept operators.mutation.range, evaluator, ...)
    "compare": Names(GROUP_FACTORS, dotted=True),
    # per factor, the level put second in every pair (a factor left out: none); named factors only:
    # a level is matched as text, and pop_size / n_gen are numbers in the runs
    "baseline": Levels(("backend", "algorithm", "operators"), dotted=True),
}

#: conf/validity.yaml (puma_bench.checks.validity): the check's budget (overridable on its command line) and thresholds
VALIDITY = {
    "budget": Section({"pop_size": Int(2), "n_gen": Int(1), "n_sweep": Int(2), "n_uniform": Int(2),
                       "front_max": Int(1), "settle_max": Int(1)}),
    "thresholds": Section({"boundary_rtol": Num(0, 1, lo_open=True), "span_samples": Int(2),
                           "dead_span": Num(0, lo_open=True),        # rad
                           "sensitivity_rtol": Num(0, lo_open=True), "probe_scales": Nums(),
                           "hv_exact_max": Int(1), "hv_approx_samples": Int(1),
                           "settle_hold": Num(0, lo_open=True), "settle_tail": Num(0, lo_open=True),   # s
                           "settle_tol": Num(0, lo_open=True),      # rad
                           "settle_ratio": Num(0, 1, lo_open=True),
                           "margin_ms": Nums()}),
}

#: the ``study:`` block of conf/experiment/study.yaml (puma_bench.app.study)
STUDY = {
    "a12": Num(0.5, 1, lo_open=True),    # the effect the design must detect
    "power": Num(0, 1, lo_open=True),
    "alpha": Num(0, 1, lo_open=True),
    "tests": Int(1),                     # the Holm family's size
    "margin": Num(0, 0.5, lo_open=True),  # TOST margin on A12
    "report": Either((Null("the sweep folder's report.md"), Text())),
    "validity": Flag(),
    "simulate": Flag(),
}
