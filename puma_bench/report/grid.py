"""The grid view of a study: per pop x gen cell, each operator family against the baseline family.

For every section, back end and algorithm, every pop_size x n_gen cell holding both families gets,
on the archive HV and on the final-population HV (both on the section's common normalisation):
the two-sided rank-sum p, Holm-adjusted over the cells of that (indicator, family pair) -- one
question, one Holm family, as in the study's power calculation --, A12 with a 95 % percentile
bootstrap interval, the mark (▲ / ▼ significant after Holm, = otherwise), and the TOST verdict at the
stated margin (the only ground for the word "equivalent"). Random search (algorithm ``random``) in
the same cell is compared with each family on the archive HV, Holm over its own family.

:func:`grid_table` returns the rows; :func:`winner_sentences` turns them into the "where does each
family win?" text; :func:`heatmap` draws A12 per cell with its mark.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from . import equivalence as eq
from . import statistics as st

INDICATORS = {"hv_archive": "archive HV", "hv_population": "final-population HV"}
BOOT = 2000


def _value(res, name: str) -> float:
    return float(res.hv_archive if name == "hv_archive" else res.hv_population)


def _cells(sec, factor_index: dict):
    """{(backend, algorithm): {(pop, gen): {operators: [RunIndicators]}}} of one section."""
    out: dict = {}
    for key, members in sec.groups.items():
        d = dict(zip(sec.group_by, key))
        if not {"backend", "algorithm", "operators", "pop_size", "n_gen"} <= set(d):
            return {}
        out.setdefault((d["backend"], d["algorithm"]), {}).setdefault((d["pop_size"], d["n_gen"]), {})[
            d["operators"]] = members
    return out


def grid_table(sections, baseline: str, margin: float = eq.NEGLIGIBLE_MARGIN, alpha: float = st.ALPHA,
               min_runs: int = st.MIN_RUNS, seed: int = 0) -> pd.DataFrame:
    """One row per section x back end x algorithm x family x cell x indicator (see the module doc).

    Columns: problem, backend, algorithm, family, baseline, pop_size, n_gen, evaluations, indicator,
    n_a, n_b, median_a, median_b, p, p_holm, holm_m, a12, a12_lo, a12_hi, mark, tost_p, equivalent,
    vs_random_a12, vs_random_p_holm, vs_random_mark (random-search columns on the archive HV only)."""
    rows = []
    rng = np.random.default_rng(seed)   # one stream for every bootstrap of the table: same runs, same bits
    for sec in sections:
        cells = _cells(sec, {})
        randoms = {cell: next(iter(by_op.values())) for (b, a), cs in cells.items() if a == "random"
                   for cell, by_op in cs.items()}
        for (backend, algorithm), cs in sorted(cells.items(), key=lambda kv: str(kv[0])):
            if algorithm == "random":
                continue
            fams = sorted({op for by_op in cs.values() for op in by_op if op != baseline})
            for fam in fams:
                for (pop, gen), by_op in sorted(cs.items()):
                    if fam not in by_op or baseline not in by_op:
                        continue
                    ga, gb = by_op[fam], by_op[baseline]
                    for name in INDICATORS:
                        xa = np.array([_value(r, name) for r in ga])
                        xb = np.array([_value(r, name) for r in gb])
                        row = {"problem": sec.name, "backend": backend, "algorithm": algorithm, "family": fam,
                               "baseline": baseline, "pop_size": pop, "n_gen": gen,
                               "evaluations": int(pop) * (int(gen) + 1), "indicator": name,
                               "n_a": len(xa), "n_b": len(xb), "median_a": float(np.median(xa)),
                               "median_b": float(np.median(xb)), "p": np.nan, "a12": st.a12(xa, xb),
                               "a12_lo": np.nan, "a12_hi": np.nan, "tost_p": np.nan, "equivalent": False,
                               "vs_random_a12": np.nan, "vs_random_p": np.nan}
                        if len(xa) >= min_runs and len(xb) >= min_runs:
                            row["p"] = st.rank_sum(xa, xb)[1]
                            row["a12_lo"], row["a12_hi"] = eq.a12_ci(xa, xb, rng, n_boot=BOOT)
                            t = eq.tost_a12(xa, xb, margin, alpha)
                            row["tost_p"], row["equivalent"] = t.p, t.equivalent
                        rnd = randoms.get((pop, gen))
                        if name == "hv_archive" and rnd is not None:
                            xr = np.array([r.hv_archive for r in rnd])
                            row["vs_random_a12"] = st.a12(xa, xr)
                            if len(xa) >= min_runs and len(xr) >= min_runs:
                                row["vs_random_p"] = st.rank_sum(xa, xr)[1]
                        rows.append(row)
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    df["p_holm"], df["holm_m"], df["mark"] = np.nan, 0, ""     # no mark where nothing was tested
    df["vs_random_p_holm"], df["vs_random_mark"] = np.nan, ""
    for _, idx in df.groupby(["problem", "backend", "algorithm", "family", "indicator"]).groups.items():
        sub = df.loc[idx]
        ok = sub.index[sub["p"].notna()]
        if len(ok):
            df.loc[ok, "p_holm"] = st.holm(df.loc[ok, "p"].to_numpy())
            df.loc[ok, "holm_m"] = len(ok)
            df.loc[ok, "mark"] = [st.mark(p, a, True, alpha) for p, a in zip(df.loc[ok, "p_holm"], df.loc[ok, "a12"])]
        okr = sub.index[sub["vs_random_p"].notna()]
        if len(okr):
            df.loc[okr, "vs_random_p_holm"] = st.holm(df.loc[okr, "vs_random_p"].to_numpy())
            df.loc[okr, "vs_random_mark"] = [st.mark(p, a, True, alpha) for p, a in
                                             zip(df.loc[okr, "vs_random_p_holm"], df.loc[okr, "vs_random_a12"])]
    return df


def _verdict(row) -> str:
    if row["mark"] == "▲":
        return "win"
    if row["mark"] == "▼":
        return "loss"
    if row["equivalent"]:
        return "equivalent"
    return "undecided" if np.isfinite(row["p"]) else "untested"


def winner_sentences(df: pd.DataFrame) -> list[str]:
    """Sentences answering "where does each family win?", one per problem x algorithm x family, drawn
    from :func:`grid_table`; a cell where the two indicators disagree is named as such."""
    if df is None or df.empty:
        return ["No cell holds both a family and the baseline family: no grid comparison."]
    out = []
    for (prob, backend, algo, fam), g in df.groupby(["problem", "backend", "algorithm", "family"], sort=True):
        base = g["baseline"].iloc[0]
        cells = {}
        for _, r in g.iterrows():
            cells.setdefault((r["pop_size"], r["n_gen"]), {})[r["indicator"]] = _verdict(r)
        def where(ind, verdict, cells=cells):
            return [f"{p}×{n}" for (p, n), v in sorted(cells.items()) if v.get(ind) == verdict]
        parts = []
        for ind, label in INDICATORS.items():
            w, l_, e = where(ind, "win"), where(ind, "loss"), where(ind, "equivalent")
            u = [c for c in cells if cells[c].get(ind) in ("undecided", "untested")]
            parts.append(f"on the {label} `{fam}` beats `{base}` in {len(w)} of {len(cells)} cells"
                         + (f" ({', '.join(w)})" if w else "")
                         + f", loses in {len(l_)}" + (f" ({', '.join(l_)})" if l_ else "")
                         + (f", is equivalent (TOST) in {len(e)} ({', '.join(e)})" if e else "")
                         + f", and {len(u)} are undecided (neither a significant difference nor equivalence)")
        dis = [f"{p}×{n}" for (p, n), v in sorted(cells.items())
               if {v.get("hv_archive"), v.get("hv_population")} == {"win", "loss"}]
        s = f"- **{prob}, {algo} ({backend})**: " + "; ".join(parts) + "."
        if dis:
            s += (" The two indicators disagree (one a significant win, the other a significant loss) in "
                  f"{', '.join(dis)}.")
        out.append(s)
    return out


def heatmap(df: pd.DataFrame, path: Path, problem: str, algorithm: str, family: str,
            indicator: str = "hv_archive") -> Path | None:
    """A12 of ``family`` vs the baseline per pop x gen cell (rows pop_size, columns n_gen), the mark
    printed in each cell; the diagonal of equal budgets outlined where pop x (gen + 1) repeats."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = df[(df["problem"] == problem) & (df["algorithm"] == algorithm) & (df["family"] == family)
           & (df["indicator"] == indicator)]
    if g.empty:
        return None
    pops, gens = sorted(g["pop_size"].unique()), sorted(g["n_gen"].unique())
    A = np.full((len(pops), len(gens)), 0.5)
    fig, ax = plt.subplots(figsize=(1.2 * len(gens) + 2.5, 1.0 * len(pops) + 1.5), constrained_layout=True)
    im = ax.imshow(A, vmin=0, vmax=1, cmap="RdBu", origin="lower")
    for _, r in g.iterrows():
        i, j = pops.index(r["pop_size"]), gens.index(r["n_gen"])
        A[i, j] = r["a12"]
        ax.text(j, i, f"{r['a12']:.2f}\n{r['mark']}", ha="center", va="center", fontsize=9)
    im.set_data(A)
    ax.set_xticks(range(len(gens)), [str(x) for x in gens])
    ax.set_yticks(range(len(pops)), [str(x) for x in pops])
    ax.set_xlabel("n_gen")
    ax.set_ylabel("pop_size")
    base = g["baseline"].iloc[0]
    ax.set_title(f"A12 {family} vs {base}, {INDICATORS[indicator]}\n{problem}, {algorithm} (▲▼ Holm p < 0.05)",
                 fontsize=9)
    fig.colorbar(im, ax=ax, label=f"A12 (> 0.5: {family} higher)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _call(r) -> str:
    """One cell and indicator: the winner after Holm (or why there is none), A12 and its interval, the row."""
    v = _verdict(r)
    who = {"win": f"**{r['family']}**", "loss": f"**{r['baseline']}**", "equivalent": "equivalent (TOST)",
           "undecided": "undecided", "untested": "not tested"}[v]
    if v == "untested":
        return who
    return (f"{who} (A12 {r['a12']:.2f} [{r['a12_lo']:.2f}, {r['a12_hi']:.2f}], Holm p {r['p_holm']:.2g}; "
            f"row {int(r.name) + 1})")


def headline(df: pd.DataFrame, notes: dict | None = None) -> list[str]:
    """The study's headline, drawn from :func:`grid_table` only: per problem x algorithm x family, one
    row per pop x gen cell with the winner on the archive HV and on the final-population HV (rows of
    the grid table cited), whether the two indicators agree, and random search at equal evaluations.
    A cell without a significant difference is "undecided", never "level". Groups with the most cells
    come first (the grid before the single-cell arms); ``notes`` ({problem: text}) stand beside a problem."""
    if df is None or df.empty:
        return ["No cell holds both a family and the baseline family: nothing to state."]
    df = df.reset_index(drop=True)
    out, notes = [], dict(notes or {})
    groups = sorted(df.groupby(["problem", "backend", "algorithm", "family"], sort=True),
                    key=lambda kv: -kv[1][["pop_size", "n_gen"]].drop_duplicates().shape[0])   # stable: ties keep order
    for (prob, backend, algo, fam), g in groups:
        base = g["baseline"].iloc[0]
        rows, counts, disagree = [], {k: {"win": 0, "loss": 0} for k in INDICATORS}, []
        for (pop, gen), c in g.groupby(["pop_size", "n_gen"], sort=True):
            by = {r["indicator"]: r for _, r in c.iterrows()}
            if set(by) != set(INDICATORS):
                continue
            v = {k: _verdict(by[k]) for k in INDICATORS}
            for k in INDICATORS:
                if v[k] in ("win", "loss"):
                    counts[k][v[k]] += 1
            agree = "yes" if v["hv_archive"] == v["hv_population"] else "**no**"
            if agree != "yes":
                disagree.append(f"{pop}×{gen}")
            rnd = by["hv_archive"]
            vs_random = (f"{rnd['vs_random_a12']:.2f} {rnd['vs_random_mark']}" if np.isfinite(rnd["vs_random_a12"])
                         else "—")
            rows.append(f"| {pop}×{gen} | {int(by['hv_archive']['evaluations'])} | {_call(by['hv_archive'])} | "
                        f"{_call(by['hv_population'])} | {agree} | {vs_random} |")
        if not rows:
            continue
        n = len(rows)
        out.append(f"**{prob}, {algo} ({backend}): `{fam}` against `{base}`** — archive HV: `{fam}` wins "
                   f"{counts['hv_archive']['win']} of {n} cells, `{base}` {counts['hv_archive']['loss']}; final-"
                   f"population HV: `{fam}` wins {counts['hv_population']['win']}, `{base}` "
                   f"{counts['hv_population']['loss']}; the rest undecided or equivalent. "
                   + (f"The indicators give different verdicts in {len(disagree)} of {n} cells "
                      f"({', '.join(disagree)})." if disagree else "The two indicators agree in every cell.")
                   + (f" Note: {notes[prob]}." if prob in notes else "") + "\n")
        out.append("| cell (pop×gen) | evaluations | archive HV: winner | final-population HV: winner | agree | "
                   f"`{fam}` vs random search (archive A12, Holm) |")
        out.append("|---|---|---|---|---|---|")
        out += rows + [""]
    return out
