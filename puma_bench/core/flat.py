"""A nested config as one flat mapping: ``{"operators.mutation.range": 0.05, ...}``, the form in which
the run table (``python -m puma_bench.runs``), the report's grouping and the MLflow tracker's params
name a config key. Each of them formats the values its own way; the walk is this one."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def flatten(cfg: Any, prefix: str = "") -> dict[str, Any]:
    """{dotted key: value} of the leaves of ``cfg``, in its order. A list is one value (a leaf); an empty
    mapping is the value None, so that its key is still listed; a non-mapping ``cfg`` is ``{prefix: cfg}``."""
    if not isinstance(cfg, Mapping):
        return {prefix: cfg}
    if not cfg:
        return {prefix: None} if prefix else {}
    out: dict[str, Any] = {}
    for key, value in cfg.items():
        out.update(flatten(value, f"{prefix}.{key}" if prefix else str(key)))
    return out
