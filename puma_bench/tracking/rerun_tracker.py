"""The rerun recording of one run: ``run.rrd`` in the run folder.

One :class:`RerunTracker` per run writes one recording (application id ``puma_bench_run``, or
``puma_bench_run_light`` for a light one: one id per layout, see :mod:`.rerun_setup`; an explicit
recording id derived from the run folder and seed) through its own :class:`rerun.RecordingStream`
into a temporary file next to ``run.rrd``; :meth:`RerunTracker.close` finalises the file and renames
it, so ``run.rrd`` is either absent or complete. No viewer is spawned and nothing goes to the network.

What the recording holds (entity paths; timelines ``generation`` and ``evaluations``). A full run that
finishes also writes ``run_best.rrd`` next to it (:func:`.rerun_simulation.write_best`): the best
compromise's recording (application id ``puma_bench_best``, recording id the run's + ``-best``), on the
``sim_time`` timeline (s), which it opens on, holding ``run/summary``, ``sim/*`` and ``robot/*`` below:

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
``best/gains/{kp,kd}``                    BarCharts of the best compromise's gains (x = joint 1..n; two views)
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

import os
import uuid
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .base import GenerationStats, RunMeta
from .rerun_blueprint import light_blueprint, make_blueprint
from .rerun_draw import DESIRED, bar_chart_columns, chain_geometry, joint_color, rank_colors, scatter_scale
from .rerun_setup import (
    APPLICATION_ID,
    DEFAULTS,
    LIGHT_APPLICATION_ID,
    analytics_config_path,
    best_path,
    best_recording_id,
    check_settings,
    close_stream,
    disable_analytics,
    is_light,
    open_sinks,
    recording_id_for,
    recording_name_for,
    verify_recording,
)
from .rerun_simulation import write_best

# the module's former contents, split by concept (issue 27), stay importable from here for its users
__all__ = ["APPLICATION_ID", "DEFAULTS", "RerunTracker", "analytics_config_path", "bar_chart_columns",
           "chain_geometry", "check_settings", "disable_analytics", "is_light", "light_blueprint",
           "make_blueprint", "recording_id_for", "recording_name_for", "verify_recording"]


class RerunTracker:
    """Writes a run's rerun recording (see the module doc). Implements ``tracking.base.Tracker``.

    ``light=True``: a progress-only recording (``run/*`` and ``progress/*``: HV, archive HV, counts,
    wall time, sent once at the end), 0.1 MB against the full one's 1.3 MB at 100 x 100; a big sweep writes
    these for the jobs from ``tracking.full_recordings`` on (:func:`is_light`)."""

    def __init__(self, settings: Mapping | None = None, *, light: bool = False):
        self.settings = check_settings(settings)
        self.light = bool(light)
        self.path: Path | None = None          # the final run.rrd
        self.best_path: Path | None = None     # run_best.rrd, the best solution's recording (full runs, at finish)
        self.tmp_path: Path | None = None      # written until close()
        self.recording_id: str | None = None
        self.live_url: str | None = None       # where a viewer sees the run live (tracking.live), else None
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

        app_id = LIGHT_APPLICATION_ID if self.light else APPLICATION_ID   # each layout its own id (rerun_setup)
        stream = rr.RecordingStream(app_id, recording_id=self.recording_id, send_properties=True)
        self.live_url = open_sinks(stream, self.tmp_path, s)   # run.rrd, and a viewer with tracking.live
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
                                                        colors=[joint_color(j), DESIRED]), static=True)
        for j, name in enumerate(meta.objective_names):
            for stat in ("min", "median"):
                st.log(f"objectives_relative/{stat}/{name}", rr.SeriesLines(names=name, colors=joint_color(j)),
                       static=True)

    # -- the blueprint -----------------------------------------------------------------------
    def blueprint(self):
        """The layout the recording opens in (see :func:`make_blueprint`)."""
        return make_blueprint(self._meta.objective_names, self._n_joints,
                              [self._meta.objective_names[j] for j in self._scatter])

    @property
    def recordings(self) -> tuple[Path, ...]:
        """The files this tracker wrote, once closed: ``run.rrd`` and, for a full run that finished,
        ``run_best.rrd`` (the run records their sizes and checksums in its summary)."""
        return tuple(p for p in (self.path, self.best_path) if p is not None)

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
                ("best/gains/kd", gains[:, n:], np.arange(1, n + 1), [44, 160, 44]),   # its own view: joints 1..n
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
        import rerun as rr

        self._flush_generations()
        summary = self._summary(result, np.asarray(best_gains, dtype=float), sim)
        if not self.light:
            self.best_path = write_best(best_path(self.path), best_recording_id(self.recording_id),
                                        recording_name_for(self._meta), self.settings, sim, scenario,
                                        summary)
            summary += (f"\n\nThe best compromise's simulation and robot: `{self.best_path.name}` next to "
                        "this file (its own recording, on the sim_time timeline).")
        self._stream.log("run/summary", rr.TextDocument(summary, media_type=rr.MediaType.MARKDOWN), static=True)
        self._finished = True

    def _summary(self, result, best_gains: np.ndarray, sim) -> str:
        """The run's summary (markdown): budget, times, the best compromise's gains and IAE."""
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
        return "\n".join(lines)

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
            sink_error = close_stream(st)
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

