"""The comparison recording of a sweep (application id ``puma_bench_sweep``), which ``sweep.rrd`` opens on.

The runs are grouped by the keys the sweep varied (read from each run folder's ``.hydra/overrides.yaml``:
every key whose value differs between the runs, the seed excepted, which is what repeats a group) and
each group gets a colour. Three measures, each in two views side by side: a mean line and a band (the
lowest and highest run) per group, and every single run in its group's colour:

==========================================  =========================================================
``groups/<measure>/g<k>/{mean,band}``       per group: the mean over its runs; [lowest, highest] run
``runs/<measure>/run<i>``                   every run, in its group's colour
``best_run/{robot,sim}/**``                 the best fully recorded run's robot and joint angles
==========================================  =========================================================

``<measure>``: ``archive_hv`` and ``hv`` (the normalised HV of the archive and of the population, from
the run's recording) and ``best_iae_sum``, the smallest sum of the joints' IAE (rad) over the archive so
far, computed from the run's ``archive.parquet`` (every archived point with the evaluation that found it).
Every series is on both timelines, ``generation`` and ``evaluations`` (the one the comparison opens on:
runs of different population sizes are compared at the same budget); a group's evaluations at a
generation are the mean of its runs'.
"""

from __future__ import annotations

import json
import uuid
from pathlib import Path

import numpy as np
import yaml

from .base import RunMeta
from .rerun_draw import joint_color
from .rerun_setup import SWEEP_APPLICATION_ID, best_of, recording_name_for

#: (entity name, view title, the legend's corner: where the curves seldom go) of the compared measures
MEASURES = (("archive_hv", "archive HV (normalised)", "RightBottom"),
            ("hv", "population HV (normalised)", "LeftBottom"),
            ("best_iae_sum", "best IAE sum over the archive, rad", "RightTop"))
REPLICATE_KEYS = ("seed",)   # what repeats a group rather than making one


def run_label(run_rrd: Path) -> tuple[str, float | None]:
    """(the run's recording name, its final archive HV) from the run folder's summary.json; a run
    without a summary keeps its folder name and no HV."""
    try:
        s = json.loads((run_rrd.parent / "summary.json").read_text())
        meta = RunMeta(run_rrd.parent, s["experiment"], s["algorithm"], s["operators"], "", s["seed"], "", "", 0, 0,
                       "", [], [])
        return recording_name_for(meta), float(s["final_archive_hv"])
    except (OSError, ValueError, KeyError, TypeError):
        return run_rrd.parent.name, None


def run_overrides(run_dir: Path) -> dict[str, str]:
    """{key: value as typed} of a run's Hydra overrides (``.hydra/overrides.yaml``; none: {})."""
    try:
        items = yaml.safe_load((Path(run_dir) / ".hydra" / "overrides.yaml").read_text()) or []
    except (OSError, yaml.YAMLError):
        return {}
    out = {}
    for item in items:
        key, sep, value = str(item).partition("=")
        if sep:
            out[key.lstrip("+~")] = value
    return out


def sweep_groups(run_dirs: list[Path]) -> tuple[list[str], list[str]]:
    """(the swept keys, each run's group label): the keys whose values differ between the runs (the
    seed excepted) and, per run, ``key=value, ...`` of those keys (``all runs`` when only seeds vary)."""
    overrides = [run_overrides(d) for d in run_dirs]
    keys = sorted({k for o in overrides for k in o})
    swept = [k for k in keys if k not in REPLICATE_KEYS and len({o.get(k) for o in overrides}) > 1]
    labels = [", ".join(f"{k}={o.get(k, '-')}" for k in swept) or "all runs" for o in overrides]
    return swept, labels


def _progress(run_rrd: Path, metric: str) -> dict[int, tuple[int, float]]:
    """{generation: (evaluations, value)} of ``/progress/<metric>`` in a run's recording."""
    from rerun.chunk import RrdReader

    out = {}
    for chunk in RrdReader(run_rrd).stream().filter(content=f"/progress/{metric}", is_static=False).to_chunks():
        d = chunk.to_record_batch().to_pydict()
        for g, e, v in zip(d["generation"], d["evaluations"], d["Scalars:scalars"]):
            out[int(g)] = (int(e), float(v[0]))
    return out


