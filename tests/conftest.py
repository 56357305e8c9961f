"""The suite runs on two pytest-xdist workers, one test module per worker at a time (``addopts`` in
pyproject.toml: ``-n 2 --dist loadfile``): many tests wait on a subprocess, a Slurm queue or a browser
while the other worker computes. Modules are handed out in collection order (``--no-loadscope-reorder``),
so the longest are collected first and the two workers end together (longest-processing-time first);
a module's own tests keep their order, and its module-scoped fixtures (the Slurm cluster, the browser)
are built once. ``-n 0`` runs every test in this process instead (a debugger, ``-x`` on one test)."""

from __future__ import annotations

# The longest modules, longest first (the sum of each module's `--durations=0` times in a CI run); the rest follow in
# their usual order. A module missing here only runs later; a name that no longer exists is ignored.
LONGEST_FIRST = (
    "tests/run/test_reliability.py",
    "tests/app/test_app.py",
    "tests/app/test_slurm.py",
    "tests/checks/test_validity.py",
    "tests/report/test_report_study.py",
    "tests/app/test_side_effects.py",
    "tests/report/test_report_manifest.py",
    "tests/app/test_lockstep_sweep.py",
    "tests/tracking/test_browser.py",
    "tests/run/test_verify.py",
    "tests/report/test_report.py",
    "tests/app/test_runs.py",
    "tests/tracking/test_mlflow.py",
    "tests/report/test_report_suite.py",
    "tests/core/test_threads.py",
    "tests/app/test_hydra_idioms.py",
)


def pytest_collection_modifyitems(session, config, items) -> None:
    rank = {path: i for i, path in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::", 1)[0], len(rank)))   # a stable sort
