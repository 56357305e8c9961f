"""The report's first page, beside the sentences of :mod:`.headline`: the question, the scale, the headline
table, the scale sensitivity, the design, the power, the baselines, and the reproducibility footer."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from puma_bench.core import cpu_target
from puma_bench.core.provenance import package_versions

from . import analysis as an
from . import comparisons as cp
from . import headline as hl
from .format import table
from .power import rank_sum_power, seeds_for_power

REPORT_PACKAGES = (
    "puma-bench",
    "numpy",
    "scipy",
    "pandas",
    "pyarrow",
    "pymoo",
    "moocore",
    "matplotlib",
    "numba",
    "pin",
)



def headline_question(opts) -> str:
    """The question the headline answers, from the compared factor and its baseline (command line)."""
    factor = opts.compare[0] if opts.compare else None
    base = opts.baseline.get(factor) if factor else None
    if factor is None:
        return "nothing compared"
    return f"does each {factor} level beat `{base}`?" if base else f"how do the {factor} levels compare?"




def footer(sections, runs, command: str, opts, commit: str | None) -> list[str]:
    L = ["## Reproducibility\n"]
    L.append(f"Report command: `{command}`\n")
    versions = package_versions(REPORT_PACKAGES)
    commit = commit or "unknown (not a git checkout, or no git)"
    L.append(f"Report made by puma_bench git commit `{commit}`, Python {versions.pop('python')}, " +
             ", ".join(f"{p} {versions.get(p, 'not installed')}" for p in REPORT_PACKAGES) + ".\n")
    commits = sorted({str(r.summary.get("git_commit", "unknown")) for r in runs})
    L.append(f"Runs made by git commit(s): {', '.join(f'`{c}`' for c in commits) or 'none'}.\n")
    targets = sorted({str(r.summary.get("cpu_target", "not recorded")) for r in runs})
    L.append(f"CPU target of the runs' arithmetic (puma_bench.core.cpu_target; `{cpu_target.TARGET}` gives the "
             f"same bits on every x86-64 host with AVX2 and FMA): {', '.join(f'`{t}`' for t in targets) or 'none'}."
             + (" The runs were made on different targets: re-running one may not give its bits." if len(targets) > 1
                else "") + "\n")
    vers: dict = {}
    for r in runs:
        v = r.summary.get("versions")
        if isinstance(v, dict):
            for k, x in v.items():
                vers.setdefault(str(k), set()).add(str(x))
    if vers:
        L.append("Package versions recorded by the runs:\n")
        L.append(table(["package", "version(s)"], [[k, ", ".join(sorted(v))] for k, v in sorted(vers.items())]))
    return L



def relative_path(p, root: Path) -> str:
    """``p`` relative to ``root`` (committed files name no machine's paths)."""
    try:
        return os.path.relpath(Path(p).absolute(), Path(root).absolute())
    except ValueError:   # another drive (Windows)
        return str(p)


def reference_lines(sections) -> list[str]:
    out = []
    for sec in sections:
        if sec.norm is None:
            continue
        if sec.norm.kind == "reference":
            ref = ", ".join(f"{x:.4g}" for x in sec.norm.nadir)
            out.append(f"- **{sec.name}**: HV = the dominated fraction of [0, r] (in [0, 1], exact, moocore) with r "
                       f"= ({ref}) rad: {sec.norm.source}.")
        else:
            out.append(f"- **{sec.name}**: HV on the {sec.norm.source} (the runs record no common reference point).")
        if sec.hv_method == "mc":
            ses = [r.hv_archive_se for r in sec.results]
            out[-1] += f" Monte Carlo HV ({sec.mc_samples} points): s.e. up to {max(ses):.2g}."
    return out + [""] if out else out


def headline_table(tests) -> list[str]:
    if tests is None or tests.empty:
        return []
    L = ["Per problem, cell and pair: for each indicator the first level's verdict (▲ better, ▼ worse, Holm-"
         "significant; = undecided) and the difference first − second (HV: share of the reference box; the "
         "others rad, lower is better); intervals in the sentences and the tests CSV.\n"]
    rows = []
    one_b = tests["level_b"].nunique() == 1
    for (prob, cell, a, b), g in tests.groupby(["problem", "cell", "level_a", "level_b"], sort=False):
        row = [short(prob), cell.removeprefix("pymoo/"), a if one_b else f"{a} vs {b}"]
        for name in cp.COMPARED:
            h = g[g["indicator"] == name]
            row.append("·" if h.empty or h["verdict"].iloc[0] == "untested"
                       else f"{h['mark'].iloc[0]} {h['diff'].iloc[0]:+.2g}")
        rows.append(row + [hl._rows_text(g.index).removeprefix("rows ")])
    pair = f"vs {tests['level_b'].iloc[0]}" if one_b else "pair"
    return L + [table(["problem", "cell", pair] + [v[0] for v in cp.COMPARED.values()] + ["rows"], rows)]


def short(problem: str) -> str:
    """'realistic / puma560' -> 'puma560' when the scenario is the default one (a narrower column)."""
    scen, _, robot = problem.partition(" / ")
    return robot if scen == "realistic" and robot else problem


def sensitivity_md(tests) -> list[str]:
    sens = hl.scale_sensitivity(tests)
    if sens.empty:
        return []
    flips = sens[sens["scale_dependent"]]
    se = sens[["hv_se_pooled", "hv_se_log"]].to_numpy(dtype=float)
    se = f", s.e. of a run's HV ≤ {se[np.isfinite(se)].max():.2g}" if np.isfinite(se).any() else ""
    L = [f"**Scale sensitivity.** Each HV verdict recomputed on two other scales (the pooled front's ideal–nadir "
         f"with reference 1.1, and log10 of the objectives likewise; Monte Carlo, {an.ALT_MC_SAMPLES} points{se}), "
         f"Holm over the same family: {len(flips)} of {len(sens)} change and are scale-dependent.\n"]
    if len(flips):
        L.append(table(["row", "problem", "cell", "pair", "reference", "pooled", "log"],
                       [[i, short(r["problem"]), r["cell"], f"{r['level_a']} vs {r['level_b']}",
                         f"{r['verdict']} ({r['a12']:.2f})", f"{r['verdict_pooled']} ({r['a12_pooled']:.2f})",
                         f"{r['verdict_log']} ({r['a12_log']:.2f})"] for i, r in flips.head(30).iterrows()]))
    return L


def design_lines(sections, tests, opts) -> list[str]:
    L = []
    if tests is not None and not tests.empty:
        n = sorted(set(tests["n_a"]) | set(tests["n_b"]))
        L.append(f"- Runs per group: {', '.join(map(str, n))}. A group of fewer than {opts.min_runs} runs is not "
                 "tested.")
        pairs = tests.drop_duplicates(["problem", "cell", "level_a", "level_b"])
        paired = int((pairs["test"] == "signed-rank").sum())
        L.append(f"- Pairing: {paired} of {len(pairs)} compared pairs of groups are paired by seed (same seeds, and "
                 "at each seed the same first generation in the archives); the others are tested unpaired.")
    L.append("- Indicators, all of the archive at the smaller budget of the two groups: HV on the problem's "
             "reference (above); IGD+ in rad against the pooled non-dominated front of every run of the problem; "
             "the best IAE sum (rad); the best Chebyshev point, min over the archive of max_j (IAE_j − ideal_j) "
             "with the problem's ideal = the per-joint minimum over every run (rad).")
    L.append("- Effect size: A12 = P(first > second) + ½ P(=); differences first − second: the median of the "
             "seed-wise differences (paired) or the difference of medians, 95 % percentile bootstrap "
             "(`scipy.stats.bootstrap`).\n")
    return L


def power_lines(tests, power: dict) -> list[str]:
    """The seeds the headline family needs: power of its tests at A12 = ``a12`` after Holm over its m tests
    (Holm's first step is Bonferroni's: the smallest p must pass alpha / m)."""
    if tests is None or tests.empty:
        return []
    t = tests[tests["verdict"] != "untested"]
    # the declared family: its tested size, or, where groups are too small to test, every comparison in it
    m = int(t["holm_m"].max()) if not t.empty else len(tests)
    t = tests if t.empty else t
    a12, target, alpha = float(power["a12"]), float(power["power"]), float(power["alpha"])
    n_need, pw = seeds_for_power(a12, target, alpha, m=m, n_min=2)
    n = int(min(t["n_a"].min(), t["n_b"].min()))
    at = rank_sum_power(max(n, 2), a12, alpha, m=m, rng=np.random.default_rng([0, n]))
    return [f"- Power: the headline family holds m = {m} tests; for power {target} at A12 = {a12} (a large "
            f"effect, normal shift model) after Holm the smallest p must pass {alpha}/{m} = {alpha / m:.3g}, which "
            f"the two-sided rank sum reaches with **n = {n_need} runs per group** (simulated power {pw:.2f}, "
            f"`puma_bench.report.power.seeds_for_power`; the paired signed-rank test, where it applies, is the "
            f"stronger when seeds pair runs). With n = {n} here its power is **{at:.2f}**.\n"]


def baseline_points(sections, fixed: dict) -> dict:
    """{section name: {label: (n,) objectives}}: each problem's reference controller and the fixed baselines."""
    out: dict = {}
    for sec in sections:
        d = {}
        if sec.norm is not None and sec.norm.kind == "reference":
            d["the HV reference controller"] = np.asarray(sec.norm.nadir, dtype=float)
        d.update({k: np.asarray(v, dtype=float) for k, v in (fixed.get((sec.scenario, sec.robot)) or {}).items()})
        out[sec.name] = d
    return out


def baseline_sentences(shares) -> list[str]:
    if shares is None or shares.empty:
        return []
    out = []
    for (prob, label), g in shares.groupby(["problem", "baseline"], sort=False):
        lo, hi = g.loc[g["share"].idxmin()], g.loc[g["share"].idxmax()]
        if lo["share"] == hi["share"]:
            out.append(f"On {prob}, {lo['share']:.0%} of the runs of each of the {len(g)} configurations found a "
                       f"controller dominating {label} (the baselines table)")
            continue
        out.append(f"On {prob}, the share of runs that found a controller dominating {label} ranges over the "
                   f"{len(g)} configurations from {lo['share']:.0%} ({lo['config']}) to {hi['share']:.0%} "
                   f"({hi['config']}) (the baselines table)")
    return out[:2]


def baselines_md(shares) -> list[str]:
    if shares is None or shares.empty:
        return []
    L = ["## Baselines\n", "Per configuration (never pooled across algorithms or budgets): runs whose archive "
         "holds a controller dominating the baseline's IAE vector. Summary per problem and baseline below; every "
         "configuration in the baselines CSV.\n"]
    rows = []
    for (prob, label), g in shares.groupby(["problem", "baseline"], sort=False):
        rows.append([prob, label, len(g), f"{g['share'].min():.0%}", f"{g['share'].median():.0%}",
                     f"{g['share'].max():.0%}"])
    return L + [table(["problem", "baseline", "configurations", "lowest share", "median", "highest"], rows)]


def fixed_baseline_rows(sections, fixed: dict) -> list[dict]:
    """Rows of the long table for the fixed gain vectors: HV of the single point on the section's
    normalisation (exact: one box), budget 1 evaluation, algorithm = the baseline's label."""
    rows = []
    for sec in sections:
        pts = fixed.get((sec.scenario, sec.robot)) or {}
        if sec.norm is None or sec.norm.k == 0:
            continue
        for label, F in pts.items():
            F = np.asarray(F, float)[None]
            if F.shape[1] != sec.n_obj or not np.isfinite(F).all():
                continue
            Z = sec.norm.transform(F)
            hv = float(np.prod(np.clip(sec.norm.reference - Z[0], 0.0, None)))   # one point: one box
            archive = [r.hv_archive for r in sec.results]
            rows.append({"problem": sec.name, "scenario": sec.scenario, "robot": sec.robot, "n_obj": sec.n_obj,
                         "backend": "fixed", "algorithm": label, "operators": "none", "pop_size": 1, "n_gen": 0,
                         "seed": -1, "run": "", "hv_method": "exact", "indicator": "hv_archive", "budget": 1,
                         "budget_label": "fixed point", "value": hv, "se": 0.0,
                         "best": max(archive) if archive else float("nan"),
                         "beaten_by": int(sum(a > hv for a in archive)), "n_runs": len(archive)})
    return rows