def best_iae_sum(run_dir: Path, evaluations: dict[int, int]) -> dict[int, tuple[int, float]]:
    """{generation: (evaluations, smallest IAE sum over the archive after that many evaluations)} from
    the run's ``archive.parquet`` (``found_at``: the evaluation that found a point); {} without it."""
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(Path(run_dir) / "archive.parquet")
    except (OSError, ValueError):
        return {}
    iae = [c for c in table.column_names if c.startswith("iae")]
    if not iae or "found_at" not in table.column_names or not table.num_rows:
        return {}
    total = np.sum([np.asarray(table.column(c), dtype=float) for c in iae], axis=0)
    found = np.asarray(table.column("found_at"), dtype=np.int64)
    out = {}
    for g, e in sorted(evaluations.items()):
        inside = found <= e
        if inside.any():
            out[g] = (e, float(total[inside].min()))
    return out


def _send_series(st, path: str, series: dict[int, tuple[int, float | list[float]]]) -> None:
    import rerun as rr

    gens = sorted(series)
    if not gens:
        return
    values = np.array([series[g][1] for g in gens], dtype=float)
    st.send_columns(path, indexes=[rr.TimeColumn("generation", sequence=gens),
                                   rr.TimeColumn("evaluations", sequence=[series[g][0] for g in gens])],
                    columns=rr.Scalars.columns(scalars=values))


def _lighter(color: list[int], f: float = 0.55) -> list[int]:
    return [int(c + (255 - c) * f) for c in color]


def write_comparison(runs: list[Path], out: Path, sweep_dir: Path) -> Path:
    """Write the comparison recording of the sweep ``sweep_dir`` (see the module doc) to ``out``; its
    recording id is derived from the sweep folder (same sweep, same id)."""
    import rerun as rr

    labels = [run_label(r) for r in runs]
    swept, groups = sweep_groups([r.parent for r in runs])
    group_names = list(dict.fromkeys(groups))      # in the order of the runs
    sweep_dir = Path(sweep_dir).resolve()
    rid = str(uuid.uuid5(uuid.NAMESPACE_URL, f"puma_bench-sweep|{sweep_dir}"))
    st = rr.RecordingStream(SWEEP_APPLICATION_ID, recording_id=rid, send_properties=True)
    st.save(out)
    st.set_log_tick_enabled(False)
    st.set_log_time_enabled(False)
    by = f" by {', '.join(swept)}" if swept else ""
    st.send_recording_name(f"{sweep_dir.parent.name} / {sweep_dir.name}: comparison of {len(runs)} runs{by}")
    data = {}   # (measure, run) -> {generation: (evaluations, value)}
    for i, run in enumerate(runs):
        for metric in ("hv", "archive_hv"):
            data[metric, i] = _progress(run, metric)
        data["best_iae_sum", i] = best_iae_sum(run.parent, {g: e for g, (e, _) in data["archive_hv", i].items()})
    for metric, *_ in MEASURES:
        for i, group in enumerate(groups):
            color = joint_color(group_names.index(group))
            seed = run_overrides(runs[i].parent).get("seed")
            name = f"{group}, seed {seed}" if seed is not None else labels[i][0]
            st.log(f"runs/{metric}/run{i}", rr.SeriesLines(names=name, colors=color, widths=1.0), static=True)
            _send_series(st, f"runs/{metric}/run{i}", data[metric, i])
        for k, group in enumerate(group_names):
            members = [data[metric, i] for i, g in enumerate(groups) if g == group]
            gens = sorted(set.intersection(*(set(m) for m in members)))
            mean = {g: (int(round(np.mean([m[g][0] for m in members]))), float(np.mean([m[g][1] for m in members])))
                    for g in gens}
            band = {g: (mean[g][0], [min(m[g][1] for m in members), max(m[g][1] for m in members)]) for g in gens}
            color = joint_color(k)
            st.log(f"groups/{metric}/g{k}/mean", rr.SeriesLines(names=f"{group} (mean of {len(members)})",
                                                                 colors=color, widths=3.0), static=True)
            st.log(f"groups/{metric}/g{k}/band", rr.SeriesLines(names=[f"{group} lowest", f"{group} highest"],
                                                                 colors=[_lighter(color)] * 2, widths=1.0),
                   static=True)
            _send_series(st, f"groups/{metric}/g{k}/mean", mean)
            _send_series(st, f"groups/{metric}/g{k}/band", band)
    best, n_joints = _send_best_run(st, runs, labels)
    best_label = labels[best][0] + (f", archive HV {labels[best][1]:.4f}" if labels[best][1] is not None else "")
    st.send_blueprint(comparison_blueprint(swept, best_label, n_joints), make_active=True, make_default=True)
    st.flush()
    st.disconnect()
    return out


