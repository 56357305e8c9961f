"""The tracker interface: what a run tells a tracker (e.g. the rerun recording), and when.

The run (``puma_bench.run.run``) computes the per-generation statistics once and hands them to every
tracker; trackers never compute indicators or import a back end. The types are defined in
:mod:`puma_bench.problem.interfaces`.
"""

from __future__ import annotations

# the interface lives in the problem layer (the run, below the trackers, uses it); named here too
from puma_bench.problem.interfaces import GenerationStats, RunMeta, Tracker  # noqa: F401
