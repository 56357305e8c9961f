"""The rerun recording of a run (RerunTracker), the sweep merge, and the analytics opt-out.

The tracker is driven directly with synthetic generations plus one real closed-loop simulation for
``finish``; the ``.rrd`` is read back with ``rerun.chunk.RrdReader``. No viewer, no network.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from puma_bench.dynamics.simulation import closed_loop
from puma_bench.model.scenario import load_scenario
from puma_bench.problem.interfaces import Generation, RunResult
from puma_bench.run.results import file_record
from puma_bench.tracking import merge as merge_module
from puma_bench.tracking import rerun_tracker as rt
from puma_bench.tracking.base import GenerationStats, RunMeta
from puma_bench.tracking.merge import merge_sweep, recording_ids

RrdReader = pytest.importorskip("rerun.chunk").RrdReader

N_OBJ, POP, N_GEN = 6, 8, 4   # generations 0..4: five reports


def synthetic_run(n_gen: int = N_GEN, pop: int = POP, n_obj: int = N_OBJ, n_var: int = 12, seed: int = 0):
    rng = np.random.default_rng(seed)
    out = []
    for g in range(n_gen + 1):
        X = rng.uniform(0, 100, (pop, n_var))
        F = rng.uniform(0.1, 40, (pop, n_obj)) / (1 + g)
        div = np.zeros(pop, bool)
        div[0] = True
        F[div] = 2000.0
        gen = Generation(g, pop * (g + 1), X, F, div, X, F, div, 0.1 * g, 0.08 * g)
        stats = GenerationStats(
            generation=g, n_evals=pop * (g + 1), hv=0.5 + 0.01 * g, archive_hv=0.6 + 0.01 * g,
            archive_size=3 + g, n_diverged=1, f_min=F[1:].min(0), f_median=np.median(F, 0),
            wall_time=0.1 * g, rank=rng.integers(0, 4, pop), best=1 + g % (pop - 1),
        )
        out.append((gen, stats))
    return out


def make_meta(run_dir: Path, seed: int = 7, n_obj: int = N_OBJ, n_gen: int = N_GEN) -> RunMeta:
    return RunMeta(
        run_dir=run_dir, experiment="unit", algorithm="nsga2", operators="sbx_pm", backend="pymoo",
        seed=seed, scenario="realistic", robot="puma560", pop_size=POP, n_gen=n_gen,
        config_yaml="algorithm:\n  name: nsga2\nseed: 7\n",
        variable_names=[f"kp{j}" for j in range(1, 7)] + [f"kd{j}" for j in range(1, 7)],
        objective_names=[f"iae{j}" for j in range(1, n_obj + 1)],
    )


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("realistic")


@pytest.fixture(scope="module")
def best(scenario):
    gains = np.r_[np.full(6, 50.0), np.full(6, 14.0)]
    return gains, closed_loop(scenario, gains[None, :], record=True)


def write_run(run_dir: Path, scenario, best, seed: int = 7, settings=None, n_gen: int = N_GEN,
              light: bool = False) -> rt.RerunTracker:
    gains, sim = best
    data = synthetic_run(n_gen=n_gen, seed=seed)
    tracker = rt.RerunTracker(settings or {}, light=light)
    tracker.start(make_meta(run_dir, seed, n_gen=n_gen))
    for gen, stats in data:
        tracker.log_generation(gen, stats)
    gen = data[-1][0]
    result = RunResult(gen.X, gen.F, gen.diverged, ~gen.diverged, gen.n_evals, 1.0, 0.8)
    tracker.finish(result, gains, sim, scenario)
    tracker.close()
    return tracker


def temporal_rows(path: Path, component: str | None = None) -> tuple[dict, dict]:
    """{entity: temporal rows}, {entity: timelines} of the first recording in ``path``."""
    rows, timelines = defaultdict(int), defaultdict(set)
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.is_static:
            continue
        if component is not None and component not in chunk.to_record_batch().schema.names:
            continue
        rows[chunk.entity_path] += chunk.num_rows
        timelines[chunk.entity_path] |= set(chunk.timeline_names)
    return rows, timelines


def store_order(path: Path) -> list[tuple[str, str]]:
    """(application id, recording id) of every recording message of an .rrd in the file's order, as the
    SDK's CLI prints them (``rerun rrd print``)."""
    import re

    text = subprocess.run([str(merge_module.rerun_cli()), "rrd", "print", str(path)], capture_output=True,
                          text=True, check=True).stdout
    return re.findall(r'StoreId\(\s*Recording,\s*"([^"]+)",\s*"([^"]+)"', text)


