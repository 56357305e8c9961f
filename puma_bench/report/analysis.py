"""Everything the report computes, independent of how it is printed.

:func:`analyse` turns loaded runs into :class:`Section` objects (one per scenario + robot + number of
objectives: different scenarios are never pooled), each with its normalisation, per-run indicators,
groups, anytime HV, ECDF targets, pairwise comparisons (Holm-corrected over the whole report) and
Friedman tests; :func:`long_table` turns them into the one tidy table every report and CSV reads.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from puma_bench.core.cores import in_threads
from puma_bench.indicators import hypervolume as hvm
from puma_bench.indicators.metrics import best_compromise

from . import indicators as ind
from . import statistics as st
from .loading import GROUP_FACTORS, Run
from .pooling import check_pooling

BUDGET_FRACTIONS = (0.10, 0.25, 0.50, 1.00)
TARGET_FRACTIONS = (0.5, 0.8, 0.9, 0.95, 0.98, 0.99)
#: indicators compared pairwise: name -> (label, higher is better)
COMPARED = {"hv_archive": ("archive HV", True), "igd_plus_archive": ("archive IGD+", False)}


@dataclass
class Options:
    compare: tuple[str, ...] = ("operators",)
    group_by: tuple[str, ...] = GROUP_FACTORS
    baseline: dict = field(default_factory=dict)   # {factor: level put second in every pair}; none: sorted order
    hv_method: str = "auto"          # auto | exact | mc
    exact_max: int = 100             # auto: exact when every set has at most this many points
    mc_samples: int = 2 ** 17
    mc_seed: int = 0
    igd_max_ref: int = 5000
    atol: float = 1e-9
    rtol: float = 1e-9
    budget_fractions: tuple[float, ...] = BUDGET_FRACTIONS
    target_fractions: tuple[float, ...] = TARGET_FRACTIONS
    min_runs: int = st.MIN_RUNS
    alpha: float = st.ALPHA
    simulate: bool = True


@dataclass
class RunIndicators:
    run: Run
    group: tuple
    Z_archive: np.ndarray             # normalised kept objectives
    Z_population: np.ndarray
    curve: hvm.HVCurve
    hv_population: float
    hv_population_se: float
    igd_plus_archive: float
    igd_plus_population: float
    n_nd_population: int
    n_nd_archive: int
    evals_to: list = field(default_factory=list)
    _igd_cache: dict = field(default_factory=dict)

    @property
    def hv_archive(self) -> float:
        return self.curve.at(self.run.n_evals)

    @property
    def hv_archive_se(self) -> float:
        return self.curve.se_at(self.run.n_evals)

    @property
    def evals_per_s(self) -> float | None:
        w = self.run.wall_time
        return self.run.n_evals / w if w else None


@dataclass
class Comparison:
    section: str
    factor: str
    level_a: str
    level_b: str
    cell: dict
    indicator: str
    budget: int
    n_a: int
    n_b: int
    median_a: float
    median_b: float
    tested: bool
    reason: str = ""
    U: float = 0.0
    p: float = 1.0
    p_holm: float = 1.0
    a12: float = 0.5
    magnitude: str = ""
    mark: str = ""

    @property
    def higher_is_better(self) -> bool:
        return COMPARED[self.indicator][1]


@dataclass
class FriedmanResult:
    section: str
    factor: str
    levels: list
    indicator: str
    n_blocks: int
    blocks_by: str
    statistic: float = 0.0
    pvalue: float = 1.0
    avg_ranks: list = field(default_factory=list)
    cd: float = 0.0
    reason: str = ""


@dataclass
class Section:
    scenario: str
    robot: str
    n_obj: int
    results: list[RunIndicators]
    norm: ind.Normalisation | None
    hv_method: str = "exact"
    mc_samples: int = 0
    igd_ref_size: int = 0
    budget_min: int = 0
    budgets: list = field(default_factory=list)
    hv_best: float = 0.0
    targets: list = field(default_factory=list)
    groups: dict = field(default_factory=dict)
    comparisons: list = field(default_factory=list)
    friedman: list = field(default_factory=list)
    counts: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    group_by: tuple = GROUP_FACTORS

    @property
    def name(self) -> str:
        return f"{self.scenario} / {self.robot}"

    @property
    def slug(self) -> str:
        return "".join(c if c.isalnum() or c in "-_" else "_" for c in f"{self.scenario}_{self.robot}")

    def group_label(self, key: tuple) -> str:
        return group_label(self.group_by, key)

    def best_run(self) -> RunIndicators | None:
        return max(self.results, key=lambda r: r.hv_archive) if self.results else None


def _sort_key(t):
    return tuple((0, x, "") if isinstance(x, (int, float)) and not isinstance(x, bool) else (1, 0, str(x)) for x in t)


def group_label(factors, key) -> str:
    d = dict(zip(factors, key))
    parts = [str(d[f]) for f in factors if f not in ("pop_size", "n_gen")]
    if "pop_size" in d and "n_gen" in d:
        parts.append(f"{d['pop_size']}×{d['n_gen']}")
    else:
        parts += [str(d[f]) for f in factors if f in ("pop_size", "n_gen")]
    return "/".join(parts)


def igd_at(res: RunIndicators, R: np.ndarray, budget: int) -> float:
    """IGD+ of the archive rows found within ``budget`` evaluations (cached)."""
    if budget >= res.run.n_evals:
        return res.igd_plus_archive
    if budget not in res._igd_cache:
        Z = res.Z_archive[res.run.found_at <= budget]
        res._igd_cache[budget] = ind.igd_plus(Z, R) if len(Z) else float("nan")
    return res._igd_cache[budget]


def _indicator_at(res: RunIndicators, name: str, budget: int, R) -> float:
    if name == "hv_archive":
        return res.curve.at(budget)
    if name == "igd_plus_archive":
        return igd_at(res, R, budget)
    raise KeyError(name)


def build_section(key, runs: list[Run], opts: Options) -> Section:
    scenario, robot, n_obj = key
    sec = Section(scenario, robot, n_obj, [], None, group_by=tuple(opts.group_by))
    counts = {}
    for r in runs:
        for k, v in r.counts.items():
            counts[k] = counts.get(k, 0) + v
    names = runs[0].objective_names
    usable = [r for r in runs if len(r.archive_F) or len(r.population_F)]
    for r in runs:
        if r not in usable:
            sec.notes.append(f"run `{r.path.name}` has no finite, non-diverged objective vector: left out")
    counts["runs_without_solutions"] = len(runs) - len(usable)
    sec.counts = counts
    if not usable:
        return sec
    norm = ind.pooled_normalisation([S for r in usable for S in (r.archive_F, r.population_F)], names,
                                    atol=opts.atol, rtol=opts.rtol)
    sec.norm = norm
    if norm.k == 0:
        sec.notes.append("every objective is degenerate on the pooled front: no indicator can be computed")
        return sec

    Zs = [(norm.transform(r.archive_F), norm.transform(r.population_F)) for r in usable]
    nd_sizes = [(len(ind.nondominated_unique(ZA)), len(ind.nondominated_unique(ZP))) for ZA, ZP in Zs]
    sizes = [n for pair in nd_sizes for n in pair]
    method = hvm.choose_method(sizes, opts.hv_method, opts.exact_max)
    engine = hvm.HVEngine(norm.k, method, opts.mc_samples, opts.mc_seed)
    sec.hv_method, sec.mc_samples = method, (opts.mc_samples if method == "mc" else 0)
    R = ind.igd_reference(norm.front_normalised, opts.igd_max_ref, opts.mc_seed)
    sec.igd_ref_size = len(R)
    igd = in_threads(lambda Z: ind.igd_plus(Z, R) if len(Z) else float("nan"), [Z for pair in Zs for Z in pair])
    for (r, (ZA, ZP), (nda, ndp)), igd_a, igd_p in zip(zip(usable, Zs, nd_sizes), igd[0::2], igd[1::2]):
        curve = engine.curve(ZA, r.found_at)
        hvp, hvp_se = engine.value(ZP)
        sec.results.append(RunIndicators(
            run=r, group=r.group_key(opts.group_by), Z_archive=ZA, Z_population=ZP, curve=curve,
            hv_population=hvp, hv_population_se=hvp_se, igd_plus_archive=igd_a, igd_plus_population=igd_p,
            n_nd_population=ndp, n_nd_archive=nda,
        ))
    nonfinite = sum(not np.isfinite(x.igd_plus_archive) for x in sec.results)
    if nonfinite:
        sec.notes.append(f"{nonfinite} run(s) with an empty archive: IGD+ of the archive left out for them")

    sec.budget_min = min(r.run.n_evals for r in sec.results)
    sec.budgets = sorted({max(1, int(round(f * sec.budget_min))) for f in opts.budget_fractions})
    sec.hv_best = max(r.hv_archive for r in sec.results)
    sec.targets = [f * sec.hv_best for f in opts.target_fractions]
    for res in sec.results:
        res.evals_to = ind.evals_to_targets(res.curve, sec.targets) if sec.hv_best > 0 else [None] * len(sec.targets)
    groups: dict = {}
    for res in sec.results:
        groups.setdefault(res.group, []).append(res)
    sec.groups = {k: groups[k] for k in sorted(groups, key=_sort_key)}
    for factor in opts.compare:
        _compare_factor(sec, factor, opts, R)
    return sec


def _level_order(levels, baseline):
    levels = sorted(levels, key=lambda x: _sort_key((x,)))
    if baseline is not None and baseline in levels:
        levels = [x for x in levels if x != baseline] + [baseline]
    return levels


def _compare_factor(sec: Section, factor: str, opts: Options, R) -> None:
    factors = list(opts.group_by)
    if factor not in factors:
        sec.notes.append(f"cannot compare `{factor}`: not one of the grouping factors {factors}")
        return
    fi = factors.index(factor)
    cells: dict = {}
    for key, members in sec.groups.items():
        cell = key[:fi] + key[fi + 1:]
        cells.setdefault(cell, {})[key[fi]] = members
    baseline = opts.baseline.get(factor)
    if all(len(v) < 2 for v in cells.values()):
        sec.notes.append(f"no pair of groups differs only in `{factor}`: nothing to compare on it")
    for cell in sorted(cells, key=_sort_key):
        by_level = cells[cell]
        if len(by_level) < 2:
            continue
        levels = _level_order(by_level, baseline)
        cell_d = {f: v for f, v in zip([f for f in factors if f != factor], cell)}
        pairs = [(a, b) for a, b in itertools.combinations(levels, 2)]
        if baseline in levels:  # orient every pair with the baseline second
            pairs = [(a, b) if b == baseline or a != baseline else (b, a) for a, b in pairs]
        for a, b in pairs:
            ga, gb = by_level[a], by_level[b]
            budget = min(x.run.n_evals for x in ga + gb)
            for name in COMPARED:
                xa = np.array([_indicator_at(x, name, budget, R) for x in ga])
                xb = np.array([_indicator_at(x, name, budget, R) for x in gb])
                xa, xb = xa[np.isfinite(xa)], xb[np.isfinite(xb)]
                c = Comparison(sec.name, factor, str(a), str(b), cell_d, name, budget, len(xa), len(xb),
                               float(np.median(xa)) if len(xa) else 0.0,
                               float(np.median(xb)) if len(xb) else 0.0, tested=False)
                if len(xa) < opts.min_runs or len(xb) < opts.min_runs:
                    c.reason = (f"not tested: {len(xa)} vs {len(xb)} runs, fewer than {opts.min_runs} in a group")
                else:
                    c.tested = True
                    c.U, c.p = st.rank_sum(xa, xb)
                    c.a12 = st.a12(xa, xb)
                    c.magnitude = st.a12_magnitude(c.a12)
                sec.comparisons.append(c)
        if len(levels) >= 3:
            sec.friedman.append(_friedman_cell_blocks(sec, factor, levels, cell_d, by_level, opts))


def _friedman_cell_blocks(sec, factor, levels, cell_d, by_level, opts) -> FriedmanResult:
    """Friedman over seeds (blocks = seeds present in every variant of the cell)."""
    budget = min(x.run.n_evals for lv in levels for x in by_level[lv])
    by_seed = [{x.run.seed: x.curve.at(budget) for x in by_level[lv]} for lv in levels]
    seeds = sorted(set.intersection(*[set(d) for d in by_seed]) - {None}, key=str)
    fr = FriedmanResult(sec.name, factor, [str(x) for x in levels], "hv_archive", len(seeds),
                        "seeds within " + ", ".join(f"{k}={v}" for k, v in cell_d.items()))
    fr.cell = cell_d
    fr.budget = budget
    if len(seeds) < max(2, opts.min_runs):
        fr.reason = (f"not tested: {len(seeds)} seeds common to all {len(levels)} variants, "
                     f"fewer than {max(2, opts.min_runs)}")
        return fr
    M = np.array([[d[s] for d in by_seed] for s in seeds])
    out = st.friedman(M, higher_is_better=True)
    fr.statistic, fr.pvalue, fr.cd = out["statistic"], out["pvalue"], out["cd"]
    fr.avg_ranks = [float(x) for x in out["avg_ranks"]]
    return fr


def analyse(runs: list[Run], opts: Options) -> list[Section]:
    """Sections (scenario, robot, n_obj) with all indicators; Holm over every comparison of the report."""
    pool_notes = check_pooling(runs, opts.group_by)   # raises PoolingError naming the differing keys
    by_key: dict = {}
    for r in runs:
        by_key.setdefault((r.scenario, r.robot, r.n_obj), []).append(r)
    sections = [build_section(k, by_key[k], opts) for k in sorted(by_key, key=_sort_key)]
    if sections and pool_notes:
        sections[0].notes += pool_notes
    tested = [c for s in sections for c in s.comparisons if c.tested]
    for c, padj in zip(tested, st.holm([c.p for c in tested])):
        c.p_holm = float(padj)
        c.mark = st.mark(c.p_holm, c.a12, c.higher_is_better, opts.alpha)
    return sections


def group_best_compromise(sec: Section, key) -> np.ndarray | None:
    """The group's best compromise (metrics.best_compromise on the group's pooled non-dominated
    archive, kept objectives), normalised."""
    Z = np.vstack([r.Z_archive for r in sec.groups[key]] + [np.empty((0, sec.norm.k))])
    if len(Z) == 0:
        return None
    Z = ind.nondominated_unique(Z)
    return Z[best_compromise(Z)]


def long_table(sections) -> tuple[pd.DataFrame, int]:
    """The analysis as one tidy table (the report's CSV): one row per run x indicator x budget; non-finite
    values are dropped (and counted). Returns (table, dropped)."""
    rows, dropped = [], 0
    for sec in sections:
        for res in sec.results:
            r = res.run
            base = {"problem": sec.name, "scenario": sec.scenario, "robot": sec.robot, "n_obj": sec.n_obj}
            base.update({k: v for k, v in zip(sec.group_by, res.group)})
            base.update({"seed": r.seed if r.seed is not None else -1, "run": str(r.path), "hv_method": sec.hv_method})
            items = []
            for b in sec.budgets:
                items.append(("hv_archive", b, f"{b / sec.budget_min:.0%} of {sec.budget_min}",
                              res.curve.at(b), res.curve.se_at(b)))
            n = r.n_evals
            if n not in sec.budgets:  # else the 100% row above is this run's final archive HV already
                items.append(("hv_archive", n, "final", res.hv_archive, res.hv_archive_se))
            items += [
                ("hv_population", n, "final", res.hv_population, res.hv_population_se),
                ("igd_plus_archive", n, "final", res.igd_plus_archive, 0.0),
                ("igd_plus_population", n, "final", res.igd_plus_population, 0.0),
                ("n_nondominated_population", n, "final", res.n_nd_population, 0.0),
                ("n_nondominated_archive", n, "final", res.n_nd_archive, 0.0),
            ]
            if r.wall_time:
                items += [
                    ("wall_time_s", n, "final", r.wall_time, 0.0),
                    ("evals_per_s", n, "final", res.evals_per_s, 0.0),
                ]
            for name, b, label, v, se in items:
                if v is None or not np.isfinite(v) or not np.isfinite(se):
                    dropped += 1
                    continue
                rows.append({**base, "indicator": name, "budget": int(b), "budget_label": label,
                             "value": float(v), "se": float(se)})
    cols = ["problem", "scenario", "robot", "n_obj", *GROUP_FACTORS, "seed", "run", "hv_method", "indicator", "budget",
            "budget_label", "value", "se"]
    df = pd.DataFrame(rows)
    if df.empty:
        df = pd.DataFrame(columns=cols)
    return df, dropped
