"""Validation of a composed run config: one clear line naming the key and the allowed values.

Every value is checked against its group's schema in :mod:`puma_bench.core.settings` (one mechanism: the
rules and their messages live there); what only a module can know (the robot's joint count, whether
a back end runs an algorithm) is checked by that module, called from :func:`validate` before
anything runs, writes or compiles.
"""

from __future__ import annotations

import functools
import resource
from collections.abc import Mapping
from typing import Any

import yaml
from omegaconf import OmegaConf

from puma_bench.core.paths import conf_dir, to_plain
from puma_bench.core.robot_schema import check_robot
from puma_bench.core.settings import (  # noqa: F401 (re-exported)
    RUN,
    SEED_MAX,
    STUDY,
    TRACKING,
    ConfigError,
    check,
    unknown_key_error,
)
from puma_bench.model.scenario import load_scenario
from puma_bench.optimise.backends import available_backends, get_backend
from puma_bench.problem.interfaces import RunSpec
from puma_bench.problem.problem import batch_problem
from puma_bench.tracking import mlflow_tracker
from puma_bench.tracking.rerun_tracker import check_settings


def job_config(cfg) -> dict:
    """A composed config's job config: without its ``hydra`` node, as plain containers (interpolations
    resolved, :func:`puma_bench.core.paths.to_plain`): what a job validates and its digest is taken of."""
    plain = OmegaConf.to_container(cfg, resolve=False)
    plain.pop("hydra", None)
    return to_plain(OmegaConf.create(plain))


@functools.cache
def known_keys() -> frozenset[str]:
    """Top-level keys a run config may hold: conf/config.yaml's, its groups', the experiments'."""
    root = conf_dir()
    keys = {p.name for p in root.iterdir() if p.is_dir() and not p.name.startswith("_")}
    for f in [root / "config.yaml", *sorted((root / "experiment").glob("*.yaml"))]:
        keys |= set(yaml.safe_load(f.read_text()) or {})
    return frozenset(keys - {"defaults"})


def check_keys(cfg: Mapping[str, Any]) -> None:
    """ConfigError for a top-level key nothing reads (added with ``+``), with a "did you mean"."""
    known = known_keys()
    for key in cfg:
        if key not in known and key != "hydra":
            raise unknown_key_error(key, known, how=" (added with +)")
    for group in ("algorithm", "backend"):   # an option's keys are its file's (a plugin's own file: its check)
        value = cfg.get(group)
        name = value.get("name") if isinstance(value, Mapping) else None
        f = conf_dir() / group / f"{name}.yaml"
        if not (isinstance(name, str) and f.is_file()):
            continue
        own = set(yaml.safe_load(f.read_text()) or {}) - {"defaults"}
        for key in value:
            if key not in own:
                raise unknown_key_error(key, own, where=group, how=f" (added with +; {group}={name} has no such key)")


def validate(cfg: Mapping[str, Any]) -> None:
    """Raise ConfigError for the first bad value of a resolved run config. Nothing is run, written or
    compiled: the scenario is loaded as data, the back end only checks its settings."""
    from puma_bench.optimise.operators import resolve_config

    check_keys(cfg)
    check({k: cfg[k] for k in RUN if k in cfg}, RUN, "")
    if cfg.get("study") is not None:
        check(cfg["study"], STUDY, "study")
    tracking = TRACKING(cfg["tracking"], "tracking")
    if tracking["enabled"] and tracking["name"] not in ("rerun", "mlflow"):
        raise ConfigError(f"tracking.enabled: true needs a tracker that records (tracking=rerun or tracking=mlflow); "
                          f"tracking={tracking['name']} records nothing")
    if tracking["name"] == "mlflow":   # its URI, and MLflow installed (pip install -e '.[mlflow]')
        mlflow_tracker.check_settings(tracking)
    backend = cfg["backend"]["name"]
    backends = available_backends()   # read when validating: a back end installed since import counts
    if backend not in backends:
        raise ConfigError(f"backend.name must be one of {', '.join(backends)}, got {backend!r}")
    check_robot(cfg["robot"])   # its own message before the scenario's, which builds the robot's models
    try:
        scenario = load_scenario(cfg["scenario"], robot=cfg["robot"])
        resolve_config(cfg["operators"], scenario.n_var)
        problem = batch_problem(scenario, evaluator=cfg["evaluator"])
        spec = RunSpec(algorithm=cfg["algorithm"], operators=cfg["operators"], pop_size=cfg["pop_size"],
                       n_gen=cfg["n_gen"], seed=cfg["seed"], options=cfg["backend"])
        get_backend(backend).check(problem, spec)
        if tracking["enabled"] and tracking["name"] == "rerun":   # the scatter's objectives against the joints
            check_settings(tracking, n_obj=scenario.n_joints)
    except ConfigError:
        raise
    except ValueError as err:
        raise ConfigError(str(err)) from None


#: the memory a run takes, measured (``/usr/bin/time -f %M``, smoke experiment, n_gen 2): a process of the
#: suite (Python, numpy, pymoo, numba, the kernel) ~ 0.42 GB; each individual of the population (pymoo's
#: objects, the kernel's batch arrays, the offspring) ~ 11.5 KB; each Monte-Carlo sample of the archive HV
#: (points, mask, their temporaries) ~ 111 B. Rounded up, a call that needs more than is free is refused.
MEMORY_BASE_B, MEMORY_PER_INDIVIDUAL_B, MEMORY_PER_MC_SAMPLE_B = 0.45e9, 12e3, 112.0


def memory_needed(cfg: Mapping[str, Any]) -> float:
    """Bytes a run of ``cfg`` needs at its peak (the measured sizes above)."""
    return (MEMORY_BASE_B + MEMORY_PER_INDIVIDUAL_B * float(cfg.get("pop_size") or 0)
            + MEMORY_PER_MC_SAMPLE_B * float(cfg.get("archive_mc_samples") or 0))


def memory_free() -> float:
    """Bytes a new process may take: the kernel's MemAvailable, capped by this process's address-space limit."""
    free = float("inf")
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    free = float(line.split()[1]) * 1024
    except OSError:
        pass
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    return min(free, float(soft)) if soft != resource.RLIM_INFINITY else free


def check_memory(cfg: Mapping[str, Any], free: float | None = None) -> None:
    """ConfigError, before any folder exists, when the run would need more memory than is free: a
    ``MemoryError`` traceback half-way through a run says less and leaves a failed folder."""
    need, free = memory_needed(cfg), memory_free() if free is None else free
    if need > free:
        raise ConfigError(f"pop_size={cfg.get('pop_size')} with archive_mc_samples={cfg.get('archive_mc_samples')} "
                          f"needs about {need / 2**30:.1f} GiB of memory, more than the {free / 2**30:.1f} GiB free "
                          "here: lower pop_size or archive_mc_samples")