def static_values(path: Path, entity: str) -> dict:
    out = {}
    for chunk in RrdReader(path).stream().filter(content=entity, is_static=True).to_chunks():
        out.update({k: v for k, v in chunk.to_record_batch().to_pydict().items() if "RowId" not in k})
    return out


@pytest.fixture(scope="module")
def recording(tmp_path_factory, scenario, best):
    run_dir = tmp_path_factory.mktemp("sweep") / "0_seed=7"
    tracker = write_run(run_dir, scenario, best)
    return run_dir, tracker


def test_metadata_ids_name_blueprint(recording):
    run_dir, tracker = recording
    path = run_dir / "run.rrd"
    assert tracker.path == path and path.is_file()
    reader = RrdReader(path)
    (rec,) = reader.recordings()
    assert rec.application_id == "puma_bench_run"
    assert rec.recording_id == rt.recording_id_for(run_dir, 7) == tracker.recording_id
    blueprints = reader.blueprints()
    assert blueprints and all(b.application_id == "puma_bench_run" for b in blueprints)
    views = set()
    for chunk in reader.stream(store=blueprints[0]).to_chunks():
        for key, values in chunk.to_record_batch().to_pydict().items():
            if key.endswith("class_identifier"):
                views |= {v[0] if isinstance(v, list) else v for v in values}
    assert {"TimeSeries", "3D", "BarChart", "TextDocument"} <= views
    props = static_values(path, "/__properties")
    assert props["RecordingInfo:name"] == [["unit / nsga2 + sbx_pm / seed 7"]]
    run = static_values(path, "/__properties/run")
    assert run["seed"] == [[7]] and run["algorithm"] == [["nsga2"]]
    config = static_values(path, "/run/config")["TextDocument:text"][0][0]
    assert "name: nsga2" in config and "```yaml" in config
    summary = static_values(path, "/run/summary")["TextDocument:text"][0][0]
    assert "Best compromise" in summary and "incomplete" not in summary


def test_generation_timeline(recording):
    run_dir, _ = recording
    path = run_dir / "run.rrd"
    rows, timelines = temporal_rows(path, "Scalars:scalars")
    n_reports = N_GEN + 1
    for entity in ("hv", "archive_hv", "evaluations", "diverged", "archive_size"):
        assert rows[f"/progress/{entity}"] == n_reports, entity
        assert timelines[f"/progress/{entity}"] == {"generation", "evaluations"}
    for j in range(1, N_OBJ + 1):
        assert rows[f"/objectives/iae{j}"] == n_reports
    hv = [c.to_record_batch().to_pydict() for c in
          RrdReader(path).stream().filter(content="/progress/hv", is_static=False).to_chunks()]
    gens = [g for c in hv for g in c["generation"]]
    values = [v[0] for c in hv for v in c["Scalars:scalars"]]
    assert gens == list(range(n_reports))
    np.testing.assert_allclose(values, 0.5 + 0.01 * np.arange(n_reports))
    objs = [c.to_record_batch().to_pydict() for c in
            RrdReader(path).stream().filter(content="/objectives/iae1", is_static=False).to_chunks()]
    assert all(len(v) == 2 for c in objs for v in c["Scalars:scalars"])  # [min, median]
    rows, timelines = temporal_rows(path)
    assert rows["/population/objectives"] == n_reports
    assert rows["/best/gains/kp"] == rows["/best/gains/kd"] == rows["/best/objectives"] == n_reports
    # the bar charts (built as one column) hold the best compromise's gains and objectives per generation
    data = synthetic_run(seed=7)  # as written by the fixture
    by_path = {}
    for chunk in RrdReader(path).stream().filter(content=["/best/gains/kd", "/best/objectives"], is_static=False):
        d = chunk.to_record_batch().to_pydict()
        for g, vs in zip(d["generation"], d["BarChart:values"]):
            by_path[(chunk.entity_path, g)] = np.asarray(vs[0]["buffer"])
    for gen, stats in data:
        g = stats.generation
        np.testing.assert_array_equal(by_path[("/best/gains/kd", g)], gen.X[stats.best][6:])
        np.testing.assert_array_equal(by_path[("/best/objectives", g)], gen.F[stats.best])
    assert "generation" in timelines["/population/objectives"]
    pts = [c.to_record_batch().to_pydict() for c in
           RrdReader(path).stream().filter(content="/population/objectives", is_static=False).to_chunks()]
    sizes = [len(p) for c in pts for p in c["Points3D:positions"]]
    assert sizes == [POP - 1] * n_reports  # the diverged individual is left out of the scatter
    # each generation's points are divided by that generation's largest value per axis
    first = np.asarray(pts[0]["Points3D:positions"][0])
    np.testing.assert_allclose(first.max(axis=0), 1.0)
    axes = [c.to_record_batch().to_pydict() for c in
            RrdReader(path).stream().filter(content="/population/axes", is_static=False).to_chunks()]
    labels = [lab for c in axes for lab in c["Arrows3D:labels"]]
    assert len(labels) == n_reports and [lab.split(" /")[0] for lab in labels[0]] == ["iae1", "iae2", "iae3"]
    for j in range(1, N_OBJ + 1):  # min / median relative to generation 0: 1 at the start
        for stat in ("min", "median"):
            rel = [c.to_record_batch().to_pydict() for c in RrdReader(path).stream().filter(
                content=f"/objectives_relative/{stat}/iae{j}", is_static=False).to_chunks()]
            assert [v for c in rel for v in c["Scalars:scalars"]][0] == [pytest.approx(1.0)]


