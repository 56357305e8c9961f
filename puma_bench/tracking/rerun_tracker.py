"""The rerun recording of one run: ``run.rrd`` in the run folder.

One :class:`RerunTracker` per run writes one recording (application id ``puma_bench``, an explicit
recording id derived from the run folder and seed) through its own :class:`rerun.RecordingStream`
into a temporary file next to ``run.rrd``; :meth:`RerunTracker.close` finalises the file and renames
it, so ``run.rrd`` is either absent or complete. No viewer is spawned and nothing goes to the network.

What the recording holds (entity paths; timelines ``generation`` and ``evaluations`` for the run,
``sim_time`` in seconds for the final simulation):

========================================  ===============================================================
``run/config``                            resolved config (TextDocument, markdown/yaml), static
``run/summary``                           best compromise, budget, times (TextDocument), static, at finish
``progress/{hv,archive_hv}``              HV of the population / of the archive (normalised)
``progress/{evaluations,diverged}``       evaluations so far, diverged evaluations in the generation
``progress/{archive_size,wall_time}``     archive size, s since start
``objectives/<name>``                     [min, median] of objective ``name`` over the population
``objectives_relative/{min,median}/<n>``  the same divided by its value in the first logged generation
``population/objectives``                 Points3D of three objectives (``scatter_objectives``), colour by
                                          rank, each divided by its largest value in that generation
``population/axes``                       unit axes labelled "objective / scale" per generation
``population/bounds``                     the unit cube every scatter point lies in (static)
``best/gains/{kp,kd}``                    BarChart of the best compromise's gains (x = 1..n, n+1..2n)
``best/objectives``                       BarChart of the best compromise's objectives
``sim/angle/joint<j>``                    [desired, actual] joint angle, rad (paper Figs 21-32)
``sim/velocity/joint<j>``                 [desired, actual] joint velocity, rad/s
``sim/abs_error``                         |q_des - q| per joint, rad (Fig. 34)
``sim/iae``                               IAE per joint: the objectives, worst over the plant variants (BarChart;
                                          Fig. 33)
``sim/iae_cumulative``                    running IAE sum per joint of the shown trajectory (the first variant), rad
``sim/torque/joint<j>``                   [applied, +limit, -limit] torque, N m
``robot/links``, ``robot/joints``         the chain as line strips through the joint origins, joint points
``robot/frames/<frame>``                  Transform3D (+ axes) of every body / operational frame
``robot/end_effector/{desired,actual}``   end-effector paths (static strips) and current point
``robot/final_pose``                      the chain at the last sample (static: shown on every timeline)
========================================  ===============================================================

Scalars are buffered and sent with ``send_columns`` every ``flush_every`` generations and at finish;
the simulation is sent in one ``send_columns`` per entity.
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

import numpy as np
import pinocchio as pin

from puma_bench.core.paths import load_group, to_plain
from puma_bench.core.settings import TRACKING

from .base import GenerationStats, RunMeta

APPLICATION_ID = "puma_bench"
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


def recording_name_for(meta: RunMeta) -> str:
    return f"{meta.experiment} / {meta.algorithm} + {meta.operators} / seed {meta.seed}"


# --------------------------------------------------------------------------- colours

_JOINT_COLORS = np.array(
    [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75],
     [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207]], dtype=np.uint8,
)
_DESIRED, _ACTUAL = [150, 150, 150], [31, 119, 180]


def joint_color(j: int) -> list[int]:
    return _JOINT_COLORS[j % len(_JOINT_COLORS)].tolist()


def rank_colors(rank: np.ndarray) -> np.ndarray:
    """(N,) non-dominated ranks -> (N, 3) uint8: first front orange-red, later fronts blue -> grey."""
    rank = np.asarray(rank, dtype=float)
    s = np.clip((rank - 1.0) / 8.0, 0.0, 1.0)[:, None]  # rank 1 .. 9+
    far = np.array([210.0, 210.0, 210.0])
    near = np.array([40.0, 110.0, 220.0])
    colors = near * (1 - s) + far * s
    colors[rank == 0] = [240, 70, 20]
    return colors.astype(np.uint8)


def scatter_scale(pos: np.ndarray) -> np.ndarray:
    """(N, 3) objective values -> (3,) the divisor per axis that puts every point in [0, 1]: the
    largest finite positive value on that axis (1 where there is none)."""
    pos = np.asarray(pos, dtype=float)
    if not len(pos):
        return np.ones(3)
    top = np.max(np.where(np.isfinite(pos), pos, -np.inf), axis=0)
    return np.where(np.isfinite(top) & (top > 0), top, 1.0)


# --------------------------------------------------------------------------- kinematics


def chain_geometry(model, q: np.ndarray, *, end_effector: str | None = "flange") -> dict[str, Any]:
    """Forward kinematics of a pinocchio model along a joint trajectory, for drawing.

    q: (K, nq). Returns ``links`` (K, L, 3, 3): one 3-point polyline per link (parent joint origin,
    corner along the parent's z, child origin; for any kinematic tree), ``frames`` {name: (K, 4, 4)}
    for every BODY and OP_FRAME frame, ``ee`` (K, 3) the end-effector frame's position (the frame
    named ``end_effector``, else the last frame).
    """
    data = model.createData()
    q = np.atleast_2d(np.asarray(q, dtype=float))
    K = len(q)
    frame_ids = [
        i for i, f in enumerate(model.frames) if f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    ]
    ee_id = model.getFrameId(end_effector) if end_effector and model.existFrame(end_effector) else len(model.frames) - 1
    # link polylines: each joint from its parent; each operational frame from its joint
    pieces = [(model.parents[i], ("joint", i), model.jointPlacements[i]) for i in range(1, model.njoints)]
    pieces += [
        (model.frames[i].parentJoint, ("frame", i), model.frames[i].placement)
        for i in frame_ids if model.frames[i].type == pin.FrameType.OP_FRAME
    ]
    links = np.empty((K, len(pieces), 3, 3))
    frames = {model.frames[i].name: np.empty((K, 4, 4)) for i in frame_ids}
    ee = np.empty((K, 3))
    for k in range(K):
        pin.forwardKinematics(model, data, q[k])
        pin.updateFramePlacements(model, data)
        for p, (parent, (kind, idx), placement) in enumerate(pieces):
            o = data.oMi[parent]
            end = data.oMi[idx].translation if kind == "joint" else data.oMf[idx].translation
            corner = o.translation + o.rotation[:, 2] * placement.translation[2]
            links[k, p] = (o.translation, corner, end)
        for i in frame_ids:
            frames[model.frames[i].name][k] = data.oMf[i].homogeneous
        ee[k] = data.oMf[ee_id].translation
    return {"links": links, "frames": frames, "ee": ee}


def _quaternions_xyzw(R: np.ndarray) -> np.ndarray:
    """(K, 3, 3) rotation matrices -> (K, 4) unit quaternions, x y z w."""
    return np.array([pin.Quaternion(r).coeffs() for r in R])


# --------------------------------------------------------------------------- the tracker


def is_light(settings: Mapping, job_number: int) -> bool:
    """Whether job ``job_number`` of a sweep (Hydra's ``hydra.job.num``, from 0) writes a light recording:
    jobs from ``full_recordings`` on do (null: none does). A single run is job 0."""
    full = check_settings(settings)["full_recordings"]
    return full is not None and int(job_number) >= full


class RerunTracker:
    """Writes a run's rerun recording (see the module doc). Implements ``tracking.base.Tracker``.

    ``light=True``: a progress-only recording (``run/*`` and ``progress/*``: HV, archive HV, counts,
    wall time, sent once at the end), 0.1 MB against the full one's 1.3 MB at 100 x 100; a big sweep writes
    these for the jobs from ``tracking.full_recordings`` on (:func:`is_light`)."""

    def __init__(self, settings: Mapping | None = None, *, light: bool = False):
        self.settings = check_settings(settings)
        self.light = bool(light)
        self.path: Path | None = None          # the final run.rrd
        self.tmp_path: Path | None = None      # written until close()
        self.recording_id: str | None = None
        self._stream = None
        self._meta: RunMeta | None = None
        self._rows: list[tuple] = []
        self._pop: list[tuple] = []
        self._finished = False
        self._closed = False
        self._last_gen: int | None = None
        self._scale: np.ndarray | None = None   # the first logged scatter scale (see _flush_generations)
        self._f0: tuple | None = None            # generation 0's (min, median) per objective

    # -- start ----------------------------------------------------------------------------
    def start(self, meta: RunMeta) -> None:
        import rerun as rr

        disable_analytics()  # the app does it at import; again here for direct users (cheap, idempotent)
        s = self.settings
        self._meta = meta
        run_dir = Path(meta.run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        self.path = run_dir / s["file"]
        from puma_bench.run.results import tmp_path

        self.tmp_path = tmp_path(self.path)   # a name only this process makes (never a user's file)
        self.recording_id = recording_id_for(run_dir, meta.seed) if s["deterministic_id"] else str(uuid.uuid4())
        self._n_obj = len(meta.objective_names)
        self._n_joints = len(meta.variable_names) // 2 or self._n_obj  # gains are [kp.., kd..]
        if self._n_obj < 1:
            raise ValueError("RunMeta.objective_names is empty")
        sel = s["scatter_objectives"]
        if self._n_obj >= 3 and max(sel) > self._n_obj:
            raise ValueError(f"tracking.scatter_objectives {sel} out of range for {self._n_obj} objectives")
        self._scatter = [j - 1 for j in sel] if self._n_obj >= 3 else list(range(self._n_obj))

        stream = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id, send_properties=True)
        stream.save(self.tmp_path)
        stream.set_log_tick_enabled(False)  # only our timelines: generation, evaluations, sim_time
        stream.set_log_time_enabled(False)
        self._stream = stream
        stream.send_recording_name(recording_name_for(meta))
        stream.send_property(
            "run",
            rr.AnyValues(
                experiment=meta.experiment, algorithm=meta.algorithm, operators=meta.operators,
                backend=meta.backend, seed=int(meta.seed), scenario=meta.scenario, robot=meta.robot,
                pop_size=int(meta.pop_size), n_gen=int(meta.n_gen), run_dir=str(run_dir),
            ),
        )
        stream.log(
            "run/config",
            rr.TextDocument(f"# {recording_name_for(meta)}\n\n```yaml\n{meta.config_yaml}\n```\n",
                            media_type=rr.MediaType.MARKDOWN),
            static=True,
        )
        if self.light:
            self._log_styles()
            stream.send_blueprint(light_blueprint(), make_active=True, make_default=True)
            return
        stream.log("population", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log_styles()
        stream.send_blueprint(self.blueprint(), make_active=True, make_default=True)

    def _log_styles(self) -> None:
        import rerun as rr

        st, meta = self._stream, self._meta
        for path, name, color in (
            ("progress/hv", "HV (population)", [240, 70, 20]),
            ("progress/archive_hv", "HV (archive)", [40, 110, 220]),
            ("progress/evaluations", "evaluations", [44, 160, 44]),
            ("progress/diverged", "diverged", [214, 39, 40]),
            ("progress/archive_size", "archive size", [148, 103, 189]),
            ("progress/wall_time", "wall time, s", [127, 127, 127]),
        ):
            st.log(path, rr.SeriesLines(names=name, colors=color), static=True)
        if self.light:
            return
        for j, name in enumerate(meta.objective_names):
            st.log(f"objectives/{name}", rr.SeriesLines(names=[f"{name} min", f"{name} median"],
                                                        colors=[joint_color(j), _DESIRED]), static=True)
        for j, name in enumerate(meta.objective_names):
            for stat in ("min", "median"):
                st.log(f"objectives_relative/{stat}/{name}", rr.SeriesLines(names=name, colors=joint_color(j)),
                       static=True)
        n = self._n_joints
        for j in range(n):
            base = f"joint{j + 1}"
            st.log(f"sim/angle/{base}", rr.SeriesLines(names=[f"q{j + 1} desired", f"q{j + 1}"],
                                                       colors=[_DESIRED, _ACTUAL]), static=True)
            st.log(f"sim/velocity/{base}", rr.SeriesLines(names=[f"qd{j + 1} desired", f"qd{j + 1}"],
                                                          colors=[_DESIRED, _ACTUAL]), static=True)
            st.log(f"sim/torque/{base}", rr.SeriesLines(
                names=[f"tau{j + 1}", "+limit", "-limit"], colors=[_ACTUAL, [214, 39, 40], [214, 39, 40]],
                interpolation_mode=rr.components.InterpolationMode.StepAfter), static=True)
        joint_names = [f"joint{j + 1}" for j in range(n)]
        colors = [joint_color(j) for j in range(n)]
        st.log("sim/abs_error", rr.SeriesLines(names=joint_names, colors=colors), static=True)
        st.log("sim/iae_cumulative", rr.SeriesLines(names=joint_names, colors=colors), static=True)

    # -- the blueprint -----------------------------------------------------------------------
    def blueprint(self, *, active_tab: int = 0):
        """The layout the recording opens in (see :func:`make_blueprint`)."""
        return make_blueprint(self._meta.objective_names, self._n_joints,
                              [self._meta.objective_names[j] for j in self._scatter], active_tab=active_tab)

    # -- per generation -----------------------------------------------------------------------
    def log_generation(self, gen, stats: GenerationStats) -> None:
        if self._stream is None:
            raise RuntimeError("RerunTracker.log_generation before start()")
        g = int(stats.generation)
        b = int(stats.best)
        self._rows.append((
            g, int(stats.n_evals), float(stats.hv), float(stats.archive_hv), int(stats.archive_size),
            int(stats.n_diverged), float(stats.wall_time),
            np.array(stats.f_min, dtype=float), np.array(stats.f_median, dtype=float),
            np.array(gen.X[b], dtype=float), np.array(gen.F[b], dtype=float),
        ))
        if not self.light and (g % self.settings["population_every"] == 0 or (self._meta and g >= self._meta.n_gen)):
            self._buffer_population(gen, stats)
        self._last_gen = g
        if not self.light and len(self._rows) >= self.settings["flush_every"]:   # light: one send at the end
            self._flush_generations()

    def _buffer_population(self, gen, stats: GenerationStats) -> None:
        ok = ~np.asarray(gen.diverged, dtype=bool)  # diverged rows carry the penalty: off the scale
        F = np.asarray(gen.F, dtype=float)[ok]
        pos = F[:, self._scatter] if F.shape[1] >= 3 else np.c_[F, np.zeros((len(F), 3 - F.shape[1]))]
        rank = np.asarray(stats.rank)[ok]
        self._pop.append((int(stats.generation), int(stats.n_evals), pos, rank))

    def _flush_generations(self) -> None:
        import rerun as rr

        st = self._stream
        if self._rows:
            rows, self._rows = self._rows, []
            gens = np.array([r[0] for r in rows])
            idx = [rr.TimeColumn("generation", sequence=gens),
                   rr.TimeColumn("evaluations", sequence=np.array([r[1] for r in rows]))]
            for path, col in (("progress/hv", 2), ("progress/archive_hv", 3), ("progress/archive_size", 4),
                              ("progress/diverged", 5), ("progress/wall_time", 6), ("progress/evaluations", 1)):
                st.send_columns(path, indexes=idx, columns=rr.Scalars.columns(
                    scalars=np.array([r[col] for r in rows], dtype=float)))
            if self.light:
                return
            fmin = np.stack([r[7] for r in rows])
            fmed = np.stack([r[8] for r in rows])
            if self._f0 is None:
                self._f0 = tuple(np.where(np.isfinite(v) & (v > 0), v, 1.0) for v in (fmin[0], fmed[0]))
            for j, name in enumerate(self._meta.objective_names):
                st.send_columns(f"objectives/{name}", indexes=idx,
                                columns=rr.Scalars.columns(scalars=np.c_[fmin[:, j], fmed[:, j]]))
                # relative to the first logged generation: all objectives start at 1 and share one axis
                for stat, vals, ref in (("min", fmin, self._f0[0]), ("median", fmed, self._f0[1])):
                    st.send_columns(f"objectives_relative/{stat}/{name}", indexes=idx,
                                    columns=rr.Scalars.columns(scalars=vals[:, j] / ref[j]))
            n = self._n_joints
            gains, objs = np.stack([r[9] for r in rows]), np.stack([r[10] for r in rows])
            for path, values, x, color in (
                ("best/gains/kp", gains[:, :n], np.arange(1, n + 1), [40, 110, 220]),
                ("best/gains/kd", gains[:, n:], np.arange(n + 1, 2 * n + 1), [44, 160, 44]),
                ("best/objectives", objs, np.arange(1, objs.shape[1] + 1), [240, 70, 20]),
            ):
                try:
                    st.send_columns(path, indexes=idx, columns=bar_chart_columns(values, abscissa=x, color=color))
                except Exception:  # pragma: no cover - arrow layout changed: one log per row instead
                    for r, v in zip(rows, values):
                        st.set_time("generation", sequence=r[0])
                        st.set_time("evaluations", sequence=r[1])
                        st.log(path, rr.BarChart(v, abscissa=x, color=color))
                    st.reset_time()
        if self._pop:
            pop, self._pop = self._pop, []
            # each generation's points divided by that generation's largest value per axis: the
            # population stays inside the unit cube the camera looks at however far it moves (a fixed
            # scale from the first generation lost 90 % of the points); the axis labels say the scale
            scales = [scatter_scale(p[2]) for p in pop]
            idx = [rr.TimeColumn("generation", sequence=[p[0] for p in pop]),
                   rr.TimeColumn("evaluations", sequence=[p[1] for p in pop])]
            lengths = [len(p[2]) for p in pop]
            ranks = np.concatenate([p[3] for p in pop]) if pop else np.zeros(0)
            st.send_columns(
                "population/objectives", indexes=idx,
                columns=rr.Points3D.columns(
                    positions=np.concatenate([p[2] / sc for p, sc in zip(pop, scales)]).reshape(-1, 3),
                    colors=rank_colors(ranks),
                    radii=np.where(ranks == 0, -4.0, -2.5).astype(np.float32),  # negative: UI points
                ).partition(lengths),
            )
            names = [self._meta.objective_names[j] for j in self._scatter] + ["-"] * 3
            st.send_columns(
                "population/axes", indexes=idx,
                columns=rr.Arrows3D.columns(
                    vectors=np.tile(np.eye(3), (len(pop), 1)),
                    labels=[f"{nm} / {v:.3g}" for sc in scales for nm, v in zip(names, sc)],
                ).partition(np.full(len(pop), 3)),
            )
            if self._scale is None:  # styling once: colours, label visibility, width
                self._scale = scales[0]
                st.log("population/axes", rr.Arrows3D.from_fields(
                    show_labels=True, colors=[[214, 39, 40], [44, 160, 44], [40, 110, 220]], radii=-1.5),
                    static=True)
                st.log("population/bounds", rr.Boxes3D(centers=[[0.5, 0.5, 0.5]], half_sizes=[[0.5, 0.5, 0.5]],
                                                       colors=[[170, 170, 170]], radii=-0.75), static=True)

    # -- finish ------------------------------------------------------------------------------
    def finish(self, result, best_gains, sim, scenario) -> None:
        if self._stream is None:
            raise RuntimeError("RerunTracker.finish before start()")
        self._flush_generations()
        if not self.light:
            self._log_simulation(sim, scenario)
            if self.settings["robot_3d"]:
                self._log_robot(sim, scenario)
        self._log_summary(result, np.asarray(best_gains, dtype=float), sim)
        self._finished = True

    def _log_simulation(self, sim, scenario) -> None:
        import rerun as rr

        st = self._stream
        if sim.t is None:
            raise ValueError("finish() needs a SimResult simulated with record=True")
        t = np.asarray(sim.t, dtype=float)
        q, v, qd, vd = (np.asarray(a, dtype=float)[:, 0, :] for a in (sim.q, sim.v, sim.q_des, sim.v_des))
        tau = np.asarray(sim.tau, dtype=float)[:, 0, :]
        n = q.shape[1]
        full = [_duration_column(t)]
        for j in range(n):
            base = f"joint{j + 1}"
            st.send_columns(f"sim/angle/{base}", indexes=full,
                            columns=rr.Scalars.columns(scalars=np.c_[qd[:, j], q[:, j]]))
            st.send_columns(f"sim/velocity/{base}", indexes=full,
                            columns=rr.Scalars.columns(scalars=np.c_[vd[:, j], v[:, j]]))
            cols = [tau[:, j]]
            if scenario.torque_limit is not None:
                lim = float(np.asarray(scenario.torque_limit)[j])
                cols += [np.full(len(tau), lim), np.full(len(tau), -lim)]
            st.send_columns(f"sim/torque/{base}", indexes=[_duration_column(t[: len(tau)])],
                            columns=rr.Scalars.columns(scalars=np.column_stack(cols)))
        err = np.abs(qd - q)
        st.send_columns("sim/abs_error", indexes=full, columns=rr.Scalars.columns(scalars=err))
        cum = np.cumsum(np.r_[np.zeros((1, n)), err[1:]], axis=0)  # IAE sums samples k = 1..l
        st.send_columns("sim/iae_cumulative", indexes=full, columns=rr.Scalars.columns(scalars=cum))
        st.log("sim/iae", rr.BarChart(np.asarray(sim.iae, dtype=float)[0], abscissa=np.arange(1, n + 1),
                                      color=[214, 39, 40]), static=True)

    def _log_robot(self, sim, scenario) -> None:
        import rerun as rr

        st = self._stream
        t = np.asarray(sim.t, dtype=float)
        model = scenario.plant_model
        ee_name = self.settings["end_effector"]
        actual = chain_geometry(model, np.asarray(sim.q)[:, 0, :], end_effector=ee_name)
        desired = chain_geometry(model, np.asarray(sim.q_des)[:, 0, :], end_effector=ee_name)
        idx = [_duration_column(t)]
        K, L = actual["links"].shape[:2]
        st.log("robot", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        st.send_columns("robot/links", indexes=idx, columns=rr.LineStrips3D.columns(
            strips=list(actual["links"].reshape(K * L, 3, 3)),
            colors=np.tile([[90, 90, 100]], (K * L, 1)).astype(np.uint8),
            radii=np.full(K * L, 0.012, dtype=np.float32),
        ).partition(np.full(K, L)))
        st.send_columns("robot/joints", indexes=idx, columns=rr.Points3D.columns(
            positions=actual["links"][:, :, 0, :].reshape(-1, 3),
            radii=np.full(K * L, 0.025, dtype=np.float32),
            colors=np.tile([[240, 170, 40]], (K * L, 1)).astype(np.uint8),
        ).partition(np.full(K, L)))
        axis = float(self.settings["frame_axis_length"])
        for name, T in actual["frames"].items():
            path = f"robot/frames/{name}"
            st.log(path, rr.TransformAxes3D(axis_length=axis), static=True)
            st.send_columns(path, indexes=idx, columns=rr.Transform3D.columns(
                translation=T[:, :3, 3], quaternion=_quaternions_xyzw(T[:, :3, :3])))
        # the final pose, static: the 3D view shows the robot on any timeline (the animation plays on sim_time)
        st.log("robot/final_pose", rr.LineStrips3D(list(actual["links"][-1]), colors=[[170, 170, 185]], radii=0.008),
               static=True)
        st.log("robot/end_effector/desired_path",
               rr.LineStrips3D([desired["ee"]], colors=[_DESIRED], radii=0.004), static=True)
        st.log("robot/end_effector/actual_path",
               rr.LineStrips3D([actual["ee"]], colors=[[240, 70, 20]], radii=0.004), static=True)
        st.send_columns("robot/end_effector/desired", indexes=idx, columns=rr.Points3D.columns(
            positions=desired["ee"], radii=np.full(K, 0.02, dtype=np.float32),
            colors=np.tile([_DESIRED], (K, 1)).astype(np.uint8)))
        st.send_columns("robot/end_effector/actual", indexes=idx, columns=rr.Points3D.columns(
            positions=actual["ee"], radii=np.full(K, 0.02, dtype=np.float32),
            colors=np.tile([[240, 70, 20]], (K, 1)).astype(np.uint8)))

    def _log_summary(self, result, best_gains: np.ndarray, sim) -> None:
        import rerun as rr

        meta = self._meta
        n = len(best_gains) // 2
        iae = np.asarray(sim.iae, dtype=float)[0]
        names = meta.variable_names or [f"kp{j + 1}" for j in range(n)] + [f"kd{j + 1}" for j in range(n)]
        lines = [
            f"# {recording_name_for(meta)}", "",
            f"backend `{meta.backend}`, scenario `{meta.scenario}`, robot `{meta.robot}`, "
            f"population {meta.pop_size}, {meta.n_gen} generations", "",
            f"- evaluations: {result.n_evals}",
            f"- wall time: {result.wall_time:.1f} s (evaluation {result.eval_time:.1f} s)",
            f"- final population: {len(result.F)}, non-dominated: {int(np.sum(result.nondominated))}",
            f"- best compromise diverged: {bool(np.asarray(sim.diverged)[0])}", "",
            "## Best compromise", "",
            "| joint | " + " | ".join(str(j + 1) for j in range(n)) + " |",
            "|---|" + "---|" * n,
            "| kp | " + " | ".join(f"{g:.3f}" for g in best_gains[:n]) + " |",
            "| kd | " + " | ".join(f"{g:.3f}" for g in best_gains[n:]) + " |",
            "| IAE, rad | " + " | ".join(f"{x:.4g}" for x in iae) + " |",
            "", f"variables: {', '.join(names)}; objectives: {', '.join(meta.objective_names)}",
        ]
        if self.light:
            lines += ["", "Light recording (progress only): this job's number is at or past "
                      f"`tracking.full_recordings` = {self.settings['full_recordings']}."]
        self._stream.log("run/summary", rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN),
                         static=True)

    # -- close -------------------------------------------------------------------------------
    def close(self) -> None:
        """Flush, finalise the file and rename it to ``run.rrd``. Idempotent.

        A run that never reached :meth:`finish` still gets a (complete, readable) ``run.rrd`` with
        what it logged, and its ``run/summary`` says it is incomplete.
        """
        if self._closed:
            return
        self._closed = True
        st = self._stream
        if st is None:
            return
        try:
            import rerun as rr

            self._flush_generations()
            if not self._finished:
                st.log("run/summary", rr.TextDocument(
                    f"# {recording_name_for(self._meta)}\n\n**incomplete**: the run stopped after generation "
                    f"{self._last_gen}.", media_type=rr.MediaType.MARKDOWN), static=True)
        finally:
            self._stream = None
            sink_error = None
            try:   # a failed write (disk full) surfaces here as "File-writer thread shut down prematurely"
                st.flush()
                st.disconnect()  # finalises the file sink (footer) and closes it
            except Exception as exc:  # noqa: BLE001 - the verification below says what went wrong
                sink_error = exc
            del st
        try:
            verify_recording(self.tmp_path, self.recording_id)
            if sink_error is not None:
                raise RuntimeError(f"{self.tmp_path}: the recording's writer failed ({sink_error})")
        except BaseException as exc:
            self.tmp_path.unlink(missing_ok=True)   # our own temp file: never renamed to run.rrd half-written
            raise exc from sink_error
        os.replace(self.tmp_path, self.path)

    def __enter__(self) -> RerunTracker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def light_blueprint():
    """The layout of a light (progress-only) recording: the HV and count curves, the summary and config."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Tabs(
            rrb.Vertical(
                rrb.TimeSeriesView(name="Hypervolume (normalised)", origin="/progress",
                                   contents=["/progress/hv", "/progress/archive_hv"]),
                rrb.TimeSeriesView(name="Diverged / archive size", origin="/progress",
                                   contents=["/progress/diverged", "/progress/archive_size"]),
                name="Progress (light recording)"),
            rrb.Horizontal(rrb.TextDocumentView(name="Summary", origin="/run/summary"),
                           rrb.TextDocumentView(name="Config", origin="/run/config"), name="Config")),
        rrb.TimePanel(timeline="generation", state="collapsed"),
        rrb.BlueprintPanel(state="expanded"), rrb.SelectionPanel(state="collapsed"))


def make_blueprint(objective_names: list[str], n_joints: int, scatter_names: list[str], *, active_tab: int = 0):
    """The layout a run's recording opens in. Tabs: 0 Progress (HV, counts, population scatter,
    best compromise bars, per-objective min/median), 1 Best solution (3D robot + joint angle /
    velocity / torque grids, error and IAE), 2 Config (summary and resolved config)."""
    import rerun.blueprint as rrb

    n = n_joints
    progress = rrb.Vertical(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.TimeSeriesView(name="Hypervolume (normalised)", origin="/progress",
                                   contents=["/progress/hv", "/progress/archive_hv"]),
                rrb.TimeSeriesView(name="Evaluations", origin="/progress", contents=["/progress/evaluations"]),
                rrb.TimeSeriesView(name="Diverged / archive size", origin="/progress",
                                   contents=["/progress/diverged", "/progress/archive_size"]),
            ),
            rrb.Spatial3DView(name=f"Population: {', '.join(scatter_names)} (orange = first front)",
                              origin="/population",
                              eye_controls=rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=[2.3, 1.8, 1.5],
                                                             look_target=[0.5, 0.5, 0.45], eye_up=[0, 0, 1])),
            rrb.Vertical(
                # bar charts carry no series names: no legend (it would list entity paths), the title says it
                rrb.BarChartView(name=f"Best compromise: kp 1-{n} (blue), kd {n + 1}-{2 * n} (green)",
                                 origin="/best/gains", plot_legend=rrb.PlotLegend(visible=False)),
                rrb.BarChartView(name=f"Best compromise: {', '.join(objective_names)}", origin="/best/objectives",
                                 plot_legend=rrb.PlotLegend(visible=False)),
            ),
            column_shares=[1, 1.3, 1],
        ),
        rrb.Horizontal(
            *[rrb.TimeSeriesView(name=f"{stat} of each objective / its generation-0 value",
                                 origin=f"/objectives_relative/{stat}",
                                 plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop))
              for stat in ("min", "median")],
        ),
        row_shares=[2, 1],
        name="Progress",
    )
    sim_plots = rrb.Tabs(
        rrb.Grid(*[rrb.TimeSeriesView(name=f"q{j + 1}, rad", origin=f"/sim/angle/joint{j + 1}")
                   for j in range(n)], grid_columns=3, name="Joint angles"),
        rrb.Grid(*[rrb.TimeSeriesView(name=f"qd{j + 1}, rad/s", origin=f"/sim/velocity/joint{j + 1}")
                   for j in range(n)], grid_columns=3, name="Joint velocities"),
        rrb.Grid(*[rrb.TimeSeriesView(name=f"tau{j + 1}, N m", origin=f"/sim/torque/joint{j + 1}")
                   for j in range(n)], grid_columns=3, name="Torques"),
        rrb.Vertical(
            rrb.TimeSeriesView(name="|q_des - q|, rad", origin="/sim/abs_error"),
            rrb.Horizontal(
                rrb.BarChartView(name="IAE per joint 1.., rad", origin="/sim/iae",
                                 plot_legend=rrb.PlotLegend(visible=False)),
                rrb.TimeSeriesView(name="Cumulative IAE, rad", origin="/sim/iae_cumulative"),
            ),
            name="Error / IAE",
        ),
    )
    simulation = rrb.Horizontal(
        rrb.Spatial3DView(name="Robot following the best compromise (grey: desired)", origin="/robot",
                          eye_controls=rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=[1.5, -1.7, 1.2],
                                                         look_target=[0.2, -0.1, 0.2], eye_up=[0, 0, 1])),
        sim_plots,
        column_shares=[1, 1.6],
        name="Best solution",
    )
    config = rrb.Horizontal(
        rrb.TextDocumentView(name="Summary", origin="/run/summary"),
        rrb.TextDocumentView(name="Config", origin="/run/config"),
        name="Config",
    )
    return rrb.Blueprint(
        rrb.Tabs(progress, simulation, config, active_tab=active_tab),
        rrb.TimePanel(timeline="generation" if active_tab == 0 else "sim_time", state="collapsed"),
        # the left panel lists the recordings: in a merged sweep it is how one goes from run to run
        rrb.BlueprintPanel(state="expanded"),
        rrb.SelectionPanel(state="collapsed"),
    )


class _ArrowBatch:
    def __init__(self, array):
        self._array = array

    def as_arrow_array(self):
        return self._array


def bar_chart_columns(values: np.ndarray, *, abscissa=None, color=None) -> list:
    """``send_columns`` columns of K BarCharts, rows of ``values`` (K, m), all with the same abscissa
    and colour.

    ``rr.BarChart.columns`` cannot do this (a BarChart holds a tensor, and tensor batches are refused),
    and one ``log`` per row costs about 1 ms; this builds the tensor column's arrow struct
    (shape, names, dense-union buffer) for all rows at once, using one BarChart as the template of
    the arrow types (about 40x faster).
    """
    import pyarrow as pa
    import rerun as rr

    values = np.ascontiguousarray(values, dtype=np.float64)
    K, m = values.shape
    template = rr.BarChart(values[0], abscissa=abscissa, color=color)
    columns = []
    for batch in template.as_component_batches():
        desc, arr = batch.component_descriptor(), batch.as_arrow_array()
        if desc.component == "BarChart:values":
            t = arr.type
            shape = pa.ListArray.from_arrays(pa.array(np.arange(K + 1, dtype=np.int32)),
                                             pa.array(np.full(K, m, np.uint64)), type=t.field("shape").type)
            names = pa.nulls(K, type=t.field("names").type)
            ut = t.field("buffer").type
            kinds = [f.name for f in ut]
            children = [
                pa.ListArray.from_arrays(pa.array(np.arange(K + 1, dtype=np.int32) * m), pa.array(values.ravel()),
                                         type=f.type) if f.name == "F64" else pa.array([], type=f.type)
                for f in ut
            ]
            code = ut.type_codes[kinds.index("F64")]
            buffer = pa.Array.from_buffers(
                ut, K, [None, pa.py_buffer(np.full(K, code, np.int8).tobytes()),
                        pa.py_buffer(np.arange(K, dtype=np.int32).tobytes())], children=children)
            arr = pa.StructArray.from_arrays([shape, names, buffer], fields=list(t))
        else:
            arr = pa.concat_arrays([arr] * K)
        columns.append(rr.ComponentColumn(desc, _ArrowBatch(arr)))
    return columns


def _duration_column(t: np.ndarray):
    """A ``sim_time`` duration column from seconds, rounded to whole nanoseconds (no float truncation)."""
    import rerun as rr

    ns = np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)
    return rr.TimeColumn("sim_time", duration=ns.astype("timedelta64[ns]"))
