"""Assemble the report: the answer first (:mod:`.answer`, :mod:`.headline`), the appendices
(:mod:`.sections`, :mod:`.suite_page`), a folder of PNGs, the long table and the tests table: :func:`build_report`."""

from __future__ import annotations

import datetime as _dt
import shlex
import time
from pathlib import Path

import pandas as pd

from puma_bench.core.provenance import git_commit
from puma_bench.run.results import write_csv, write_text

from . import analysis as an
from . import comparisons as cp
from . import figures as fg
from . import grid as gr
from . import headline as hl
from . import manifest, suite
from . import statistics as st
from .answer import (
    baseline_points,
    baseline_sentences,
    baselines_md,
    design_lines,
    fixed_baseline_rows,
    footer,
    headline_question,
    headline_table,
    power_lines,
    reference_lines,
    relative_path,
    sensitivity_md,
)
from .format import table
from .loading import load_runs
from .sections import file_slug, section_md
from .suite_page import suite_headline, suite_md

# ------------------------------------------------------------------------------------ build_report

HEATMAP_INDICATORS = ("hv_archive", "igd_plus_archive")   # the grid's two pictures: front quality, HV and IGD+


def build_report(paths, out=None, *, compare=("operators",), baseline=None, hv_method: str = "auto",
                 hv_scale: str = "reference",
                 exact_max: int = 100, mc_samples: int = 2 ** 17, mc_seed: int = 0, simulate: bool = True,
                 min_runs: int = st.MIN_RUNS, command: str | None = None, title: str | None = None,
                 preamble: str = "", fixed_baselines: dict | None = None, grid: bool = False,
                 equivalence_margin: float = 0.06, problem_notes: dict | None = None,
                 figure_workers: int | str = "auto", design: str = "", appendix: dict | None = None,
                 loaded: tuple | None = None, stages: dict | None = None,
                 power: dict | None = None) -> Path:
    """Read every run below ``paths`` and write ``out`` (markdown: the answer first), its appendices
    ``<stem>_<section>.md`` (and ``<stem>_suite.md``, ``<stem>_commands.md``), ``<stem>_files/`` (PNGs),
    ``<stem>.csv`` (long format: run x indicator x budget) and ``<stem>_tests.csv`` (one row per test,
    the rows the headline cites) beside it. Returns the markdown path.

    ``out`` defaults to ``<first path>/report.md``. ``compare`` = grouping factors compared pairwise
    (groups differing only in that factor); ``baseline`` = {factor: level} put second in every pair
    (a factor without one: its levels in sorted order). A sweep's own question is in its
    multirun.yaml (:func:`.loading.sweep_question`). See :mod:`puma_bench.report` for the rules.

    Study extras: ``preamble`` (markdown after the design, e.g. the validity check's summary), ``design``
    (markdown opening the design section), ``appendix`` ({suffix: (what it holds, markdown)}: written as
    ``<stem>_<suffix>.md`` and linked), ``power`` ({a12, power, alpha}: the seeds the declared family needs,
    stated in the design), ``fixed_baselines`` ({(scenario, robot):
    {label: (n_obj,) objectives}}: per configuration, the share of runs that found a controller dominating
    each, and their HV as rows of the CSV), ``grid`` (accepted for the study: the heatmaps are drawn for
    any block of tests that forms a pop x gen grid), ``problem_notes`` ({"scenario / robot": text}
    stated in the answer, e.g. a failed validity check), ``loaded`` (:func:`.loading.load_runs` of ``paths``,
    read by the caller) and ``stages`` ({name: seconds} of the caller's work for the report, its loading among
    them: the first items of the report's time line).

    ``figure_workers``: processes that draw the PNGs while the report goes on (``auto``: one per core,
    at most 4, none on one core; 0: drawn here; :func:`.figures.drawing`). The files are the same bytes."""
    t_start = time.perf_counter()
    # the code's state before the report writes anything: regenerating a committed report in place
    # overwrites tracked files, which must not mark the code that made it as modified
    commit = git_commit(mark_dirty=True)
    paths = [Path(p) for p in (paths if isinstance(paths, (list, tuple)) else [paths])]
    out = Path(out) if out is not None else paths[0] / "report.md"
    manifest.check(out, sources=paths)   # before anything is read or written: never a file it did not make
    files_dir = manifest.files_dir(out)
    rel = files_dir.name
    opts = an.Options(compare=tuple(compare), hv_scale=hv_scale, hv_method=hv_method, exact_max=exact_max,
                      mc_samples=mc_samples, mc_seed=mc_seed, simulate=simulate, min_runs=min_runs)
    if baseline is not None:
        opts.baseline.update(baseline)
    if grid and "operators" not in opts.baseline:   # before anything is read or written
        raise ValueError("the grid view compares each operator family with a baseline family: give "
                         "baseline={'operators': LEVEL}")
    if command is None:
        command = (
            "python -m puma_bench.report "
            + " ".join(shlex.quote(str(p)) for p in paths)
            + f" --out {shlex.quote(str(out))}"
        )
        if tuple(compare) != ("operators",):
            command += " --compare " + ",".join(compare)
        if hv_method != "auto":
            command += f" --hv-method {hv_method}"
        if hv_scale != "reference":
            command += f" --hv-scale {hv_scale}"
    timings: dict = dict(stages or {})   # the caller's own stages before (s): the study's loading, validity

    workers = fg.figure_workers() if figure_workers == "auto" else int(figure_workers)
    appendices: list[tuple[str, str]] = []   # (file name, what it holds)
    # figures drawn by worker processes (forked now) while the rest is analysed and written
    with fg.drawing(workers) as in_workers:
        t0 = time.perf_counter()
        runs, skipped = loaded if loaded is not None else load_runs(paths)
        if loaded is None:
            timings["loading"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        uncompared = an.grouping(runs, opts)   # config keys the runs vary beyond the compared factors
        switched = []
        if uncompared and all(len({str(r.get(k)) for r in runs}) < 2 for k in opts.compare):
            # the compared factors have one level here: the keys the runs do vary are the question
            switched, opts.compare, uncompared = list(opts.compare), tuple(uncompared), []
            an.grouping(runs, opts)
        sections = an.analyse(runs, opts)
        tests = hl.tests_table([c for sec in sections for c in sec.comparisons])
        rtests = hl.tests_table(hl.random_search_tests(sections, opts))
        timings["indicators and statistics"] = time.perf_counter() - t0
        # only now, after the runs passed every check (e.g. the pooling rule), is anything written
        out.parent.mkdir(parents=True, exist_ok=True)
        names = [out.name] + [out.stem + s for s in (".csv", "_tests.csv", "_random_tests.csv", "_baselines.csv",
                                                     "_commands.md", "_suite.md")]
        names += [f"{out.stem}_{file_slug(k)}.md" for k in (appendix or {})]
        names += [f"{out.stem}_{sec.slug}.md" for sec in sections]
        prev = manifest.claim(out, names)   # the manifest first: a report killed half-way owns what it wrote

        heat = []
        for (prob, backend, algo, a, b), g in gr.grid_blocks(tests):
            for ind in HEATMAP_INDICATORS:
                name = file_slug(f"grid_{prob}_{algo}_{a}_vs_{b}_{ind}") + ".png"
                label = cp.COMPARED[ind][0]
                p = gr.heatmap(g, ind, files_dir / name, f"{label}: P({a} better than {b}) per cell, "
                                                         f"Holm ▲▼\n{prob}, {algo} ({backend})")
                if p is not None:
                    heat.append(f"![{label} grid {a} vs {b}, {prob} {algo}]({rel}/{name})")
        baselines = baseline_points(sections, fixed_baselines or {})
        shares = hl.baseline_shares(sections, baselines)

        for suffix, (what, text) in (appendix or {}).items():
            name = f"{out.stem}_{file_slug(suffix)}.md"
            write_text(f"Back to [the report]({out.name}).\n\n{text}\n", out.parent / name)
            appendices.append((name, what))
        for sec in sections:   # the per-problem detail: an appendix each
            name = f"{out.stem}_{sec.slug}.md"
            write_text("\n".join([f"# {sec.name}: detail\n", f"Back to [the report]({out.name}).\n"]
                                  + section_md(sec, files_dir, rel, opts, timings)) + "\n", out.parent / name)
            appendices.append((name, f"{sec.name}: normalisation, per-group quality, anytime HV, every test, "
                                     "figures, best run"))
        t0 = time.perf_counter()
        cells = suite.build_suite(sections, opts)
        if suite.problem_count(sections) >= suite.MIN_PROBLEMS:
            name = f"{out.stem}_suite.md"
            write_text("\n".join([f"Back to [the report]({out.name}).\n"]
                                  + suite_md(cells, sections, files_dir, rel, opts)) + "\n", out.parent / name)
            appendices.append((name, "the suite across problems (ranks, ECDF)"))
        timings["suite"] = time.perf_counter() - t0
        t_wait = time.perf_counter()
    if in_workers:
        timings["waiting for the figure workers"] = time.perf_counter() - t_wait

    t0 = time.perf_counter()   # the tables after the figures: a figure's error leaves no new CSV
    df, dropped = an.long_table(sections, out.parent)
    fixed_rows = fixed_baseline_rows(sections, fixed_baselines or {})
    if fixed_rows:
        df = pd.concat([df, pd.DataFrame([{k: v for k, v in r.items() if k not in ("best", "beaten_by", "n_runs")}
                                          for r in fixed_rows])], ignore_index=True)
    csv = out.with_suffix(".csv")
    write_csv(df, csv, index=False)
    tests_csv = out.with_name(out.stem + "_tests.csv")
    write_csv(tests, tests_csv)
    if not rtests.empty:
        write_csv(rtests, out.with_name(out.stem + "_random_tests.csv"))
    if not shares.empty:
        write_csv(shares, out.with_name(out.stem + "_baselines.csv"), index=False)
    timings["csv"] = time.perf_counter() - t0

    H = [f"# {title or 'Comparison report'}: {', '.join(relative_path(p, out.parent) for p in paths)}\n"]
    if switched:
        H.append(f"**Compared: {', '.join(f'`{k}`' for k in opts.compare)}**, the key(s) these runs vary; "
                 f"{', '.join(f'`{k}`' for k in switched)} (the question asked) has one level here.\n")
    if uncompared:   # said first: what the sweep varied and this report does not compare
        it = "it" if len(uncompared) == 1 else "them"
        H.append(f"**Not compared: {', '.join(f'`{k}`' for k in uncompared)}.** The runs vary in "
                 f"{'this key' if len(uncompared) == 1 else 'these keys'} too; the report groups by {it} (never "
                 f"pools over {it}) but compares only {', '.join(f'`{k}`' for k in opts.compare)}: give `--compare "
                 f"{','.join(uncompared)}` to compare {it}.\n")
    H += [
         f"Generated {_dt.datetime.now().isoformat(timespec='seconds')} by `puma_bench.report` from "
         f"{len(runs)} complete runs. Tests: [{tests_csv.name}]({tests_csv.name}) (row r = *row r* below).\n"]
    H += reference_lines(sections)
    H.append(f"## The answer: {headline_question(opts)}\n")
    if heat:
        H += [" ".join(heat[i:i + 2]) + "\n" for i in range(0, len(heat), 2)]
    said = [f"{k}: {v}." for k, v in (problem_notes or {}).items()]
    top = suite.headline_cell(cells)
    if top is not None:   # the suite's own question (its tests across problems: the suite appendix)
        said.append(f"Suite: {suite_headline(top)}")
    said += baseline_sentences(shares)
    H += [f"{i}. {x}" for i, x in enumerate(hl.sentences(tests, rtests, said), 1)] + [""]
    H += hl.family_lines(tests, opts.alpha) + hl.family_lines(rtests, opts.alpha)
    H += ["", hl.equivalence_line(tests, equivalence_margin) + "\n"]
    H += headline_table(tests)
    H += sensitivity_md(tests)
    H.append("## Design\n")
    if design:
        H.append(design)
    H += design_lines(sections, tests, opts)
    if power:
        H += power_lines(tests, power)
    if preamble:
        H.append(preamble)
    H += baselines_md(shares)
    H.append("## Runs\n")
    H.append(
        f"{len(runs) + len(skipped)} run folders found, **{len(runs)} complete** and used, "
        f"**{len(skipped)} left out** (incomplete, failed, or a duplicate of a run already counted). "
        "Sections (never pooled): "
        + (", ".join(f"`{s.name}` ({len(s.results)} runs)" for s in sections) or "none")
        + ".\n"
    )
    if skipped:
        H.append(table(["run folder", "reason", "error.json"],
                       [[f"`{relative_path(s.path, out.parent)}`", s.reason, s.error or "—"] for s in skipped[:20]]))
        if len(skipped) > 20:
            H.append(f"... and {len(skipped) - 20} more.\n")
    cmd_name = f"{out.stem}_commands.md"
    cmds = sorted({str(r.summary.get("command")) for r in runs if r.summary.get("command")})
    write_text(f"Back to [the report]({out.name}).\n\n# Commands that produced the runs ({len(cmds)} distinct)"
               "\n\n```\n" + "\n".join(cmds) + "\n```\n", out.parent / cmd_name)
    appendices.append((cmd_name, "the commands that produced the runs"))
    H.append("## Appendices\n")
    H += [f"- [{n}]({n}): {what}" for n, what in appendices]
    H.append(f"- [{csv.name}]({csv.name}): the long table, one row per run × indicator × budget ({len(df)} rows"
             + (f"; {dropped} non-finite values left out" if dropped else "") + ")\n")
    total = time.perf_counter() - t_start + sum((stages or {}).values())
    F = [f"Report time: {total:.1f} s (" + ", ".join(f"{k} {v:.1f} s" for k, v in timings.items()) + ").\n"]
    F += footer(sections, runs, command, opts, commit)
    write_text("\n".join(H + [""] + F) + "\n", out)
    written = [out.name, csv.name, tests_csv.name] + [n for n, _ in appendices]
    written += ([] if rtests.empty else [out.stem + "_random_tests.csv"]) + ([] if shares.empty else
                                                                            [out.stem + "_baselines.csv"])
    manifest.finish(out, prev, written)
    return out