def test_scatter_keeps_every_final_point_in_view(tmp_path, scenario, best):
    """A population that moves 10x further out than generation 0 (as real runs do): read back from
    the .rrd, every point of the final generation lies in the unit cube the scatter view's camera
    frames, and position x the logged axis scale gives the objective values back."""
    gains, sim = best
    rng = np.random.default_rng(3)
    tracker = rt.RerunTracker({})
    tracker.start(make_meta(tmp_path, n_gen=N_GEN))
    finals = None
    for g in range(N_GEN + 1):
        F = rng.uniform(0.1, 1.0, (POP, N_OBJ)) * (1 + 2.5 * g)  # generation 4: 11x generation 0
        div = np.zeros(POP, bool)
        X = rng.uniform(0, 100, (POP, 12))
        gen = Generation(g, POP * (g + 1), X, F, div, X, F, div, 0.1, 0.1)
        tracker.log_generation(gen, GenerationStats(g, POP * (g + 1), 0.5, 0.6, 3, 0, F.min(0), np.median(F, 0),
                                                    0.1, np.zeros(POP, int), 0))
        finals = F
    tracker.finish(RunResult(X, finals, div, ~div, POP * (N_GEN + 1), 1.0, 0.8), gains, sim, scenario)
    tracker.close()
    path = tmp_path / "run.rrd"
    chunks = [c.to_record_batch().to_pydict() for c in
              RrdReader(path).stream().filter(content="/population/objectives", is_static=False).to_chunks()]
    by_gen = {g: np.asarray(p) for c in chunks for g, p in zip(c["generation"], c["Points3D:positions"])}
    last = by_gen[N_GEN]
    assert last.shape == (POP, 3)
    assert np.all(last >= 0) and np.all(last <= 1.0 + 1e-6)       # inside the view: the unit cube
    axes = [c.to_record_batch().to_pydict() for c in
            RrdReader(path).stream().filter(content="/population/axes", is_static=False).to_chunks()]
    labels = {g: lab for c in axes for g, lab in zip(c["generation"], c["Arrows3D:labels"])}
    scale = np.array([float(lab.split(" / ")[1]) for lab in labels[N_GEN]])
    np.testing.assert_allclose(last * scale, finals[:, :3], rtol=2e-3)  # labels carry 3 significant digits
    box = static_values(path, "/population/bounds")
    np.testing.assert_allclose(box["Boxes3D:centers"][0][0], [0.5] * 3)
    np.testing.assert_allclose(box["Boxes3D:half_sizes"][0][0], [0.5] * 3)


