"""What every rerun recording of the suite shares: the application ids (one per layout: rerun keeps one
blueprint per application id, so each kind of recording gets its own), recording ids and names, the
settings of conf/tracking/rerun.yaml, the analytics opt-out and the check that a written .rrd is complete.
"""

from __future__ import annotations

import errno
import json
import os
import uuid
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from puma_bench.core.paths import load_group, to_plain
from puma_bench.core.settings import TRACKING

from .base import RunMeta

# The viewer keeps one blueprint per application id and applies the last one it received to every
# recording of that id (rerun issue 8287): with one id for all, a merged sweep drew its comparison
# with a run's layout. So each layout has its own id.
APPLICATION_ID = "puma_bench_run"              # a run's full recording (tracking.rerun_tracker)
LIGHT_APPLICATION_ID = "puma_bench_run_light"  # a run's light, progress-only recording
SWEEP_APPLICATION_ID = "puma_bench_sweep"      # a sweep's comparison (tracking.merge)
# A run's best solution (tracking.rerun_best): its own recording, because a view cannot choose its own
# timeline (rerun issue 6828) and the time panel is one per recording: the run opens on ``generation``,
# the best solution on ``sim_time``, each drawn on open
BEST_APPLICATION_ID = "puma_bench_best"
# A flush waits for the file writer; one that died (a full disk) never answers, and rerun only logs its
# error: past this wait the flush raises and the file's verification says why. A healthy flush of a
# run's recording (1-3 MB) takes milliseconds.
FLUSH_TIMEOUT_S = 30.0
_ID_NAMESPACE = uuid.UUID("5f0c2a55-6d1e-4c8e-9a5b-2b1e6f3d9c01")  # fixed: recording ids are reproducible

#: the settings and their defaults: conf/tracking/rerun.yaml (documented there; not repeated in code;
#: their types and ranges: settings.TRACKING["rerun"])
DEFAULTS: dict[str, Any] = load_group("tracking", "rerun")


# --------------------------------------------------------------------------- analytics


def analytics_config_path() -> Path:
    """Where rerun 0.41 keeps its analytics opt-out: ``$XDG_CONFIG_HOME/rerun/analytics.json``.

    (Rust ``directories::ProjectDirs::from("", "", "rerun")``; on Linux ``~/.config/rerun``.)
    """
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "rerun" / "analytics.json"


def disable_analytics() -> bool:
    """Turn rerun's anonymous usage analytics off for this user and every process started from here.

    rerun 0.41 has no ``RERUN_ANALYTICS=off`` variable: the native pipeline (``re_analytics``, in the
    SDK bindings and the ``rerun`` CLI/viewer) is disabled when the config file
    :func:`analytics_config_path` says ``"analytics_enabled": false`` -- exactly what
    ``rerun analytics disable`` writes -- unless ``FORCE_RERUN_ANALYTICS`` is truthy (then it is
    forced on), so that variable is removed from the environment too. The file is written atomically
    and only if it does not already disable analytics (an existing ``analytics_id`` is kept).
    Returns True if the file was changed. Never raises (analytics must not break a run).
    """
    os.environ.pop("FORCE_RERUN_ANALYTICS", None)
    path = analytics_config_path()
    try:
        config: dict[str, Any] = {}
        if path.is_file():
            try:
                config = json.loads(path.read_text())
            except (OSError, ValueError):
                config = {}
            if config.get("analytics_enabled") is False:
                return False
        data_home = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
        config = {
            "analytics_enabled": False,
            "analytics_id": str(config.get("analytics_id") or uuid.uuid4().hex),
            "metadata": config.get("metadata") or {},
            "config_file_path": str(path),
            "data_dir_path": str(config.get("data_dir_path") or Path(data_home) / "rerun" / "analytics"),
        }
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(config))
        os.replace(tmp, path)
        return True
    except OSError as exc:  # read-only home: say so once, carry on
        warnings.warn(f"could not disable rerun analytics in {path}: {exc}", stacklevel=2)
        return False


# --------------------------------------------------------------------------- settings


def check_settings(settings: Mapping | None, n_obj: int | None = None) -> dict[str, Any]:
    """The tracking settings completed and checked (ValueError naming the key); ``n_obj``: also check
    that the scatter's objectives exist (the app's validation passes it before anything runs)."""
    merged = {**DEFAULTS, **to_plain(settings)}
    if merged["name"] != "rerun":   # another tracker's settings (tracking=none has none of these keys)
        raise ValueError(f"tracking.name must be rerun for the rerun tracker, got {merged['name']!r}")
    out = TRACKING(merged, "tracking")
    sel = out["scatter_objectives"]
    if n_obj is not None and n_obj >= 3 and max(sel) > n_obj:
        raise ValueError(f"tracking.scatter_objectives must be 3 distinct objective numbers in 1..{n_obj}, "
                         f"got {sel!r}")
    return out


