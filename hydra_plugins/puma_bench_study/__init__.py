"""Hydra finds sweeper plugins only in the ``hydra_plugins`` namespace package: the study's sweeper
is defined in :mod:`puma_bench.study` and named here (``conf/hydra/sweeper/puma_bench.yaml``, the app's default sweeper)."""

from puma_bench.study import StudySweeper as _StudySweeper


class StudySweeper(_StudySweeper):
    """:class:`puma_bench.study.StudySweeper` under the name Hydra's plugin registry accepts."""
