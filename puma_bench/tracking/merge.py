"""Merge the rerun recordings of a sweep into one file: ``python -m puma_bench.tracking.merge <sweep_dir>``.

Every ``run.rrd`` under the sweep folder stays its own recording (its own recording id, name and
blueprint; application id ``puma_bench_run``, light ones ``puma_bench_run_light``), followed by its best
solution's ``run_best.rrd`` (``puma_bench_best``, on ``sim_time``) where the run has one, so the viewer
lists the runs side by side. Last comes one more recording, the sweep's **comparison**
(:mod:`.comparison`, application id ``puma_bench_sweep``, so that its layout is its own), which is
the one the viewer opens on: it selects each recording as it arrives.
The files are joined by the rerun CLI shipped with the SDK (``rerun rrd filter`` with no filter: it
copies every input's messages in the order given, into one file with one footer; plain concatenation
of ``.rrd`` files is not a valid file, and ``rerun rrd merge`` writes the stores in a random order, so
that the viewer opened on any run). The result is written to a temporary name and renamed, then read
back to check that every run's recording id is present.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

from .comparison import write_comparison
from .rerun_setup import DEFAULTS, best_of, disable_analytics, verify_recording

__all__ = ["best_of", "find_runs", "merge_sweep", "recording_ids", "rerun_cli", "write_comparison"]


def rerun_cli() -> Path:
    """The ``rerun`` binary of the installed SDK (``$RERUN_CLI_PATH`` overrides, as in ``rerun_cli``)."""
    if "RERUN_CLI_PATH" in os.environ:
        return Path(os.environ["RERUN_CLI_PATH"])
    import rerun_cli

    exe = Path(rerun_cli.__file__).with_name("rerun.exe" if sys.platform.startswith("win") else "rerun")
    if not exe.is_file():
        raise FileNotFoundError(f"the rerun CLI is not at {exe} (is rerun-sdk installed?)")
    return exe


def recording_ids(path: Path | str) -> list[str]:
    """Recording ids (not blueprints) stored in an ``.rrd`` file."""
    from rerun.chunk import RrdReader

    return [s.recording_id for s in RrdReader(path).recordings()]


def find_runs(sweep_dir: Path | str, name: str = DEFAULTS["file"], exclude: Path | None = None) -> list[Path]:
    """Every ``<name>`` below ``sweep_dir``, sorted (the merged output itself excluded)."""
    sweep_dir = Path(sweep_dir)
    found = sorted(p for p in sweep_dir.rglob(name) if p.is_file())
    if exclude is not None:
        found = [p for p in found if p.resolve() != Path(exclude).resolve()]
    return found


def merge_sweep(sweep_dir: Path | str, out: Path | str | None = None, *, name: str = DEFAULTS["file"]) -> Path:
    """Merge every ``run.rrd`` under ``sweep_dir`` into ``out`` (default ``<sweep_dir>/sweep.rrd``).

    Raises FileNotFoundError if there is no run recording, RuntimeError if a run is corrupt (its files
    differ from its summary.json's checksums, or a recording is cut), the CLI fails or a recording id
    is missing from the result. Returns the output path.
    """
    from puma_bench.run import results

    disable_analytics()
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise FileNotFoundError(f"no sweep folder {sweep_dir}")
    out = Path(out) if out is not None else sweep_dir / "sweep.rrd"
    runs = find_runs(sweep_dir, name, exclude=out)
    if not runs:
        raise FileNotFoundError(f"no {name} under {sweep_dir}")
    bad = []
    for run in runs:
        status, reason = results.run_status(run.parent)
        if status == "corrupt":
            bad.append(f"{run.parent.name}: {reason}")
        elif status != "complete":   # a failed run's recording is kept, but only if it reads to its end
            try:
                verify_recording(run)
            except (OSError, RuntimeError) as exc:
                bad.append(f"{run.parent.name}: {name}: {' '.join(str(exc).split())[:200]}")
    if bad:
        raise RuntimeError(f"corrupt run(s), not merged (re-run the sweep to recompute them): {'; '.join(bad)}")
    files = [f for run in runs for f in (run, *best_of(run))]   # each run, then its best solution
    expected = {rid for f in files for rid in recording_ids(f)}
    out.parent.mkdir(parents=True, exist_ok=True)
    results.remove_stale_tmp(out.parent)   # a killed merge's leftovers (dead pid, our pattern only)
    tmp = results.tmp_path(out)
    comparison = results.tmp_path(out.with_name(f"{out.name}.comparison"))
    try:
        write_comparison(runs, comparison, sweep_dir)
        expected |= set(recording_ids(comparison))
        proc = subprocess.run(
            # the comparison last: the viewer selects each recording as it arrives, so the last one is
            # what a sweep.rrd opens on (tests/tracking/test_browser.py sees it in the web viewer)
            [str(rerun_cli()), "rrd", "filter", *map(str, files), str(comparison), "-o", str(tmp)],
            capture_output=True, text=True,
        )
        if proc.returncode != 0:
            raise RuntimeError(f"rerun rrd filter failed ({proc.returncode}):\n{proc.stderr.strip()}")
        missing = expected - set(recording_ids(tmp))
        if missing:
            raise RuntimeError(f"merged file lacks recording(s) {sorted(missing)}")
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
        comparison.unlink(missing_ok=True)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m puma_bench.tracking.merge",
        description="Combine every run.rrd of a sweep into one .rrd (one recording per run).",
    )
    parser.add_argument("sweep_dir", type=Path, help="sweep folder, e.g. experiments/<experiment>/<date_time>")
    parser.add_argument("-o", "--output", type=Path, default=None, help="output file (default <sweep_dir>/sweep.rrd)")
    parser.add_argument("--name", default=DEFAULTS["file"], help="recording file name to collect (default run.rrd)")
    args = parser.parse_args(argv)
    try:
        path = merge_sweep(args.sweep_dir, args.output, name=args.name)
    except (FileNotFoundError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    n = len(recording_ids(path))
    print(f"{path}: {n} recording(s); open with: rerun {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
