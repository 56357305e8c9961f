"""Take the screenshots of docs/recording.md: a run's recording and its best solution's (docs/rerun_run.png,
docs/rerun_sim.png) and a sweep's comparison view (docs/rerun_sweep.png).

    .venv/bin/python docs/screenshot.py [--rrd experiments/.../run.rrd] [--sweep experiments/<exp>/<time>]
                                        [--shot-python PYTHON_WITH_SELENIUM]

Without ``--rrd`` it first records a small demo run (a plain mutation + non-dominated-sorting loop
with the real batched evaluation; no MOEA library) with :class:`RerunTracker`. It then serves the
recording (a copy holding only the layout wanted, see :func:`with_blueprint`) with the SDK's own
``rerun`` binary (``--serve-web`` on 127.0.0.1, free ports), opens it
in headless Chromium driven by selenium (the test extra's; another python with ``--shot-python``) with all
host names except 127.0.0.1 unresolvable (no network, the viewer's telemetry cannot leave), waits
for the software rasteriser, and saves a PNG per layout: the recording's own blueprint (Progress
tab) and the run's best-solution recording (``run_best.rrd``) in its own layout, on ``sim_time``; with
``--sweep`` also the sweep's ``sweep.rrd`` itself, which opens on its comparison recording. It exits
with status 1, naming the files, when two shots come out (nearly) identical or blank: a blueprint
that was ignored. Steps and requirements: docs/screenshot.md.
"""

from __future__ import annotations

import argparse
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from puma_bench.testing.servers import stop, wait_for_port

DOCS = Path(__file__).resolve().parent

SHOOT = r'''
import sys, tempfile, time
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
url, png, wait, size = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
opts = webdriver.ChromeOptions()
for arg in ("--no-sandbox", "--disable-gpu", "--headless", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run",
            "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
            "--user-data-dir=" + tempfile.mkdtemp(prefix="puma_bench_chromium_"),
            "--window-size=" + size.replace("x", ",")):
    opts.add_argument(arg)
opts.binary_location = "/usr/bin/chromium"
driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
try:
    driver.get(url)
    time.sleep(wait)
    driver.save_screenshot(png)
finally:
    driver.quit()
'''


def demo_run(run_dir: Path, pop: int = 60, n_gen: int = 40, seed: int = 0) -> Path:
    """Record a small real optimisation (realistic scenario) into ``run_dir/run.rrd``."""
    from puma_bench.dynamics.simulation import closed_loop
    from puma_bench.indicators.hypervolume import hypervolume
    from puma_bench.indicators.metrics import best_compromise
    from puma_bench.indicators.pareto import nondominated_ranks
    from puma_bench.model.scenario import load_scenario
    from puma_bench.optimise.backends.base import Generation, RunResult
    from puma_bench.problem.problem import batch_problem
    from puma_bench.tracking.base import GenerationStats, RunMeta
    from puma_bench.tracking.rerun_tracker import RerunTracker

    sc = load_scenario("realistic")
    problem = batch_problem(sc)
    rng = np.random.default_rng(seed)
    n = sc.n_joints
    names_x = [f"kp{j}" for j in range(1, n + 1)] + [f"kd{j}" for j in range(1, n + 1)]
    names_f = [f"iae{j}" for j in range(1, n + 1)]
    meta = RunMeta(run_dir, "readme_demo", "mutation_nds", "gaussian", "builtin", seed, sc.name, sc.robot,
                   pop, n_gen, f"# docs/screenshot.py demo\nscenario: {sc.name}\npop_size: {pop}\nn_gen: {n_gen}\n"
                   "algorithm: (mu + lambda), Gaussian mutation, non-dominated sorting\n", names_x, names_f)
    tracker = RerunTracker({"population_every": 1})
    tracker.start(meta)
    t0 = time.perf_counter()
    lo, hi = problem.xl, problem.xu      # the optimiser's variables (realistic: the stable space's unit squares)
    X = rng.uniform(lo, hi, (pop, 2 * n))
    F, div = problem.evaluate(X)
    archive = np.empty((0, n))
    n_evals = pop
    newF, newdiv = F, div
    for g in range(n_gen + 1):
        if g > 0:
            parents = X[rng.integers(0, pop, pop)]
            kids = np.clip(parents + rng.normal(0, 0.06, parents.shape) * (hi - lo) * (rng.random(parents.shape) < 0.3),
                           lo, hi)
            kF, kdiv = problem.evaluate(kids)
            n_evals += pop
            newF, newdiv = kF, kdiv
            allX, allF, alldiv = np.r_[X, kids], np.r_[F, kF], np.r_[div, kdiv]
            r = nondominated_ranks(allF)
            order = np.lexsort((np.sum(allF / sc.hv_reference, 1), r))[:pop]
            X, F, div = allX[order], allF[order], alldiv[order]
        ok = newF[~newdiv]
        archive = np.r_[archive, ok]
        archive = archive[nondominated_ranks(archive) == 0]
        rank = nondominated_ranks(F)
        stats = GenerationStats(
            generation=g, n_evals=n_evals, hv=hypervolume(F[rank == 0], sc.hv_reference),
            archive_hv=hypervolume(archive, sc.hv_reference), archive_size=len(archive),
            n_diverged=int(newdiv.sum()), f_min=F.min(0), f_median=np.median(F, 0),
            wall_time=time.perf_counter() - t0, rank=rank, best=best_compromise(F),
        )
        gains = problem.decode(X)         # the tracker shows gains
        gen = Generation(g, n_evals, gains, F, div, gains, newF, newdiv, stats.wall_time, stats.wall_time)
        tracker.log_generation(gen, stats)
    best = problem.decode(X)[best_compromise(F)]
    sim = closed_loop(sc, best[None, :], record=True)
    result = RunResult(problem.decode(X), F, div, nondominated_ranks(F) == 0, n_evals, time.perf_counter() - t0, 0.0)
    tracker.finish(result, best, sim, sc)
    tracker.close()
    return tracker.path


