"""Grouping never pools different configs: every config key that differs between the runs of a
report is a factor of the report, or the report refuses to pool (naming the keys).

Each run's ``.hydra/config.yaml`` is flattened to dotted keys. Within one section (scenario x robot
x n_obj) and one group (the grouping factors' values), every key must be equal, the seed aside.
Across the groups of a section, a key may differ only if it belongs to a factor: ``operators.*``,
``algorithm.*``, ``backend.*`` (the group's settings, named by the factor's level), ``pop_size``,
``n_gen``; ``robot.*`` and ``scenario.*`` define the section itself. Keys that cannot change a
result are not compared: the seed (the replicate), ``tracking.*`` (what is recorded),
``print_every`` and ``output_root`` (console, folder), ``num_threads`` (same bits, tested),
``experiment_name`` (a name), ``study.*`` (the report's own settings) and Hydra's ``hydra.*``.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from puma_bench.core import flat
from puma_bench.run import results

IGNORED_PREFIXES = ("seed", "tracking", "print_every", "output_root", "num_threads", "experiment_name", "study",
                    "hydra")
FACTOR_PREFIXES = {"operators": "operators", "algorithm": "algorithm", "backend": "backend", "pop_size": "pop_size",
                   "n_gen": "n_gen"}
SECTION_PREFIXES = ("robot", "scenario")


class PoolingError(ValueError):
    """Runs that would be pooled differ in config keys that are not factors of the report."""


def _under(key: str, prefixes) -> bool:
    return any(key == p or key.startswith(p + ".") for p in prefixes)


def flat_config(run) -> dict | None:
    """The run's flattened config, each value as its ``repr`` (the form configs are compared in), from what
    loading read once (``Run.config``, :func:`run_values`); None if the run has no readable config."""
    if not run.config:
        return None
    return {k: repr(v) for k, v in run.config.items() if not _under(k, IGNORED_PREFIXES)}


def _differing(configs: list[dict]) -> set[str]:
    keys = set().union(*configs) if configs else set()
    return {k for k in keys if len({c.get(k, "<absent>") for c in configs}) > 1}


def run_values(path: Path) -> dict:
    """The run's flattened ``.hydra/config.yaml`` with its values as YAML gave them ({} if unreadable):
    what a config key a report groups by reads (``operators.mutation.range`` -> 0.05). Read once per run, by
    loading (``Run.config``); :func:`flat_config` derives the compared form from it."""
    f = Path(path) / ".hydra" / "config.yaml"
    try:
        d = yaml.load(f.read_text(), Loader=results.YAML_LOADER)
    except (OSError, yaml.YAMLError):
        return {}
    return flat.flatten(d) if isinstance(d, dict) else {}


def varied_keys(runs, factors) -> list[str]:
    """The config keys that vary among ``runs`` (within a section) and are not implied by ``factors``: the
    keys a sweep varied beyond them (``operators.mutation.range`` at one operators level, ``evaluator``),
    which a report must group by, never pool over. A key under a factor's prefix is implied when it is
    constant within each level of that factor (an operator family's own settings)."""
    out: set = set()
    sections: dict = {}
    for r in runs:
        sections.setdefault((r.scenario, r.robot, r.n_obj), []).append(r)
    for members in sections.values():
        cfgs = {r.path: c for r in members if (c := flat_config(r)) is not None}
        for k in _differing(list(cfgs.values())):
            if _under(k, SECTION_PREFIXES) or _under(k, [f for f in factors if f not in FACTOR_PREFIXES]):
                continue
            owner = next((f for f in factors if f in FACTOR_PREFIXES and _under(k, [FACTOR_PREFIXES[f]])), None)
            if owner is not None:
                by_level: dict = {}
                for r in members:
                    if r.path in cfgs:
                        by_level.setdefault(r.get(owner), set()).add(cfgs[r.path].get(k, "<absent>"))
                if all(len(v) == 1 for v in by_level.values()):
                    continue   # named by the factor's level
            out.add(k)
    return sorted(out)


def check_pooling(runs, factors) -> list[str]:
    """Raise :class:`PoolingError` naming every key that differs where it may not; returns notes
    (runs without a config file, which cannot be checked)."""
    notes, problems = [], []
    extra = [f for f in factors if f not in FACTOR_PREFIXES]   # config keys made factors (varied_keys)
    allowed = [FACTOR_PREFIXES[f] for f in factors if f in FACTOR_PREFIXES] + extra
    sections: dict = {}
    for r in runs:
        sections.setdefault((r.scenario, r.robot, r.n_obj), []).append(r)
    for skey, members in sections.items():
        cfgs = {}
        for r in members:
            c = flat_config(r)
            if c is None:
                notes.append(f"run `{r.path.name}` has no readable .hydra/config.yaml: its config could not be checked")
            else:
                cfgs[r.path] = c
        groups: dict = {}
        for r in members:
            if r.path in cfgs:
                groups.setdefault(r.group_key(factors), []).append(cfgs[r.path])
        for gkey, cs in groups.items():
            bad = sorted(_differing(cs))
            if bad:
                problems.append(f"{skey[0]}/{skey[1]} group {dict(zip(factors, gkey))}: {', '.join(bad)}")
        for f in factors:   # a factor's own settings are named by its level: fixed within each level
            if f not in FACTOR_PREFIXES or FACTOR_PREFIXES[f] in ("pop_size", "n_gen"):
                continue
            by_level: dict = {}
            for r in members:
                if r.path in cfgs:
                    by_level.setdefault(r.get(f), []).append(cfgs[r.path])
            for level, cs in by_level.items():
                bad = sorted(k for k in _differing(cs) if _under(k, [FACTOR_PREFIXES[f]]) and not _under(k, extra))
                if bad:
                    problems.append(f"{skey[0]}/{skey[1]} {f}={level}: {', '.join(bad)}")
        across = sorted(k for k in _differing(list(cfgs.values()))
                        if not _under(k, allowed) and not _under(k, SECTION_PREFIXES))
        if across:
            problems.append(f"{skey[0]}/{skey[1]} across groups: {', '.join(across)}")
    if problems:
        raise PoolingError("refusing to pool runs whose configs differ in keys that are not factors of the report "
                           f"({', '.join(factors)}): " + "; ".join(problems)
                           + ". Report them separately or make the key a factor.")
    return notes