def blueprint_values(path: Path) -> list:
    """Every value the blueprint store of an .rrd holds (flattened): its views, panels, timelines."""
    out = []

    def flat(v):
        if isinstance(v, (list, tuple)):
            for x in v:
                flat(x)
        elif isinstance(v, dict):
            for x in v.values():
                flat(x)
        else:
            out.append(v)

    reader = RrdReader(path)
    for bp in reader.blueprints():
        for chunk in reader.stream(store=bp).to_chunks():
            for key, values in chunk.to_record_batch().to_pydict().items():
                if "RowId" not in key:
                    flat(values)
    return out


def test_best_solution_is_its_own_recording_on_sim_time(recording):
    """The best solution opens drawn: its own recording (application id puma_bench_best, paired with the
    run's id), whose blueprint's time panel is on sim_time, while the run's is on generation and holds no
    simulation; the summary lists both files."""
    run_dir, tracker = recording
    best = run_dir / "run_best.rrd"
    assert tracker.best_path == best and tracker.recordings == (run_dir / "run.rrd", best)
    (rec,) = RrdReader(best).recordings()
    assert rec.application_id == "puma_bench_best" and rec.recording_id == tracker.recording_id + "-best"
    assert {b.application_id for b in RrdReader(best).blueprints()} == {"puma_bench_best"}
    assert "sim_time" in blueprint_values(best) and "generation" not in blueprint_values(best)
    assert "generation" in blueprint_values(run_dir / "run.rrd") and "sim_time" not in blueprint_values(
        run_dir / "run.rrd")
    entities = {c.entity_path for c in RrdReader(run_dir / "run.rrd").stream().to_chunks()}
    assert not {e for e in entities if e.startswith(("/sim", "/robot"))}
    name = static_values(best, "/__properties")["RecordingInfo:name"]
    assert name == [["unit / nsga2 + sbx_pm / seed 7 / best compromise"]]
    assert "Best compromise" in static_values(best, "/run/summary")["TextDocument:text"][0][0]
    assert "run_best.rrd" in static_values(run_dir / "run.rrd", "/run/summary")["TextDocument:text"][0][0]
    assert not list(run_dir.glob(".*tmp"))


def test_sim_time_timeline(recording, scenario, best):
    run_dir, _ = recording
    path = run_dir / "run_best.rrd"
    T = scenario.n_samples
    rows, timelines = temporal_rows(path)
    for j in range(1, 7):
        assert rows[f"/sim/angle/joint{j}"] == T + 1
        assert rows[f"/sim/velocity/joint{j}"] == T + 1
        assert rows[f"/sim/torque/joint{j}"] == T
        assert timelines[f"/sim/angle/joint{j}"] == {"sim_time"}
    for entity in ("/sim/abs_error", "/sim/iae_cumulative", "/robot/links", "/robot/end_effector/actual",
                   "/robot/frames/link1", "/robot/frames/flange"):
        assert rows[entity] == T + 1, entity
        assert timelines[entity] == {"sim_time"}
    # the cumulative IAE ends at the simulation's IAE; the bar chart holds it too
    cum = [c.to_record_batch().to_pydict() for c in
           RrdReader(path).stream().filter(content="/sim/iae_cumulative", is_static=False).to_chunks()]
    last = [v for c in cum for v in c["Scalars:scalars"]][-1]
    # (of the recorded trajectory: the first plant variant's; the objectives are the worst over the variants)
    np.testing.assert_allclose(last, best[1].iae_variants[0, 0], rtol=1e-9)
    torque = [c.to_record_batch().to_pydict() for c in
              RrdReader(path).stream().filter(content="/sim/torque/joint2", is_static=False).to_chunks()]
    first = [v for c in torque for v in c["Scalars:scalars"]][0]
    assert first[1] == pytest.approx(scenario.torque_limit[1]) and first[2] == pytest.approx(-scenario.torque_limit[1])
    times = [t for c in torque for t in c["sim_time"]]
    assert len(times) == T


def test_population_every_and_scatter_choice(tmp_path, scenario, best):
    write_run(tmp_path, scenario, best, settings={"population_every": 3, "scatter_objectives": [4, 5, 6]}, n_gen=7)
    rows, _ = temporal_rows(tmp_path / "run.rrd")
    assert rows["/population/objectives"] == 3 + 1  # generations 0, 3, 6 and the last, 7
    assert rows["/progress/hv"] == 8


