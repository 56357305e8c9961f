"""Contract kits for plugins: the tests a back end or a tracker passes, as pytest base classes.

``class TestMine(BackendContract): backend_name = "mine"`` runs the back-end contract on an installed
back end (docs/backend.md); ``class TestMine(TrackerContract)`` with a ``make_tracker()`` runs the
tracker contract. The suite runs them on its own back ends (tests/optimise/test_backend_contract.py)
and tracker (tests/tracking/test_tracker_contract.py). The one layer that imports pytest; nothing in
the package imports this one.
"""

from .backend import BackendContract
from .tracker import TrackerContract

__all__ = ["BackendContract", "TrackerContract"]
