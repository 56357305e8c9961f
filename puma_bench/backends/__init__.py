"""MOEA back ends behind one interface (see :mod:`puma_bench.backends.base`)."""

from __future__ import annotations

BACKENDS = ("pymoo", "deap", "random")


def get_backend(name: str):
    """The back end called ``name`` (its library is imported only here, on demand)."""
    if name == "pymoo":
        from .pymoo_backend import PymooBackend

        return PymooBackend()
    if name == "deap":
        from .deap_backend import DeapBackend

        return DeapBackend()
    if name == "random":
        from .random_backend import RandomBackend

        return RandomBackend()
    raise ValueError(f"unknown backend {name!r}; allowed: {', '.join(BACKENDS)}")
