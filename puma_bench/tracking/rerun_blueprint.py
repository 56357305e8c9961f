"""The layouts (blueprints) a run's recordings open in: :func:`make_blueprint` for a full recording,
:func:`light_blueprint` for a light, progress-only one, :func:`best_blueprint` for the best solution's
recording (its own: it opens on the ``sim_time`` timeline, the run's on ``generation``)."""

from __future__ import annotations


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


def make_blueprint(objective_names: list[str], n_joints: int, scatter_names: list[str]):
    """The layout a run's recording opens in, on the ``generation`` timeline. Tabs: Progress (HV, counts,
    population scatter, best compromise bars, per-objective min/median), Config (summary and resolved
    config). The best solution is in its own recording (:func:`best_blueprint`)."""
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
                # bar charts carry no series names: no legend (it would list entity paths), the title says it.
                # kp and kd apart: on one axis the kd bars (tens) vanished under the kp scale (thousands)
                rrb.BarChartView(name=f"Best compromise: kp, joints 1-{n}", origin="/best/gains/kp",
                                 plot_legend=rrb.PlotLegend(visible=False)),
                rrb.BarChartView(name=f"Best compromise: kd, joints 1-{n}", origin="/best/gains/kd",
                                 plot_legend=rrb.PlotLegend(visible=False)),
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
    config = rrb.Horizontal(
        rrb.TextDocumentView(name="Summary", origin="/run/summary"),
        rrb.TextDocumentView(name="Config", origin="/run/config"),
        name="Config",
    )
    return rrb.Blueprint(
        rrb.Tabs(progress, config),
        rrb.TimePanel(timeline="generation", state="collapsed"),
        # the left panel lists the recordings: in a merged sweep it is how one goes from run to run
        rrb.BlueprintPanel(state="expanded"),
        rrb.SelectionPanel(state="collapsed"),
    )


def best_blueprint(n_joints: int):
    """The layout of a run's best-solution recording, on the ``sim_time`` timeline. Tabs: Best solution
    (3D robot + joint angle / velocity / torque grids, error and IAE), Summary."""
    import rerun.blueprint as rrb

    n = n_joints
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
    summary = rrb.TextDocumentView(name="Summary", origin="/run/summary")
    return rrb.Blueprint(
        rrb.Tabs(simulation, summary),
        rrb.TimePanel(timeline="sim_time", state="expanded"),   # the animation's play button, on open
        rrb.BlueprintPanel(state="expanded"),
        rrb.SelectionPanel(state="collapsed"),
    )