def close_stream(st) -> Exception | None:
    """Flush ``st`` (at most :data:`FLUSH_TIMEOUT_S`), then disconnect it, which finalises its file (footer)
    and closes it. Returns the error of a failed flush (a failed write surfaces as "File-writer thread shut
    down prematurely", or as the timeout) for the file's verification to explain; the disconnect is then
    not attempted (on a dead file writer it waits for ever)."""
    try:
        st.flush(timeout_sec=FLUSH_TIMEOUT_S)
        st.disconnect()
    except Exception as exc:  # noqa: BLE001 - the verification of the file says what went wrong
        return exc
    return None


def verify_recording(path: Path | str, recording_id: str | None = None) -> None:
    """Raise unless ``path`` is a complete .rrd (read to its end without a warning) holding
    ``recording_id``: OSError ENOSPC when the file system is full (the rerun sink only logs its write
    errors), RuntimeError otherwise."""
    from rerun.chunk import RrdReader

    path = Path(path)
    problem = None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            ids = [r.recording_id for r in RrdReader(path).recordings()]
        if recording_id is not None and recording_id not in ids:
            problem = f"recording {recording_id} missing"
    except Exception as exc:  # noqa: BLE001 - the reader's errors and warnings both mean "cut"
        problem = f"{exc.__class__.__name__}: {' '.join(str(exc).split())[:200]}"
    if problem is None:
        return
    try:
        st = os.statvfs(path.parent)
        full = st.f_bavail * st.f_frsize < (1 << 20)
    except OSError:
        full = False
    if full:
        raise OSError(errno.ENOSPC, "No space left on device", str(path))
    raise RuntimeError(f"{path}: incomplete recording ({problem})")


def recording_id_for(run_dir: Path | str, seed: int) -> str:
    """The recording id of a run: a UUID derived from the resolved run folder and the seed."""
    return str(uuid.uuid5(_ID_NAMESPACE, f"{Path(run_dir).resolve()}|{int(seed)}"))


def best_path(path: Path | str) -> Path:
    """The best solution's recording next to a run's: ``run.rrd`` -> ``run_best.rrd``."""
    path = Path(path)
    return path.with_name(f"{path.stem}_best{path.suffix}")


def best_of(run: Path) -> tuple[Path, ...]:
    """The best solution's recording of the run recorded in ``run`` (``run_best.rrd``), if the run's
    summary.json lists it among its files (a stale one from an earlier attempt is not the run's; whether
    the files match their checksums is the caller's check, ``results.run_status``)."""
    from puma_bench.run import results  # deferred: pandas and pyarrow (tests/test_layers.py)

    best = best_path(run)
    try:
        files = results.read_json(Path(run).parent / results.SUMMARY).get("files") or {}
    except (OSError, ValueError, AttributeError):
        return ()
    return (best,) if best.name in files and best.is_file() else ()


def best_recording_id(recording_id: str) -> str:
    """The best solution's recording id: the run's, marked (the two are told apart, and paired)."""
    return f"{recording_id}-best"


def recording_name_for(meta: RunMeta) -> str:
    return f"{meta.experiment} / {meta.algorithm} + {meta.operators} / seed {meta.seed}"



def is_light(settings: Mapping, job_number: int) -> bool:
    """Whether job ``job_number`` of a sweep (Hydra's ``hydra.job.num``, from 0) writes a light recording:
    jobs from ``full_recordings`` on do (null: none does). A single run is job 0."""
    full = check_settings(settings)["full_recordings"]
    return full is not None and int(job_number) >= full



DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"   # rerun's own default for connect / spawn


def open_sinks(stream, path: Path, settings: Mapping) -> str | None:
    """Point ``stream`` at the file ``path`` and, with ``tracking.live``, at a viewer too (rerun's own
    sinks: the file gets the same messages either way, so the run's files do not depend on it).
    Returns the URL a viewer can connect to (None without ``live``)."""
    import rerun as rr

    live, url = settings["live"], settings["url"] or DEFAULT_URL
    if live is False:
        stream.save(path)
        return None
    port = urlsplit(url).port or 9876
    if live == "serve":   # a server inside this process, stopped when the recording closes
        server = rr.GrpcServerSink(bind_ip="127.0.0.1", port=port)
        stream.set_sinks(rr.FileSink(path), server)
        return server.uri
    if live == "spawn":   # a native viewer listening on url's port (connect=False: the sinks below do)
        rr.spawn(port=port, connect=False, recording=stream)
    stream.set_sinks(rr.FileSink(path), rr.GrpcSink(url))
    return url
