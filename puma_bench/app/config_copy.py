"""Copies of a composed config that cost a fraction of OmegaConf's deep copy.

OmegaConf deep-copies node by node: about 20 ms for the study's config on this 2-core machine (470 nodes,
231 of them the robot's published parameters), where pickling it takes about 3 ms and unpickling it 3 ms
(OmegaConf's own ``__getstate__``: nodes, flags, types; a kept template is only unpickled per job). A job of
a small study cell runs in 60-200 ms, so the copies Hydra's job machinery makes were a large share of it
(:mod:`puma_bench.app.compose_cache`, :mod:`puma_bench.app.lean_job`). A config that cannot be pickled (a
plugin's structured config whose class was imported twice, as joblib's ``JobLibLauncherConf`` can be) is
deep-copied instead.
"""

from __future__ import annotations

import copy
import pickle

from omegaconf import DictConfig


def frozen(cfg: DictConfig) -> bytes | DictConfig:
    """``cfg`` kept for later copies: its pickle, or a deep copy of it if it cannot be pickled."""
    try:
        return pickle.dumps(cfg, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, TypeError, AttributeError):
        return copy.deepcopy(cfg)


def thawed(kept: bytes | DictConfig) -> DictConfig:
    """A new, independent config from what :func:`frozen` kept."""
    return pickle.loads(kept) if isinstance(kept, bytes) else copy.deepcopy(kept)


def copy_config(cfg: DictConfig) -> DictConfig:
    """An independent copy of ``cfg`` (pickled, or deep-copied if it cannot be)."""
    return thawed(frozen(cfg))
