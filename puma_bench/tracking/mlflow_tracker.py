"""The MLflow record of one run (``tracking=mlflow``, the optional extra ``pip install -e '.[mlflow]'``).

One :class:`MlflowTracker` per run makes one MLflow run through :class:`mlflow.tracking.MlflowClient`
(no global ``mlflow.start_run`` state) in the store ``tracking.uri``: by default MLflow's own local
default, ``sqlite:///mlflow.db`` in the working directory (or ``$MLFLOW_TRACKING_URI`` if set), with
the artifacts under ``tracking.artifacts`` (``mlruns/<experiment>/<run id>/artifacts``), which is what
``mlflow ui`` opens when started in that folder. A store that exists is appended to; nothing in it is
deleted or rewritten.

=====================  ============================================================================
MLflow experiment      ``tracking.experiment``, or the run's ``experiment_name`` (smoke, compare, ...)
MLflow run             one per puma_bench run, named after its folder (``0_seed=0``; a single run: its
                       time stamp); in a sweep a child (``mlflow.parentRunId``) of one parent run per
                       sweep folder, named ``<experiment>/<sweep folder>`` (``tracking.nested``)
params                 the resolved config flattened (``seed``, ``pop_size``, ``operators.mutation.range``,
                       ...; lists as JSON); without a config text, the run's identity (seed, pop_size, ...)
metrics (step =        ``hv``, ``archive_hv``, ``archive_size``, ``diverged``, ``evaluations``, ``wall_time``
generation)            (the rerun recording's ``progress/*``), ``min/<objective>``, ``median/<objective>``
tags                   ``puma_bench.run_dir``, ``puma_bench.sweep`` (a sweep's folder), algorithm,
                       operators, backend, scenario, robot, ``puma_bench.status`` (complete at the end)
artifacts              once the run folder is written: summary.json, the tables it lists, ``.hydra/``
=====================  ============================================================================

Metrics are buffered and sent with one ``log_batch`` every ``flush_every`` generations and at the end.
On a local SQLite store, creating the database, the experiment and a sweep's parent run happens under
an exclusive lock on the database's folder, so that a sweep's parallel jobs make each once.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import importlib.util
import json
import os
import re
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from puma_bench.core import flat
from puma_bench.core.paths import load_group, to_plain
from puma_bench.core.settings import TRACKING, ConfigError

from .base import GenerationStats, RunMeta

#: the settings and their defaults: conf/tracking/mlflow.yaml (documented there; types: settings.TRACKING)
DEFAULTS: dict[str, Any] = load_group("tracking", "mlflow")
DEFAULT_URI = "sqlite:///mlflow.db"   # MLflow's own default store since 3.7 (what `mlflow ui` opens)
INSTALL = "pip install -e '.[mlflow]'"
#: URI schemes MLflow 3 tracks to (its file store is refused unless MLFLOW_ALLOW_FILE_STORE is set)
SCHEMES = ("sqlite", "postgresql", "mysql", "mssql", "http", "https", "databricks")
_DATABASES = ("sqlite", "postgresql", "mysql", "mssql")   # the client writes the artifacts itself
_BATCH = 1000           # MLflow's log_batch limit (metrics + params + tags per call; params <= 100)
_PARAM_MAX = 6000       # MLflow 3's longest param value
_STATUS_FINISHED, _STATUS_FAILED = "FINISHED", "FAILED"


# --------------------------------------------------------------------------- settings


def mlflow_installed() -> bool:
    return importlib.util.find_spec("mlflow") is not None


def check_settings(settings: Mapping | None) -> dict[str, Any]:
    """The tracking settings completed and checked (ConfigError naming the key), MLflow installed."""
    merged = {**DEFAULTS, **to_plain(settings)}
    if merged["name"] != "mlflow":
        raise ConfigError(f"tracking.name must be mlflow for the MLflow tracker, got {merged['name']!r}")
    out = TRACKING(merged, "tracking")
    uri = out["uri"]
    if uri is not None and scheme(uri) not in SCHEMES:
        raise ConfigError(f"tracking.uri must be an MLflow tracking URI ({', '.join(s + '://' for s in SCHEMES)}"
                          f"...) or null ($MLFLOW_TRACKING_URI, else {DEFAULT_URI}), got {uri!r}")
    if out["enabled"] and not mlflow_installed():
        raise ConfigError(f"tracking=mlflow needs MLflow, which is not installed: {INSTALL}")
    return out


def scheme(uri: str) -> str:
    return uri.split(":", 1)[0].split("+", 1)[0].lower() if ":" in uri else ""


def resolve_uri(settings: Mapping) -> str:
    """The store's URI: ``tracking.uri``, else ``$MLFLOW_TRACKING_URI``, else the local SQLite default."""
    return settings["uri"] or os.environ.get("MLFLOW_TRACKING_URI") or DEFAULT_URI


def sqlite_path(uri: str) -> Path | None:
    """The database file of a ``sqlite:///`` URI (relative to the working directory, or ``sqlite:////abs``)."""
    m = re.match(r"^sqlite:///(?P<path>[^?]+)", uri)
    return None if m is None or m["path"] == ":memory:" else Path(m["path"])


