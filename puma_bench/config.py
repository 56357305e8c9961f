"""Validation of a composed run config: one clear line naming the key and the allowed values."""

from __future__ import annotations

import functools
from typing import Any, Mapping


class ConfigError(ValueError):
    """A config value out of range; the message names the key and what is allowed."""


SEED_MAX = 2**32 - 1   # the back ends' generators take 32-bit seeds; a larger one cannot be recorded as given


def _int(cfg: Mapping, key: str, lo: int, hi: int | None = None) -> int:
    value = cfg.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or value < lo or (hi is not None and value > hi):
        allowed = f"in [{lo}, {hi}]" if hi is not None else f">= {lo}"
        raise ConfigError(f"{key} must be an integer {allowed}, got {value!r}")
    return value


@functools.cache
def known_keys() -> frozenset[str]:
    """Top-level keys a run config may hold: conf/config.yaml's, its groups', the experiments'."""
    import yaml

    from .paths import conf_dir

    root = conf_dir()
    keys = {p.name for p in root.iterdir() if p.is_dir() and not p.name.startswith("_")}
    for f in [root / "config.yaml", *sorted((root / "experiment").glob("*.yaml"))]:
        keys |= set(yaml.safe_load(f.read_text()) or {})
    return frozenset(keys - {"defaults"})


def check_keys(cfg: Mapping[str, Any]) -> None:
    """ConfigError for a top-level key nothing reads (added with ``+``), with a "did you mean"."""
    import difflib

    known = known_keys()
    for key in cfg:
        if key not in known and key != "hydra":
            close = difflib.get_close_matches(str(key), sorted(known), n=1)
            hint = f"; did you mean {close[0]}?" if close else f"; known keys: {', '.join(sorted(known))}"
            raise ConfigError(f"unknown key {key!r} (added with +): nothing reads it{hint}")


def check_paths(cfg: Mapping[str, Any]) -> None:
    """output_root is a non-empty path; experiment_name one folder name, so runs stay inside it."""
    root = cfg.get("output_root")
    if not isinstance(root, str) or not root.strip():
        raise ConfigError(f"output_root must be a non-empty folder path, got {root!r}")
    name = cfg.get("experiment_name")
    if not isinstance(name, str) or not name or name in (".", "..") or "/" in name or "\\" in name \
            or name != name.strip():
        raise ConfigError(f"experiment_name must be one folder name (letters, digits, _ - .; no / or ..), got {name!r}")


def validate(cfg: Mapping[str, Any]) -> None:
    """Raise ConfigError for the first bad value of a resolved run config. Nothing is run, written or
    compiled: the scenario is loaded as data, the back end only checks its settings."""
    from .backends import BACKENDS, get_backend     # here, not at import: `import puma_bench.config` stays cheap
    from .interfaces import RunSpec
    from .operators import resolve_config
    from .problem import EVALUATORS, batch_problem
    from .scenario import load_scenario

    check_keys(cfg)
    check_paths(cfg)
    _int(cfg, "seed", 0, SEED_MAX)
    _int(cfg, "max_jobs", 1)
    _int(cfg, "pop_size", 2)
    _int(cfg, "n_gen", 1)
    if cfg.get("num_threads") != "auto":   # auto: resolved at job start (puma_bench.threads)
        try:
            _int(cfg, "num_threads", 1)
        except ConfigError:
            raise ConfigError(f"num_threads must be 'auto' or an integer >= 1, got {cfg.get('num_threads')!r}") from None
    _int(cfg, "archive_mc_samples", 1)
    _int(cfg, "print_every", 0)
    if cfg.get("evaluator") not in EVALUATORS:
        raise ConfigError(f"evaluator must be one of {', '.join(EVALUATORS)}, got {cfg.get('evaluator')!r}")
    backend = cfg["backend"]["name"]
    if backend not in BACKENDS:
        raise ConfigError(f"backend.name must be one of {', '.join(BACKENDS)}, got {backend!r}")
    try:
        scenario = load_scenario(cfg["scenario"], robot=cfg["robot"])
        resolve_config(cfg["operators"], scenario.n_var)
        problem = batch_problem(scenario, evaluator=cfg["evaluator"])
        spec = RunSpec(algorithm=cfg["algorithm"], operators=cfg["operators"], pop_size=cfg["pop_size"],
                       n_gen=cfg["n_gen"], seed=cfg["seed"], options=cfg["backend"])
        get_backend(backend).check(problem, spec)
        if cfg["tracking"].get("enabled", False):
            from .tracking.rerun_tracker import check_settings

            check_settings(cfg["tracking"], n_obj=scenario.n_joints)
    except ConfigError:
        raise
    except ValueError as err:
        raise ConfigError(str(err)) from None