def with_blueprint(rrd: Path, blueprint, out: Path) -> Path:
    """A copy of the recording ``rrd`` whose only blueprint is ``blueprint``. (Serving a .rbl next to
    the recording raced with the recording's own blueprint: one shot in three showed the wrong tab.)"""
    import rerun as rr
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    (rec,) = reader.recordings()
    # the recording's own application id: the blueprint binds to it (puma_bench.tracking.rerun_setup)
    st = rr.RecordingStream(rec.application_id, recording_id=rec.recording_id, send_properties=False)
    st.save(out)
    st.send_chunks(reader.stream())
    st.send_blueprint(blueprint, make_active=True, make_default=True)
    st.flush()
    st.disconnect()
    return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def shoot(rrd: Path, png: Path, shot_python: str, *, blueprint: Path | None = None, wait: float = 40.0,
          size: str = "1600x1000") -> Path:
    """Serve ``rrd`` (and an optional .rbl) with the rerun web viewer and screenshot it into ``png``."""
    from puma_bench.tracking.merge import rerun_cli
    from puma_bench.tracking.rerun_tracker import disable_analytics

    disable_analytics()
    web, grpc = free_port(), free_port()
    files = [str(rrd)] + ([str(blueprint)] if blueprint else [])
    server = subprocess.Popen(
        [str(rerun_cli()), "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web),
         "--port", str(grpc), *files],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )
    try:
        wait_for_port(web)
        url = f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy"
        png.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run([shot_python, "-c", SHOOT, url, str(png), str(wait), size], check=True)
    finally:
        stop(server)
    return png


def check_distinct(pngs: list[Path], min_diff: float = 0.01) -> list[str]:
    """Problems with a set of screenshots: one that is blank (a single colour: the viewer had not
    drawn yet), or two whose mean absolute pixel difference is below ``min_diff`` (of full scale):
    the same layout twice. Empty list: all good."""
    from matplotlib.image import imread

    imgs = {p: np.asarray(imread(p), dtype=float)[..., :3] for p in pngs}
    problems = [f"{p} is blank" for p, im in imgs.items() if float(im.std()) < 0.02]
    for i, a in enumerate(pngs):
        for b in pngs[i + 1:]:
            A, B = imgs[a], imgs[b]
            if A.shape != B.shape:
                continue
            # the tab bar (4-7 % of the height, under the top bar) shows which tab is active: the
            # same strip means the same tab, however much the data in the views differ
            h = A.shape[0]
            strip = slice(int(0.04 * h), int(0.07 * h))
            if float(np.abs(A - B).mean()) < min_diff or float(np.abs(A[strip] - B[strip]).max()) == 0.0:
                problems.append(f"{a} and {b} show the same layout")
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rrd", type=Path, help="recording to show (default: record a demo run)")
    parser.add_argument("--sweep", type=Path, help="sweep folder: also shoot its comparison view (rerun_sweep.png)")
    parser.add_argument("--out", type=Path, default=DOCS, help="folder for the PNGs (default docs/)")
    parser.add_argument("--shot-python", default=sys.executable,
                        help="python with selenium (default this one: selenium is in the test extra)")
    parser.add_argument("--wait", type=float, default=40.0, help="s to let the software rasteriser render")
    parser.add_argument("--size", default="1600x1000", help="browser window, WxH")
    args = parser.parse_args(argv)

    from puma_bench.tracking.rerun_blueprint import best_blueprint, make_blueprint
    from puma_bench.tracking.rerun_setup import best_path

    work = Path(tempfile.mkdtemp(prefix="puma_bench_shot_"))
    try:
        rrd = args.rrd or demo_run(work / "demo_run")
        print(f"recording: {rrd}")
        # the layouts of the current code, sent into a copy of each recording (an older recording's own
        # blueprint is overridden): the run's Progress tab on generation, its best solution on sim_time
        from rerun.chunk import RrdReader

        best = best_path(rrd)
        static = {c.entity_path for c in RrdReader(rrd).stream().filter(is_static=True).to_chunks()}
        names = sorted((e.split("/")[2] for e in static if e.startswith("/objectives/")),
                       key=lambda s: (len(s), s))
        n_joints = sum(1 for c in RrdReader(best).stream().filter(is_static=True).to_chunks()
                       if c.entity_path.startswith("/sim/angle/"))
        for src, layout, png in ((rrd, make_blueprint(names, n_joints, names[:3]), "rerun_run.png"),
                                 (best, best_blueprint(n_joints), "rerun_sim.png")):
            copy = with_blueprint(src, layout, work / f"shot_{png}.rrd")
            shoot(copy, args.out / png, args.shot_python, wait=args.wait, size=args.size)
        shots = [args.out / "rerun_run.png", args.out / "rerun_sim.png"]
        if args.sweep:
            from puma_bench.tracking.merge import merge_sweep

            # the sweep's own sweep.rrd, as a user opens it (it opens on its comparison, the last recording);
            # merged into the temporary folder if the sweep has none (a user's folder is not written to)
            merged = args.sweep / "sweep.rrd"
            if not merged.is_file():
                merged = merge_sweep(args.sweep, work / "sweep.rrd")
            shoot(merged, args.out / "rerun_sweep.png", args.shot_python, wait=args.wait, size=args.size)
            shots.append(args.out / "rerun_sweep.png")
        problems = check_distinct(shots)
        if problems:
            print("screenshot: " + "; ".join(problems) + " (raise --wait, or check the blueprint)", file=sys.stderr)
            return 1
        print(f"wrote {', '.join(map(str, shots))}")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
