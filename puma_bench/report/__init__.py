"""Comparison reports over runs: indicators, statistics, figures, markdown.

``python -m puma_bench.report <sweep or run folders...> [--out reports/<name>.md]`` or
:func:`build_report` (e.g. from a Hydra ``on_multirun_end`` callback) writes one markdown file, a
folder ``<name>_files/`` of PNGs and a long-format ``<name>.csv`` beside it.

Modules: :mod:`.loading` (find and read runs), :mod:`.indicators` (common normalisation, HV exact or
Monte Carlo, IGD+, anytime HV, ECDF), :mod:`.statistics` (rank-sum, Holm, A12, Friedman),
:mod:`.analysis` (sections, groups, comparisons), :mod:`.suite` (variants across problems = robot x scenario:
average ranks, signed-rank / Friedman tests, aggregated ECDF), :mod:`.figures`, :mod:`.markdown` (assembly),
:mod:`.synthetic` (synthetic runs in the experiments/README.md format, for tests and timing).
"""

__all__ = ["build_report"]


def __getattr__(name: str):
    """``build_report``, imported on first use: the package's submodules that the app needs before any report
    (:mod:`.manifest`, checked when a sweep starts) import without pandas, scipy and matplotlib, so that a single
    run does not pay their import (about 1 s)."""
    if name == "build_report":
        from .markdown import build_report

        return build_report
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
