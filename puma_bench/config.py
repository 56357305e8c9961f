"""Validation of a composed run config: one clear line naming the key and the allowed values."""

from __future__ import annotations

from typing import Any, Mapping


class ConfigError(ValueError):
    """A config value out of range; the message names the key and what is allowed."""


def _int(cfg: Mapping, key: str, lo: int) -> int:
    value = cfg.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ConfigError(f"{key} must be an integer >= {lo}, got {value!r}")
    return value


def validate(cfg: Mapping[str, Any]) -> None:
    """Raise ConfigError for the first bad value of a resolved run config. Nothing is run, written or
    compiled: the scenario is loaded as data, the back end only checks its settings."""
    from .backends import BACKENDS, get_backend     # here, not at import: `import puma_bench.config` stays cheap
    from .interfaces import RunSpec
    from .operators import resolve_config
    from .problem import EVALUATORS, batch_problem
    from .scenario import load_scenario

    _int(cfg, "seed", 0)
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
