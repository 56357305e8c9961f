"""The best solution's recording: the best compromise simulated once more on the run's scenario (the closed
loop's curves and the robot in 3D), written by ``RerunTracker.finish`` into ``run_best.rrd`` next to the
run's ``run.rrd`` (:func:`write_best`): its own recording, application id ``puma_bench_best``, on the
``sim_time`` timeline (s), which it opens on."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .rerun_blueprint import best_blueprint
from .rerun_draw import ACTUAL, DESIRED, chain_geometry, duration_column, joint_color, quaternions_xyzw
from .rerun_setup import BEST_APPLICATION_ID, verify_recording


def write_best(path: Path, recording_id: str, name: str, settings: Mapping, sim, scenario, summary: str) -> Path:
    """Write the best solution's recording to ``path``: the simulation, the robot (``robot_3d``), the run's
    summary (markdown) and :func:`best_blueprint`. It is encoded in memory (0.5-1.5 MB) and written by
    ``results.write_bytes`` (a temporary name, fsync, rename: ``path`` is absent or complete; a full disk
    raises there, where rerun's own file sink would only log it and hang its flush), then read back. It
    is not streamed to a live viewer (``tracking.live`` shows the run's progress)."""
    import rerun as rr

    from puma_bench.run.results import write_bytes

    st = rr.RecordingStream(BEST_APPLICATION_ID, recording_id=recording_id, send_properties=True)
    out = st.binary_stream()
    st.set_log_tick_enabled(False)   # only sim_time
    st.set_log_time_enabled(False)
    st.send_recording_name(f"{name} / best compromise")
    n = int(np.asarray(sim.q).shape[2])
    log_styles(st, n)
    st.log("run/summary", rr.TextDocument(summary, media_type=rr.MediaType.MARKDOWN), static=True)
    log_simulation(st, sim, scenario)
    if settings["robot_3d"]:
        log_robot(st, sim, scenario, settings)
    st.send_blueprint(best_blueprint(n), make_active=True, make_default=True)
    st.flush()
    st.disconnect()
    data = out.read(flush=True)
    del st
    if not data:
        raise RuntimeError(f"{path}: rerun encoded an empty recording")
    write_bytes(data, path)
    try:
        verify_recording(path, recording_id)
    except BaseException:
        path.unlink(missing_ok=True)   # our own file, just written: never left unverified
        raise
    return path


def log_styles(st, n: int) -> None:
    """Series names and colours of the simulation's curves (static), for ``n`` joints."""
    import rerun as rr

    for j in range(n):
        base = f"joint{j + 1}"
        st.log(f"sim/angle/{base}", rr.SeriesLines(names=[f"q{j + 1} desired", f"q{j + 1}"],
                                                   colors=[DESIRED, ACTUAL]), static=True)
        st.log(f"sim/velocity/{base}", rr.SeriesLines(names=[f"qd{j + 1} desired", f"qd{j + 1}"],
                                                      colors=[DESIRED, ACTUAL]), static=True)
        st.log(f"sim/torque/{base}", rr.SeriesLines(
            names=[f"tau{j + 1}", "+limit", "-limit"], colors=[ACTUAL, [214, 39, 40], [214, 39, 40]],
            interpolation_mode=rr.components.InterpolationMode.StepAfter), static=True)
    joint_names = [f"joint{j + 1}" for j in range(n)]
    colors = [joint_color(j) for j in range(n)]
    st.log("sim/abs_error", rr.SeriesLines(names=joint_names, colors=colors), static=True)
    st.log("sim/iae_cumulative", rr.SeriesLines(names=joint_names, colors=colors), static=True)


def log_simulation(st, sim, scenario) -> None:
    """The best compromise's closed-loop simulation on the ``sim_time`` timeline: joint angles, velocities,
    torques with their limits, the absolute error, its running IAE and the IAE bars (static)."""
    import rerun as rr

    if sim.t is None:
        raise ValueError("finish() needs a SimResult simulated with record=True")
    t = np.asarray(sim.t, dtype=float)
    q, v, qd, vd = (np.asarray(a, dtype=float)[:, 0, :] for a in (sim.q, sim.v, sim.q_des, sim.v_des))
    tau = np.asarray(sim.tau, dtype=float)[:, 0, :]
    n = q.shape[1]
    full = [duration_column(t)]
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
        st.send_columns(f"sim/torque/{base}", indexes=[duration_column(t[: len(tau)])],
                        columns=rr.Scalars.columns(scalars=np.column_stack(cols)))
    err = np.abs(qd - q)
    st.send_columns("sim/abs_error", indexes=full, columns=rr.Scalars.columns(scalars=err))
    cum = np.cumsum(np.r_[np.zeros((1, n)), err[1:]], axis=0)  # IAE sums samples k = 1..l
    st.send_columns("sim/iae_cumulative", indexes=full, columns=rr.Scalars.columns(scalars=cum))
    st.log("sim/iae", rr.BarChart(np.asarray(sim.iae, dtype=float)[0], abscissa=np.arange(1, n + 1),
                                  color=[214, 39, 40]), static=True)

def log_robot(st, sim, scenario, settings) -> None:
    """The robot following the best compromise: the chain, joints and frames per ``sim_time`` sample, the
    end-effector paths and the final pose (static: drawn on every timeline)."""
    import rerun as rr

    t = np.asarray(sim.t, dtype=float)
    model = scenario.plant_model
    ee_name = settings["end_effector"]
    actual = chain_geometry(model, np.asarray(sim.q)[:, 0, :], end_effector=ee_name)
    desired = chain_geometry(model, np.asarray(sim.q_des)[:, 0, :], end_effector=ee_name)
    idx = [duration_column(t)]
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
    axis = float(settings["frame_axis_length"])
    for name, T in actual["frames"].items():
        path = f"robot/frames/{name}"
        st.log(path, rr.TransformAxes3D(axis_length=axis), static=True)
        st.send_columns(path, indexes=idx, columns=rr.Transform3D.columns(
            translation=T[:, :3, 3], quaternion=quaternions_xyzw(T[:, :3, :3])))
    # the final pose, static: the 3D view shows the robot on any timeline (the animation plays on sim_time)
    st.log("robot/final_pose", rr.LineStrips3D(list(actual["links"][-1]), colors=[[170, 170, 185]], radii=0.008),
           static=True)
    st.log("robot/end_effector/desired_path",
           rr.LineStrips3D([desired["ee"]], colors=[DESIRED], radii=0.004), static=True)
    st.log("robot/end_effector/actual_path",
           rr.LineStrips3D([actual["ee"]], colors=[[240, 70, 20]], radii=0.004), static=True)
    st.send_columns("robot/end_effector/desired", indexes=idx, columns=rr.Points3D.columns(
        positions=desired["ee"], radii=np.full(K, 0.02, dtype=np.float32),
        colors=np.tile([DESIRED], (K, 1)).astype(np.uint8)))
    st.send_columns("robot/end_effector/actual", indexes=idx, columns=rr.Points3D.columns(
        positions=actual["ee"], radii=np.full(K, 0.02, dtype=np.float32),
        colors=np.tile([[240, 70, 20]], (K, 1)).astype(np.uint8)))