@contextlib.contextmanager
def store_lock(uri: str):
    """An exclusive lock on a local SQLite store's folder (flock on the folder itself: no file is
    written), so that the parallel jobs of a sweep create the database, the experiment and the parent
    run once; a server or another database orders its own writes (no lock).

    Not ``filelock``: it locks a lock file that it creates, where this flocks the store's folder itself so
    that nothing but MLflow's own files is written into the user's store; the kernel drops the lock when a
    job dies, even by SIGKILL (filelock's Unix lock is the same ``fcntl.flock``; checked against 4.6.1)."""
    path = sqlite_path(uri)
    if path is None:
        yield
        return
    folder = path.resolve().parent
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)   # releases the lock


def flatten(cfg: Any) -> dict[str, str]:
    """A nested config as MLflow params (:func:`puma_bench.core.flat.flatten`): ``{"operators.mutation.range":
    "0.05", ...}``; lists, booleans and null as JSON (``[1, 2]``, ``true``, ``null``), values cut at MLflow's
    6,000 characters."""
    out = {}
    for key, v in flat.flatten(cfg).items():
        text = v if isinstance(v, str) else json.dumps(v) if isinstance(v, (list, bool, type(None))) else str(v)
        out[key] = text if len(text) <= _PARAM_MAX else text[: _PARAM_MAX - 3] + "..."
    return out


def run_params(meta: RunMeta) -> dict[str, str]:
    """The run's params: its resolved config flattened, else (no config text) its identity."""
    cfg = yaml.safe_load(meta.config_yaml) if meta.config_yaml else None
    if isinstance(cfg, Mapping) and cfg:
        return flatten(cfg)
    return flatten({"experiment_name": meta.experiment, "algorithm": meta.algorithm, "operators": meta.operators,
                    "backend": meta.backend, "seed": int(meta.seed), "scenario": meta.scenario, "robot": meta.robot,
                    "pop_size": int(meta.pop_size), "n_gen": int(meta.n_gen)})


def sweep_id(sweep: Path | str) -> str:
    """A sweep's tag value: a digest of its resolved folder (a filter needs no quoting of the path)."""
    return hashlib.sha1(str(Path(sweep).resolve()).encode()).hexdigest()[:16]


def artifact_folder(settings: Mapping, experiment: str) -> str | None:
    """Where a new experiment's artifacts go: ``<tracking.artifacts>/<experiment>`` for a database store
    (absolute), None (the server's choice) for a tracking server."""
    if scheme(resolve_uri(settings)) not in _DATABASES:
        return None
    return str((Path(settings["artifacts"]) / re.sub(r"[^\w.-]", "_", experiment)).resolve())


# --------------------------------------------------------------------------- the tracker


