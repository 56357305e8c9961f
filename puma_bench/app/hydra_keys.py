"""Checks of the call's own Hydra settings, before any folder exists: flags that would replace the suite's
config, keys added to Hydra's fixed sections, sweeps of Hydra's settings; the one line for an error Hydra
words otherwise, and whether an error is an interrupt in disguise."""

from __future__ import annotations

import dataclasses
import re

from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import DictConfig, OmegaConf

from .config import ConfigError


class UsageError(ValueError):
    pass


def check_hydra_sweeps(overrides: list[str]) -> None:
    """A sweep of one of Hydra's own keys (``+hydra.sweeper.params.seed=0,1``) is refused in one line, before
    any folder exists (Hydra refuses it only after the pre-flight made the sweep folder)."""
    for o in OverridesParser.create().parse_overrides(overrides):
        key = o.get_key_element().lstrip("+~")
        if o.is_sweep_override() and key.startswith(("hydra.", "hydra/")):
            name, value = key.removeprefix("hydra.sweeper.params."), o.input_line.split("=", 1)[1]
            hint = (f"; to sweep {name}, write {name}={value} or quote the value: "
                    f"{o.input_line.split('=', 1)[0]}='{value}'" if name != key else "")
            raise UsageError(f"{o.input_line}: Hydra's own settings cannot be swept{hint}")


def check_hydra_additions(overrides: list[str], hydra_cfg: DictConfig) -> None:
    """``+hydra.KEY=...`` may add to Hydra's open maps (``hydra.sweeper.params``, ``hydra.job.env_set``,
    ``hydra.callbacks``), not a key to one of its fixed sections: Hydra would store it and nothing would read
    it (``+hydra.foo=1``). ConfigError naming the key and the section's keys."""
    for o in OverridesParser.create().parse_overrides(overrides):
        key = o.get_key_element().lstrip("+")
        if not o.get_key_element().startswith("+") or not key.startswith("hydra."):
            continue
        path = key[len("hydra."):].split(".")
        node = hydra_cfg
        for part in path[:-1]:
            node = node.get(part) if isinstance(node, DictConfig) else None
        if not isinstance(node, DictConfig):
            continue   # Hydra says what is wrong with it
        kind = OmegaConf.get_type(node)   # the node composed with the addition: its dataclass says what it holds
        if dataclasses.is_dataclass(kind) and path[-1] not in (fields := {f.name for f in dataclasses.fields(kind)}):
            parent = ".".join(["hydra", *path[:-1]])
            raise ConfigError(f"unknown key 'hydra.{'.'.join(path)}' (added with +): {parent} has no such key and "
                              f"nothing would read it; allowed: {', '.join(sorted(fields))}")


def check_config_flags(args: list[str]) -> None:
    """``--config-path`` / ``--config-name`` replace the suite's own config (conf/config.yaml), which every run
    and its validation need: refused in one line (``--config-dir DIR`` adds a user's configs, validated)."""
    for a in args:
        flag = a.partition("=")[0]
        if flag in ("--config-path", "-cp", "--config-name", "-cn"):
            raise UsageError(f"{flag}: puma_bench runs its own config (conf/config.yaml); add your own experiments "
                             "and groups with --config-dir DIR, which is validated like any call")


_NOT_SWEPT = re.compile(r"Could not override 'hydra\.sweeper\.params\.(?P<key>[^']+)'")


def explain(err: Exception, overrides: list[str]) -> str:
    """The one line for a validation error: Hydra's own, but where its hint would lead astray."""
    text = " ".join(str(err).split())
    m = _NOT_SWEPT.search(text)
    if m:   # Hydra's hint (+hydra.sweeper.params.KEY=0) drops the sweep and fails next
        key = m["key"]
        given = f"hydra.sweeper.params.{key}="
        value = next((o.split("=", 1)[1] for o in overrides if o.lstrip("+").startswith(given)), "a,b")
        return (f"hydra.sweeper.params.{key}: this experiment sweeps no {key} by itself, so there is nothing to "
                f"replace; sweep it directly: {key}={value} (quoted in a shell), or {key}=a..b for a range")
    return text


def _interrupted(err: BaseException | None) -> bool:
    """True if ``err`` is a KeyboardInterrupt or was raised while handling one (OmegaConf's clean-up of a
    half-built node fails on it and raises its own error instead)."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False
