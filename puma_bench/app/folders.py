"""Who owns an output folder: a run folder belongs to one run, a sweep folder to one sweep at a time.

- A run or sweep starts only in a folder that is new, empty, or its own resumable output (a run
  folder: Hydra's ``.hydra/`` plus only the suite's own file names; a sweep folder: Hydra's
  ``multirun.yaml``). Anything else is refused with one line before anything is written.
- A time-stamped folder (the default ``${now:...}``) is created exclusively; when another run made the
  same name in the same second, the next free ``<name>_1``, ``<name>_2``, ... is taken instead.
- :class:`FolderLock` (:mod:`puma_bench.run.folder_lock`, shared with the recorder) is an OS lock
  (``fcntl.flock``) on ``<folder>/.puma_bench.lock``, released by the kernel when the holder exits, even by
  ``kill -9``; the file holds the holder's pid and host.
"""

from __future__ import annotations

from pathlib import Path

from puma_bench.core import schema
from puma_bench.run.folder_lock import LOCK, FolderError, FolderLock
from puma_bench.run.results import TMP_SUFFIX
from puma_bench.tracking.rerun_setup import best_path

#: a job's log file (conf/hydra/job_logging/puma_bench.yaml: Hydra's ``<hydra.job.name>.log``, conf/config.yaml)
JOB_LOG = "puma_bench.log"
_RUN_OWN = {".hydra", LOCK, JOB_LOG, *schema.TABLES, schema.SUMMARY, schema.ERROR}
_SWEEP_MARK = "multirun.yaml"
#: the sweep's call (overrides, config files' digest), written when it claims its folder (app.preflight)
CALL = ".sweep_call.json"


def foreign_entries(folder: Path, kind: str, recording: str = "run.rrd") -> list[str]:
    """Names in ``folder`` that show it is not the suite's own ``kind`` ("run" or "sweep") output."""
    folder = Path(folder)
    names = sorted(p.name for p in folder.iterdir() if p.name not in (LOCK, CALL) and not p.name.endswith(TMP_SUFFIX))
    if not names:
        return []
    if kind == "sweep":
        return [] if _SWEEP_MARK in names else names
    own = _RUN_OWN | {recording, best_path(recording).name}
    foreign = [n for n in names if n not in own and not n.endswith(TMP_SUFFIX)]
    if ".hydra" not in names:
        return foreign or names
    return foreign


def check_target(folder: Path, kind: str, key: str, recording: str = "run.rrd") -> None:
    """FolderError unless ``folder`` is absent, empty, or the suite's own ``kind`` output."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise FolderError(f"{key}={folder} is a file, not a folder; choose a new or empty folder")
    if not folder.is_dir():
        return
    foreign = foreign_entries(folder, kind, recording)
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise FolderError(f"{key}={folder} is not empty and not a puma_bench {kind} folder (holds {shown}); "
                          "choose a new or empty folder")


def create_unique(folder: Path) -> Path:
    """Create ``folder`` exclusively, or the first free ``<folder>_<k>``; the created path."""
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    for k in range(10_000):
        cand = folder if k == 0 else folder.with_name(f"{folder.name}_{k}")
        try:
            cand.mkdir()
            return cand
        except FileExistsError:
            continue
    raise FolderError(f"no free folder name next to {folder}")


__all__ = ["CALL", "JOB_LOG", "LOCK", "FolderError", "FolderLock", "check_target", "create_unique", "foreign_entries"]