class MlflowTracker:
    """Records a run in an MLflow store (see the module doc). Implements ``tracking.base.Tracker``, and
    :meth:`run_written` (the run's files as artifacts once written).

    ``sweep``: the sweep folder of a multirun job (its runs are grouped under one parent run)."""

    path = None   # no file in the run folder

    def __init__(self, settings: Mapping | None = None, *, sweep: Path | str | None = None):
        self.settings = check_settings(settings)
        self.sweep = None if sweep is None else Path(sweep)
        self.uri: str | None = None
        self.client = None
        self.experiment_id: str | None = None
        self.run_id: str | None = None
        self.parent_run_id: str | None = None
        self._meta: RunMeta | None = None
        self._metrics: list = []
        self._finished = False
        self._closed = False

    # -- start ----------------------------------------------------------------------------
    def start(self, meta: RunMeta) -> None:
        os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")   # nothing sent anywhere (before the import)
        from mlflow.tracking import MlflowClient

        s, self._meta = self.settings, meta
        self.uri = resolve_uri(s)
        name = s["experiment"] or meta.experiment
        run_dir = Path(meta.run_dir).resolve()
        tags = {"puma_bench.run_dir": str(run_dir), "puma_bench.experiment": meta.experiment,
                "puma_bench.algorithm": meta.algorithm, "puma_bench.operators": meta.operators,
                "puma_bench.backend": meta.backend, "puma_bench.scenario": meta.scenario,
                "puma_bench.robot": meta.robot, "puma_bench.status": "running"}
        with store_lock(self.uri):
            self.client = MlflowClient(tracking_uri=self.uri)   # creates a new SQLite store's tables
            self.experiment_id = self._experiment(name)
            if self.sweep is not None:
                tags |= {"puma_bench.sweep": str(self.sweep.resolve()), "puma_bench.sweep_id": sweep_id(self.sweep)}
                if s["nested"]:
                    self.parent_run_id = self._parent_run(name)
                    tags["mlflow.parentRunId"] = self.parent_run_id
        run = self.client.create_run(self.experiment_id, run_name=run_dir.name, tags=tags)
        self.run_id = run.info.run_id
        self._send(params=run_params(meta))

    def _experiment(self, name: str) -> str:
        from mlflow.exceptions import MlflowException

        found = self.client.get_experiment_by_name(name)
        if found is not None:
            if found.lifecycle_stage != "active":
                raise ConfigError(f"tracking.experiment: the MLflow experiment {name!r} is deleted in {self.uri}; "
                                  "restore it (mlflow experiments restore) or name another")
            return found.experiment_id
        try:
            return self.client.create_experiment(name, artifact_location=artifact_folder(self.settings, name),
                                                 tags={"puma_bench.experiment": name})
        except MlflowException:   # made meanwhile by another job (a server: no lock)
            found = self.client.get_experiment_by_name(name)
            if found is None:
                raise
            return found.experiment_id

    def _parent_run(self, name: str) -> str:
        """The sweep's parent run: found by its tag, else made (finished at once: it only groups)."""
        sid = sweep_id(self.sweep)
        found = self.client.search_runs(
            [self.experiment_id], filter_string=f"tags.`puma_bench.sweep_id` = '{sid}' and "
                                                "tags.`puma_bench.role` = 'sweep'", max_results=1)
        if found:
            return found[0].info.run_id
        sweep = self.sweep.resolve()
        run = self.client.create_run(self.experiment_id, run_name=f"{name}/{sweep.name}", tags={
            "puma_bench.role": "sweep", "puma_bench.sweep_id": sid, "puma_bench.sweep": str(sweep)})
        self.client.set_terminated(run.info.run_id, _STATUS_FINISHED)
        return run.info.run_id

    # -- per generation -----------------------------------------------------------------------
    def log_generation(self, gen, stats: GenerationStats) -> None:
        if self.run_id is None:
            raise RuntimeError("MlflowTracker.log_generation before start()")
        from mlflow.entities import Metric

        g, now = int(stats.generation), int(time.time() * 1000)
        values = {"hv": stats.hv, "archive_hv": stats.archive_hv, "archive_size": stats.archive_size,
                  "diverged": stats.n_diverged, "evaluations": stats.n_evals, "wall_time": stats.wall_time}
        for name, lo, med in zip(self._meta.objective_names, stats.f_min, stats.f_median):
            values[f"min/{name}"], values[f"median/{name}"] = lo, med
        self._metrics += [Metric(k, float(v), now, g) for k, v in values.items()]
        if len(self._metrics) >= self.settings["flush_every"] * len(values):
            self._flush()

    def _flush(self) -> None:
        metrics, self._metrics = self._metrics, []
        self._send(metrics=metrics)

    def _send(self, *, metrics=(), params: Mapping[str, str] | None = None, tags: Mapping[str, str] | None = None):
        """Everything in ``log_batch`` calls within MLflow's limits (1,000 entities, 100 params, 100 tags)."""
        from mlflow.entities import Param, RunTag

        for i in range(0, len(metrics), _BATCH):
            self.client.log_batch(self.run_id, metrics=list(metrics[i : i + _BATCH]))
        items = list((params or {}).items())
        for i in range(0, len(items), 100):
            self.client.log_batch(self.run_id, params=[Param(k, v) for k, v in items[i : i + 100]])
        if tags:
            self.client.log_batch(self.run_id, tags=[RunTag(k, v) for k, v in tags.items()])

    # -- finish, close ---------------------------------------------------------------------------
    def finish(self, result, best_gains, sim, scenario) -> None:
        if self.run_id is None:
            raise RuntimeError("MlflowTracker.finish before start()")
        self._flush()
        self._finished = True

    def close(self) -> None:
        """Send what is buffered and end the MLflow run: FINISHED after :meth:`finish`, FAILED otherwise
        (the run stopped). Idempotent; before start, nothing."""
        if self._closed:
            return
        self._closed = True
        if self.run_id is None:
            return
        try:
            self._flush()
            if not self._finished:
                self._send(tags={"puma_bench.status": "incomplete"})
        finally:
            self.client.set_terminated(self.run_id, _STATUS_FINISHED if self._finished else _STATUS_FAILED)

    def run_written(self, run_dir: Path, summary: Mapping[str, Any]) -> None:
        """The run folder is complete (summary.json written, after :meth:`close`): its summary, tables and
        ``.hydra/`` as the run's artifacts, and ``puma_bench.status`` complete. A failed upload is a warning:
        the run itself is complete."""
        if self.run_id is None:
            return
        run_dir = Path(run_dir)
        try:
            if self.settings["log_files"]:   # the files summary.json lists (the returned summary has no list)
                written = json.loads((run_dir / "summary.json").read_text()).get("files") or {}
                for name in ["summary.json", *sorted(written)]:
                    if (run_dir / name).is_file():
                        self.client.log_artifact(self.run_id, str(run_dir / name))
                if (run_dir / ".hydra").is_dir():
                    self.client.log_artifacts(self.run_id, str(run_dir / ".hydra"), ".hydra")
            self._send(tags={"puma_bench.status": "complete"})
        except Exception as exc:  # noqa: BLE001 - the store's errors (disk full, server gone): the run stands
            warnings.warn(f"MLflow run {self.run_id}: the run folder's files were not recorded: {exc}", stacklevel=2)

    def __enter__(self) -> MlflowTracker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
