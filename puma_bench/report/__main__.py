"""``python -m puma_bench.report <sweep or run folders...> [--out reports/<name>.md]``."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from puma_bench.core.settings import REPORT, ConfigError, parse_levels

from .loading import find_run_dirs, question_of
from .manifest import ReportOutputError
from .manifest import check as check_output
from .markdown import build_report
from .pooling import PoolingError


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="python -m puma_bench.report",
                                 description="Hypervolume statistics across runs, as markdown with figures and a CSV.")
    ap.add_argument("paths", nargs="+", type=Path, help="sweep or run folders (every run below them is read)")
    ap.add_argument("--out", type=Path, default=None, help="markdown file to write (default <first path>/report.md)")
    ap.add_argument("--compare", default=None,
                    help="comma-separated grouping factors to compare pairwise (default: the sweep's own, "
                         "from its multirun.yaml; else conf/config.yaml's)")
    ap.add_argument("--baseline", action="append", default=None, metavar="FACTOR=LEVEL",
                    help="level put second in every pair of that factor (default: the sweep's own, from its "
                         "multirun.yaml; else conf/config.yaml's)")
    ap.add_argument("--hv-scale", choices=("reference", "pooled"), default="reference",
                    help="reference: HV on the problem's reference point the runs record (default); pooled: on "
                         "the pooled front's ideal and nadir (reference point 1.1)")
    ap.add_argument("--hv-method", choices=("auto", "exact", "mc"), default="auto",
                    help="auto: exact if every set has <= --exact-max points, else Monte Carlo")
    ap.add_argument("--exact-max", type=int, default=100)
    ap.add_argument("--mc-samples", type=int, default=2 ** 17)
    ap.add_argument("--mc-seed", type=int, default=0)
    ap.add_argument("--min-runs", type=int, default=5, help="groups with fewer runs get no test")
    ap.add_argument("--no-simulate", action="store_true", help="skip re-simulating the best run")
    a = ap.parse_args(argv)
    try:   # the command line's question through the same rules as the config's (settings.REPORT)
        baseline = REPORT["baseline"](parse_levels(a.baseline, "--baseline"), "--baseline") \
            if a.baseline is not None else None
        compare = tuple(REPORT["compare"]([x for x in a.compare.split(",") if x], "--compare")) \
            if a.compare is not None else None
    except ConfigError as err:
        ap.error(str(err))
    for p in a.paths:
        if not p.exists():
            ap.error(f"no such folder: {p}")
    notes: list[str] = []  # said once the report is written: an error stays the only line
    # the question the first folder's sweep asked (else conf/config.yaml's), unless the command line says otherwise
    try:
        question = question_of(a.paths[0], say=notes.append if a.compare is None or a.baseline is None else None)
    except ConfigError as err:
        print(f"puma_bench.report: error: {err}", file=sys.stderr)
        return 2
    compare = tuple(question["compare"]) if compare is None else compare
    baseline = question["baseline"] if baseline is None else baseline

    if not find_run_dirs(a.paths):
        print(f"puma_bench.report: error: no run folders (summary.json, error.json or .hydra/) under "
              f"{', '.join(map(str, a.paths))}", file=sys.stderr)
        return 2
    if a.out is not None:
        try:   # a path the report may write: a .md, no file of the user's under its names (report.manifest)
            check_output(a.out)
        except ReportOutputError as err:
            print(f"puma_bench.report: error: {err}", file=sys.stderr)
            return 2
        anc = next((q for q in [a.out.absolute(), *a.out.absolute().parents] if q.exists()), None)
        if anc is not None and (
            anc == a.out.absolute() and anc.is_dir() or anc != a.out.absolute() and not anc.is_dir()
        ):
            print(f"puma_bench.report: error: --out {a.out}: {anc} is "
                  f"{'a folder' if anc.is_dir() else 'a file, not a folder'}; give a markdown file path",
                  file=sys.stderr)
            return 2
    command = "python -m puma_bench.report " + " ".join(shlex.quote(x) for x in argv)
    try:
        out = build_report(a.paths, a.out, compare=compare, baseline=baseline,
                           hv_scale=a.hv_scale, hv_method=a.hv_method,
                           exact_max=a.exact_max, mc_samples=a.mc_samples, mc_seed=a.mc_seed,
                           simulate=not a.no_simulate, min_runs=a.min_runs, command=command)
    except (PoolingError, ReportOutputError) as err:   # raised before the report writes anything
        print(f"puma_bench.report: error: {err}", file=sys.stderr)
        return 2
    for n in notes:
        print(f"puma_bench.report: note: {n}", file=sys.stderr)
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
