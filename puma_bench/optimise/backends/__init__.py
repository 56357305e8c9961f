"""MOEA back ends behind one interface (see :mod:`puma_bench.optimise.backends.base`), found as plugins.

A back end is a class registered in the entry-point group ``puma_bench.backends`` of any installed
distribution, puma_bench's own included (pyproject.toml ``[project.entry-points."puma_bench.backends"]``):
the entry point's name is the value of ``backend=`` and of ``backend.name`` in its
``conf/backend/<name>.yaml``. Nothing here names a back end outside puma_bench; how to write one
and ship its config: docs/backend.md. A back end's library is imported only when it is used.
"""

from __future__ import annotations

import functools
import sys
from importlib import metadata

GROUP = "puma_bench.backends"

# Used only when puma_bench's own entry points are missing (a plain checkout on sys.path, or an
# install made before the entry points existed): the built-ins must not vanish then.
_BUILTIN = {
    "pymoo": "puma_bench.optimise.backends.pymoo_backend:PymooBackend",
    "deap": "puma_bench.optimise.backends.deap_backend:DeapBackend",
    "optuna": "puma_bench.optimise.backends.optuna_backend:OptunaBackend",
    "random": "puma_bench.optimise.backends.random_backend:RandomBackend",
}


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return dict(_scan(tuple(sys.path)))


@functools.lru_cache(maxsize=4)
def _scan(path: tuple[str, ...]) -> tuple[tuple[str, metadata.EntryPoint], ...]:
    # once per search path: reading every distribution's metadata took 11-16 ms, paid by every run of a
    # sweep (a study cell's run is 60-200 ms); the installed distributions are what ``sys.path`` shows
    found: dict[str, metadata.EntryPoint] = {}
    for ep in metadata.entry_points(group=GROUP):
        other = found.get(ep.name)
        if other is not None and other.value != ep.value:
            raise ValueError(f"backend {ep.name!r} is registered twice in the entry-point group {GROUP} "
                             f"({other.value} and {ep.value}); uninstall one of the two distributions")
        found[ep.name] = ep
    if not any(ep.value.startswith("puma_bench.") for ep in found.values()):
        for name, value in _BUILTIN.items():
            found.setdefault(name, metadata.EntryPoint(name, value, GROUP))
    return tuple(found.items())


def available_backends() -> tuple[str, ...]:
    """Names of the installed back ends, sorted (reads package metadata; imports no back end)."""
    return tuple(sorted(_entry_points()))


def get_backend(name: str):
    """A new instance of the back end called ``name``; its module is imported only here."""
    eps = _entry_points()
    if name not in eps:
        raise ValueError(f"unknown backend {name!r}; allowed: {', '.join(sorted(eps))} "
                         f"(installed back ends: entry-point group {GROUP}, see docs/backend.md)")
    return eps[name].load()()


def __getattr__(attr: str):
    # ``BACKENDS`` stays importable as a tuple of names, discovered when asked for
    if attr == "BACKENDS":
        return available_backends()
    raise AttributeError(f"module {__name__!r} has no attribute {attr!r}")
