"""The tracker contract (puma_bench.testing.TrackerContract) for the rerun tracker, full and light:
called in order on a tiny real run, leaves its arguments and the run's tables alone, close()
idempotent (before start, after finish, after a failed run), nothing written outside the run folder.
What the recording holds: tests/tracking/test_rerun.py."""

import pytest

from puma_bench.testing import TrackerContract
from puma_bench.tracking.rerun_tracker import RerunTracker

pytest.importorskip("rerun")


class TestRerunTracker(TrackerContract):
    def make_tracker(self):
        return RerunTracker({})


class TestLightRerunTracker(TrackerContract):
    def make_tracker(self):
        return RerunTracker({}, light=True)
