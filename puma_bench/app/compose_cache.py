"""One Hydra compose per distinct set of config choices in a sweep, not one per job.

Hydra's launchers compose every job's config from scratch (``ConfigLoaderImpl.load_sweep_config``):
the defaults tree, every YAML file of the groups, the merges. Here that costs about 1.1 s per job
(measured 2026-12-16 on this 2-core machine: 20 composes, 22.0 s, in a profile of an 8-job sweep),
more than the simulations of a small grid cell. The study has thousands of jobs but few distinct
configs up to the values of a few plain keys (the seed, the population size, the generations).

:class:`ComposeOnceLoader` composes the first job of each such class as Hydra does and derives the
others from that config: the plain keys set to the job's values, and the fields Hydra derives from
the override list (``hydra.overrides.task``, ``hydra.job.override_dirname``) recomputed from the
job's overrides. What may be derived is narrow on purpose: a ``key=value`` change (no ``+``/``~``,
no package, no sweep) of a key in :data:`PLAIN_KEYS` whose value is a bool, number or string. Any
other override is part of the class key, so it is composed. ``tests/app/test_compose_cache.py`` checks
the derived configs equal Hydra's own composes, job for job.

Per process (a worker of the app's launcher or of joblib composes its own jobs): the cache is a class
attribute, not pickled.
"""

from __future__ import annotations

from typing import Any

from hydra._internal.config_loader_impl import ConfigLoaderImpl, get_overrides_dirname
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override, OverrideType, ValueType
from omegaconf import DictConfig, OmegaConf, open_dict

from .config_copy import frozen, thawed

# Top-level scalars of conf/config.yaml that no config group or interpolation selects on: setting
# them after the compose is what Hydra's own command-line override does (it is applied last).
PLAIN_KEYS = frozenset({"seed", "pop_size", "n_gen"})


def _plain(o: Override) -> bool:
    return (o.key_or_group in PLAIN_KEYS and o.package is None and o.type == OverrideType.CHANGE
            and o.value_type == ValueType.ELEMENT and isinstance(o.value(), (bool, int, float, str)))


class ComposeOnceLoader(ConfigLoaderImpl):
    """Hydra's config loader; sweep configs differing only in :data:`PLAIN_KEYS` values composed once."""

    _templates: dict[tuple, bytes | DictConfig] = {}
    _parser: OverridesParser | None = None

    def load_sweep_config(self, master_config: DictConfig, sweep_overrides: list[str]) -> DictConfig:
        cls = type(self)
        if cls._parser is None:
            cls._parser = OverridesParser.create()
        head = list(OmegaConf.to_container(master_config.hydra.overrides.hydra))
        parsed = cls._parser.parse_overrides(head + list(sweep_overrides))
        plain = {o.key_or_group: o for o in parsed if _plain(o)}
        if len(plain) != sum(1 for o in parsed if o.key_or_group in plain):   # a key set twice: compose
            return super().load_sweep_config(master_config, sweep_overrides)
        key = (master_config.hydra.job.config_name,
               tuple(o.input_line if o.key_or_group not in plain else o.key_or_group for o in parsed))
        template = cls._templates.get(key)
        if template is None:
            cfg = super().load_sweep_config(master_config, sweep_overrides)
            cls._templates[key] = frozen(cfg)   # pickled: a job's copy in 3 ms, not 20 (config_copy)
            return cfg
        cfg = thawed(template)
        with open_dict(cfg):
            for name, o in plain.items():
                cfg[name] = o.value()
            app = [o for o in parsed if not o.is_hydra_override()]
            cfg.hydra.overrides.task = [o.input_line for o in app]
            jc = cfg.hydra.job.config.override_dirname
            cfg.hydra.job.override_dirname = get_overrides_dirname(
                overrides=app, kv_sep=jc.kv_sep, item_sep=jc.item_sep, exclude_keys=jc.exclude_keys)
        OmegaConf.copy_cache(from_config=master_config, to_config=cfg)
        return cfg


def install(hydra_context: Any) -> None:
    """Make the sweep's config loader (shared with its launcher) a :class:`ComposeOnceLoader`."""
    loader = hydra_context.config_loader
    if type(loader) is ConfigLoaderImpl:
        loader.__class__ = ComposeOnceLoader