def _send_best_run(st, runs: list[Path], labels: list[tuple[str, float | None]]) -> tuple[int, int]:
    """Copy the robot and simulation of the best run among those with a full recording (light,
    progress-only ones hold none: tracking.full_recordings; highest final archive HV first) under
    ``/best_run``. Returns (its index, its number of joints)."""
    from rerun.chunk import RrdReader

    order = sorted((i for i, (_, hv) in enumerate(labels) if hv is not None), key=lambda i: -labels[i][1])
    best, chunks = 0, []
    for i in order + [i for i in range(len(runs)) if i not in order]:
        sim = best_of(runs[i])      # the run's best-solution recording (tracking.rerun_simulation)
        chunks = RrdReader(sim[0]).stream().filter(content=["/robot/**", "/sim/**"]).to_chunks() if sim else []
        if chunks:
            best = i
            break
    for chunk in chunks:
        st.send_chunks(chunk.with_entity_path("/best_run" + chunk.entity_path))
    n_joints = len({c.entity_path for c in chunks if c.entity_path.startswith("/sim/angle/")})
    return best, n_joints


def comparison_blueprint(swept: list[str], best_label: str, n_joints: int):
    """Tab Compare (per measure: groups' mean and band | every run) and tab Best run; timeline evaluations."""
    import rerun.blueprint as rrb

    by = ", ".join(swept) or "seed only"
    # the whole run on x, on either timeline (left to the viewer, the evaluations axis showed only its
    # last 1,000 evaluations in the web viewer)
    whole = rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(),
                                                  end=rrb.TimeRangeBoundary.infinite()))
    rows = [rrb.Horizontal(*[
        rrb.TimeSeriesView(name=name, origin=origin, axis_x=whole,
                           plot_legend=rrb.PlotLegend(corner=getattr(rrb.Corner2D, corner)))
        for name, origin in ((f"{title}: mean and range per group ({by})", f"/groups/{metric}"),
                             (f"{title}: every run, coloured by group", f"/runs/{metric}"))])
        for metric, title, corner in MEASURES]
    compare = rrb.Vertical(*rows, name="Compare runs")
    best_tab = rrb.Horizontal(
        rrb.Spatial3DView(name=f"Best run: {best_label}", origin="/best_run/robot",
                          eye_controls=rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=[1.5, -1.7, 1.2],
                                                         look_target=[0.2, -0.1, 0.2], eye_up=[0, 0, 1])),
        rrb.Grid(*[rrb.TimeSeriesView(name=f"q{j + 1}, rad (timeline sim_time)",
                                      origin=f"/best_run/sim/angle/joint{j + 1}") for j in range(n_joints)],
                 grid_columns=2),
        column_shares=[1, 1.2], name="Best run")
    return rrb.Blueprint(rrb.Tabs(compare, best_tab, active_tab=0),
                         rrb.TimePanel(timeline="evaluations", state="collapsed"),
                         rrb.BlueprintPanel(state="expanded"), rrb.SelectionPanel(state="collapsed"))