def test_atomic_write_and_incomplete_run(tmp_path, scenario):
    tracker = rt.RerunTracker({"file": "rec.rrd"})
    tracker.start(make_meta(tmp_path))
    for gen, stats in synthetic_run(n_gen=2):
        tracker.log_generation(gen, stats)
    assert not (tmp_path / "rec.rrd").exists()
    assert tracker.tmp_path.exists() and tracker.tmp_path.parent == tmp_path
    tracker.close()   # no finish: a failed run still leaves a complete, readable file
    tracker.close()   # idempotent
    assert (tmp_path / "rec.rrd").is_file() and not tracker.tmp_path.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["rec.rrd"]   # no best solution: the run did not finish
    assert tracker.recordings == (tmp_path / "rec.rrd",)
    summary = static_values(tmp_path / "rec.rrd", "/run/summary")["TextDocument:text"][0][0]
    assert "incomplete" in summary
    rows, _ = temporal_rows(tmp_path / "rec.rrd", "Scalars:scalars")
    assert rows["/progress/hv"] == 3 and "/sim/angle/joint1" not in rows


def test_two_runs_in_one_process_do_not_mix(tmp_path, scenario, best):
    a = write_run(tmp_path / "a", scenario, best, seed=1)
    b = write_run(tmp_path / "b", scenario, best, seed=1)
    assert a.recording_id != b.recording_id
    assert recording_ids(a.path) == [a.recording_id] and recording_ids(b.path) == [b.recording_id]
    rows, _ = temporal_rows(b.path, "Scalars:scalars")
    assert rows["/progress/hv"] == N_GEN + 1
    c = rt.RerunTracker({"deterministic_id": False})
    c.start(make_meta(tmp_path / "a"))
    c.close()
    assert c.recording_id != a.recording_id


