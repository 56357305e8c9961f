"""Where the suite's Hydra configuration root lives (installed editable or as a wheel), and config
sections as plain dicts: :func:`to_plain` is the one OmegaConf -> dict conversion of the package."""

from __future__ import annotations

import importlib.resources
from functools import cache
from pathlib import Path
from typing import Any

import yaml
from omegaconf import DictConfig, OmegaConf


@cache
def conf_dir() -> Path:
    """The `conf/` directory (shipped as the package ``puma_bench.conf``)."""
    try:
        path = Path(str(importlib.resources.files("puma_bench.conf")))
        if (path / "config.yaml").is_file():
            return path
    except ModuleNotFoundError:
        pass
    path = Path(__file__).resolve().parents[2] / "conf"  # plain checkout on sys.path
    if not (path / "config.yaml").is_file():
        raise FileNotFoundError("cannot find the puma_bench conf/ directory (config.yaml)")
    return path


def group_options(group: str) -> list[str]:
    """Names of the options of a config group, e.g. ``group_options("scenario")``."""
    return sorted(p.stem for p in (conf_dir() / group).glob("*.yaml"))


def load_group(group: str, name: str) -> dict:
    """Read ``conf/<group>/<name>.yaml`` as a plain dict; unknown names raise ValueError."""
    options = group_options(group)
    if name not in options:
        raise ValueError(f"unknown {group} {name!r}; allowed: {', '.join(options)}")
    with open(conf_dir() / group / f"{name}.yaml") as fh:
        return yaml.safe_load(fh)


def to_plain(cfg: Any) -> dict:
    """A config section as a plain dict: an OmegaConf ``DictConfig`` resolved, a mapping copied."""
    if cfg is None:
        return {}
    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=True)
    return dict(cfg)