def test_merge_sweep(tmp_path, scenario, best):
    sweep = tmp_path / "sweep"
    ids = [write_run(sweep / f"{i}_seed={s}", scenario, best, seed=s).recording_id for i, s in enumerate((1, 2))]
    for i, (s, hv) in enumerate(((1, 0.61), (2, 0.64))):   # the summaries name the runs and pick the best
        d = sweep / f"{i}_seed={s}"
        (d / "summary.json").write_text(json.dumps(
            {"experiment": "unit", "algorithm": "nsga2", "operators": "sbx_pm", "seed": s, "final_archive_hv": hv,
             "files": {n: file_record(d / n) for n in ("run.rrd", "run_best.rrd")}}))
    out = merge_sweep(sweep)
    assert out == sweep / "sweep.rrd"
    merged = recording_ids(out)
    bests = [f"{i}-best" for i in ids]
    assert len(merged) == 5 and set(ids) | set(bests) < set(merged)   # runs, their best solutions, the comparison
    # in the file's order (what the viewer receives): each run and its best solution as found, then the
    # comparison, the one it opens on
    order = list(dict.fromkeys(store_order(out)))
    assert [rid for _, rid in order] == [ids[0], bests[0], ids[1], bests[1],
                                         next(iter(set(merged) - set(ids) - set(bests)))]
    assert [app for app, _ in order] == ["puma_bench_run", "puma_bench_best"] * 2 + ["puma_bench_sweep"]
    # the comparison: both runs' HV curves side by side under their full names, the best run's robot
    comp = merge_module.write_comparison(sorted(sweep.rglob("run.rrd")), tmp_path / "comparison.rrd", sweep)
    for i, s in enumerate((1, 2)):
        name = static_values(comp, f"/runs/archive_hv/run{i}")["SeriesLines:names"][0]
        assert name == [f"unit / nsga2 + sbx_pm / seed {s}"]
        got = [v[0] for c in RrdReader(comp).stream().filter(content=f"/runs/archive_hv/run{i}", is_static=False)
               for v in c.to_record_batch().to_pydict()["Scalars:scalars"]]
        np.testing.assert_allclose(got, 0.6 + 0.01 * np.arange(N_GEN + 1))
    rows, _ = temporal_rows(comp)
    assert rows["/best_run/robot/links"] == rows["/best_run/sim/angle/joint1"] == scenario.n_samples + 1
    assert "/best_run/robot/final_pose" in {c.entity_path for c in RrdReader(comp).stream().filter(is_static=True)}
    assert {b.application_id for b in RrdReader(out).blueprints()} == {"puma_bench_run", "puma_bench_best",
                                                                       "puma_bench_sweep"}
    # running it again does not swallow its own output; the CLI entry point works too
    proc = subprocess.run(
        [sys.executable, "-m", "puma_bench.tracking.merge", str(sweep), "-o", str(tmp_path / "m.rrd")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert set(recording_ids(tmp_path / "m.rrd")) == set(merged)
    assert not list(sweep.glob(".*tmp")) and not list(tmp_path.glob(".*tmp"))
    with pytest.raises(FileNotFoundError):
        merge_sweep(tmp_path / "empty_nonexistent")


def test_settings_validation():
    with pytest.raises(ValueError, match=r"unknown key 'tracking.populaton_every' .*did you mean population_every\?"):
        rt.RerunTracker({"populaton_every": 2})
    with pytest.raises(ValueError, match="scatter_objectives"):
        rt.RerunTracker({"scatter_objectives": [1, 1, 2]})
    with pytest.raises(ValueError, match="population_every"):
        rt.RerunTracker({"population_every": 0})
    with pytest.raises(ValueError, match="file"):
        rt.RerunTracker({"file": "sub/run.rrd"})
    tracker = rt.RerunTracker({"name": "rerun", "enabled": True})
    assert tracker.settings["file"] == "run.rrd"


def test_config_files_match_defaults():
    import yaml

    from puma_bench.core.paths import conf_dir

    rerun_cfg = yaml.safe_load((conf_dir() / "tracking" / "rerun.yaml").read_text())
    none_cfg = yaml.safe_load((conf_dir() / "tracking" / "none.yaml").read_text())
    assert rerun_cfg["enabled"] is True and none_cfg["enabled"] is False
    assert rt.RerunTracker(rerun_cfg).settings == rerun_cfg   # the file is complete: nothing added, nothing changed


def test_chain_geometry_generic(scenario):
    import pinocchio as pin

    model = scenario.plant_model
    q = np.vstack([scenario.reference.q_initial, scenario.reference.q_final])
    geo = rt.chain_geometry(model, q)
    data = model.createData()
    pin.forwardKinematics(model, data, q[1])
    pin.updateFramePlacements(model, data)
    np.testing.assert_allclose(geo["ee"][1], data.oMf[model.getFrameId("flange")].translation)
    assert set(geo["frames"]) == {f"link{i}" for i in range(1, 7)} | {"flange"}
    assert geo["links"].shape == (2, model.njoints - 1 + 1, 3, 3)  # one per joint + the flange
    # any pinocchio model: the sample manipulator (a different tree, other frame names)
    sample = pin.buildSampleModelManipulator()
    geo = rt.chain_geometry(sample, np.zeros((3, sample.nq)), end_effector="no_such_frame")
    assert geo["links"].shape[:2] == (3, sample.njoints - 1 + sum(
        f.type == pin.FrameType.OP_FRAME for f in sample.frames))
    assert np.isfinite(geo["ee"]).all()


def test_disable_analytics(tmp_path, monkeypatch, recording):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "cfg"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    monkeypatch.setenv("FORCE_RERUN_ANALYTICS", "1")
    path = rt.analytics_config_path()
    assert path == tmp_path / "cfg" / "rerun" / "analytics.json"
    assert rt.disable_analytics() is True
    assert "FORCE_RERUN_ANALYTICS" not in __import__("os").environ
    cfg = json.loads(path.read_text())
    assert cfg["analytics_enabled"] is False and cfg["config_file_path"] == str(path)
    assert rt.disable_analytics() is False  # already off: untouched
    path.write_text(json.dumps({**cfg, "analytics_enabled": True, "analytics_id": "keepme"}))
    assert rt.disable_analytics() is True
    cfg = json.loads(path.read_text())
    assert cfg["analytics_enabled"] is False and cfg["analytics_id"] == "keepme"
    # the rerun CLI itself reads that file and reports analytics off
    from puma_bench.tracking.merge import rerun_cli

    env = {**__import__("os").environ}
    proc = subprocess.run([str(rerun_cli()), "analytics", "config"], capture_output=True, text=True, env=env)
    assert proc.returncode == 0 and json.loads(proc.stdout)["analytics_enabled"] is False
    # ... and, so disabled, records no analytics events (a fresh config would queue a session file)
    proc = subprocess.run([str(rerun_cli()), "rrd", "verify", str(recording[0] / "run.rrd")],
                          capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    events = tmp_path / "data" / "rerun" / "analytics"
    assert not events.exists() or not any(events.iterdir())


def test_default_size_run_records_every_generation(tmp_path, scenario, best):
    """A default-size run (pop 100 x 100 generations), flushed in bulk every flush_every generations,
    still has one HV row per generation (the overhead itself is measured by puma_bench.checks.bench)."""
    gains, sim = best
    data = synthetic_run(n_gen=100, pop=100, seed=3)
    tracker = rt.RerunTracker({})
    tracker.start(make_meta(tmp_path, n_gen=100))
    for gen, stats in data:
        tracker.log_generation(gen, stats)
    gen = data[-1][0]
    tracker.finish(RunResult(gen.X, gen.F, gen.diverged, ~gen.diverged, gen.n_evals, 1.0, 0.8), gains, sim, scenario)
    tracker.close()
    rows, _ = temporal_rows(tracker.path, "Scalars:scalars")
    assert rows["/progress/hv"] == 101


def test_bar_chart_columns_match_per_row_bar_charts():
    import rerun as rr

    values = np.random.default_rng(1).uniform(0, 100, (5, 6))
    cols = rt.bar_chart_columns(values, abscissa=np.arange(1, 7), color=[1, 2, 3])
    by_name = {c.component_descriptor().component: c.as_arrow_array() for c in cols}
    for k, row in enumerate(values):
        for batch in rr.BarChart(row, abscissa=np.arange(1, 7), color=[1, 2, 3]).as_component_batches():
            name = batch.component_descriptor().component
            assert by_name[name][k].as_py() == [batch.as_arrow_array()[0].as_py()], name  # one per row


def test_light_recording_holds_the_progress_only(tmp_path, scenario, best):
    full = write_run(tmp_path / "0_seed=1", scenario, best, seed=1).path
    light = write_run(tmp_path / "1_seed=1", scenario, best, seed=1, light=True).path
    rows_full, _ = temporal_rows(full)
    rows_light, timelines = temporal_rows(light)
    assert set(rows_light) == {f"/progress/{e}" for e in
                               ("hv", "archive_hv", "evaluations", "diverged", "archive_size", "wall_time")}
    assert all(rows_light[e] == rows_full[e] == N_GEN + 1 for e in rows_light)
    assert timelines["/progress/hv"] == {"generation", "evaluations"}
    for entity in ("/progress/hv", "/progress/archive_hv"):   # the same values as the full recording's
        get = [[v for c in RrdReader(p).stream().filter(content=entity, is_static=False)
                for v in c.to_record_batch().to_pydict()["Scalars:scalars"]] for p in (full, light)]
        assert get[0] == get[1]
    assert "Light recording" in static_values(light, "/run/summary")["TextDocument:text"][0][0]
    # against the full run's recordings: its progress and its best solution's (the simulation, the robot)
    assert light.stat().st_size < (full.stat().st_size + (full.parent / "run_best.rrd").stat().st_size) / 5
    # job numbers from full_recordings on are light; null records every job in full
    assert [rt.is_light({"full_recordings": 2}, j) for j in range(4)] == [False, False, True, True]
    assert not rt.is_light({"full_recordings": None}, 10**6)
    with pytest.raises(ValueError, match="full_recordings"):
        rt.RerunTracker({"full_recordings": -1})
    # the sweep's Best run tab comes from the best run that has a full recording
    assert not (light.parent / "run_best.rrd").exists()   # a light run has no best solution's recording
    for i, hv in ((0, 0.61), (1, 0.64)):   # the light run has the higher HV
        d = tmp_path / f"{i}_seed=1"
        (d / "summary.json").write_text(json.dumps(
            {"experiment": "unit", "algorithm": "nsga2", "operators": "sbx_pm", "seed": 1, "final_archive_hv": hv,
             "files": {n: file_record(d / n) for n in ("run.rrd", "run_best.rrd") if (d / n).is_file()}}))
    comp = merge_module.write_comparison([full, light], tmp_path / "comparison.rrd", tmp_path)
    rows, _ = temporal_rows(comp)
    assert rows["/best_run/sim/angle/joint1"] == scenario.n_samples + 1


def series(path: Path, entity: str) -> list[tuple[int, int, list[float]]]:
    """(generation, evaluations, scalars) rows of ``entity`` in ``path``."""
    out = []
    for chunk in RrdReader(path).stream().filter(content=entity, is_static=False).to_chunks():
        d = chunk.to_record_batch().to_pydict()
        out += list(zip(d["generation"], d["evaluations"], d["Scalars:scalars"]))
    return sorted(out)


def test_comparison_groups_by_the_swept_keys(tmp_path, scenario, best):
    """Four runs of a sweep over pop_size x seed (their .hydra/overrides.yaml as Hydra writes them): two
    groups by pop_size, each a mean and a band beside the single runs, on both timelines; the best IAE
    sum over the archive per generation from each run's archive.parquet."""
    import pandas as pd

    from puma_bench.tracking.comparison import sweep_groups

    sweep = tmp_path / "sweep"
    runs = []
    for i, (pop, seed) in enumerate(((8, 1), (8, 2), (12, 1), (12, 2))):
        run_dir = sweep / f"{i}_pop_size={pop},seed={seed}"
        write_run(run_dir, scenario, best, seed=seed)
        (run_dir / ".hydra").mkdir()
        (run_dir / ".hydra" / "overrides.yaml").write_text(f"- experiment=smoke\n- pop_size={pop}\n- seed={seed}\n")
        # archived points found at evaluations 1, 9 and 20, with IAE sums 10, 6 and 3 (+ i)
        iae = np.array([[10.0], [6.0], [3.0]]) / 6 + i / 6
        pd.DataFrame({**{f"iae{j}": iae[:, 0] for j in range(1, 7)}, "found_at": [1, 9, 20]}).to_parquet(
            run_dir / "archive.parquet")
        runs.append(run_dir / "run.rrd")
    assert sweep_groups([r.parent for r in runs]) == (["pop_size"], ["pop_size=8", "pop_size=8", "pop_size=12",
                                                                     "pop_size=12"])
    comp = merge_module.write_comparison(runs, tmp_path / "comparison.rrd", sweep)
    (rec,) = RrdReader(comp).recordings()
    assert rec.application_id == "puma_bench_sweep"
    evals = [8, 16, 24, 32, 40]   # the synthetic runs' evaluations at generations 0..4
    # single runs: best IAE sum after each generation's evaluations (found at 1, 9, 20)
    for i in range(4):
        rows = series(comp, f"/runs/best_iae_sum/run{i}")
        assert [(g, e) for g, e, _ in rows] == list(zip(range(5), evals))
        np.testing.assert_allclose([v[0] for *_, v in rows], np.array([10, 6, 3, 3, 3]) + i)
        assert static_values(comp, f"/runs/best_iae_sum/run{i}")["SeriesLines:names"][0] == \
            [f"pop_size={8 if i < 2 else 12}, seed {1 + i % 2}"]
    # groups: the mean of their two runs and the band [lowest, highest]
    for k, first in ((0, 0), (1, 2)):
        mean = series(comp, f"/groups/best_iae_sum/g{k}/mean")
        np.testing.assert_allclose([v[0] for *_, v in mean], np.array([10, 6, 3, 3, 3]) + first + 0.5)
        band = series(comp, f"/groups/best_iae_sum/g{k}/band")
        low = np.array([10, 6, 3, 3, 3]) + first
        np.testing.assert_allclose([v for *_, v in band], np.c_[low, low + 1])
        hv = series(comp, f"/groups/archive_hv/g{k}/mean")
        assert [e for _, e, _ in hv] == evals
        np.testing.assert_allclose([v[0] for *_, v in hv], 0.6 + 0.01 * np.arange(N_GEN + 1))
        assert static_values(comp, f"/groups/archive_hv/g{k}/mean")["SeriesLines:names"][0] == \
            [f"pop_size={(8, 12)[k]} (mean of 2)"]
    # its layout: grouped by the swept key, opening on the evaluations timeline
    names = {v[0] for c in RrdReader(comp).stream(store=RrdReader(comp).blueprints()[0]).to_chunks()
             for key, vals in c.to_record_batch().to_pydict().items() if key.endswith("display_name")
             for v in vals if v}
    assert "best IAE sum over the archive, rad: mean and range per group (pop_size)" in names
    timelines = {v[0] for c in RrdReader(comp).stream(store=RrdReader(comp).blueprints()[0]).to_chunks()
                 for key, vals in c.to_record_batch().to_pydict().items() if key.endswith("TimePanelBlueprint:timeline")
                 for v in vals if v}
    assert timelines == {"evaluations"}
