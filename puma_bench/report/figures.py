"""The report's figures: matplotlib ``Figure`` objects on the Agg canvas (no pyplot, no global backend
change), saved as PNG. Every function takes the analysed :class:`~.analysis.Section` and a path, and
returns the path written (or None when there is nothing to draw).

Drawing (text layout, rasterising, PNG encoding) is most of a report's time. Inside
:func:`drawing` a figure is not drawn where it is built: it is pickled when saved, before anything
has drawn it, and sent to worker processes that draw and write it while the report goes on (measured 2026-12-16 on a
10-run sweep: 7 figures, 6-7 s of a 13 s report). A figure pickled before its first draw renders to
the same PNG bytes as the original (tested: ``tests/report/test_report.py``).
"""

from __future__ import annotations

import contextlib
import contextvars
import multiprocessing
import os
import pickle
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from scipy import stats

from puma_bench.core.cores import available_cores
from puma_bench.core.lifecycle import fork_is_safe, watch_parent
from puma_bench.run.results import write_atomic

from . import analysis as an

DPI = 110

_POOL: contextvars.ContextVar = contextvars.ContextVar("figure_pool", default=None)   # (executor, futures) or None


def _colors(n):
    from matplotlib import colormaps

    cmap = colormaps["tab10" if n <= 10 else "tab20"]
    return [cmap(i % cmap.N) for i in range(n)]


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    w, h = fig.get_size_inches()
    if w > MAX_WIDTH_IN:   # a backstop: every figure is built narrower (MAX_WIDTH_PX)
        fig.set_size_inches(MAX_WIDTH_IN, h)
    active = _POOL.get()
    if active is None:
        _write(fig, path)
    else:   # pickled here, before anything has drawn it; the caller may go on with the next figure
        executor, futures = active
        futures.append(executor.submit(_draw, pickle.dumps(fig), path))
    return path


save_figure = _save   # for the report's other figure modules (grid): drawn by the same workers


def _write(fig: Figure, path: Path) -> None:
    """Draw ``fig`` into ``path`` through a temporary name (a killed report never leaves half a PNG, nor an
    earlier report's figure removed before its replacement is whole)."""
    path = Path(path)
    write_atomic(path, lambda tmp: fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", dpi=DPI,
                                               bbox_inches="tight"))


def _draw(blob: bytes, path: Path) -> None:
    """In a figure worker: the pickled figure, drawn and written to ``path``."""
    _write(pickle.loads(blob), path)


def figure_workers(cores: int | None = None) -> int:
    """Worker processes for :func:`drawing` (``auto``): one per core, at most 4 (the report's own process
    mostly waits for them once the analysis is done); 0 on one core, where a worker only adds work."""
    n = available_cores() if cores is None else int(cores)
    return 0 if n <= 1 else min(4, n)


@contextlib.contextmanager
def drawing(workers: int):
    """Within the block, figures passed to :func:`_save` are drawn and written by ``workers`` processes
    (0: here, as they are built). On leaving, every figure of the block is on disk, or the first error
    is raised. Inside another ``drawing`` block, the outer block's workers are used. Yields whether
    the figures go to workers.

    The workers are forked, so they start at once with matplotlib already imported and never re-run a
    user's script (spawn would); only when :func:`puma_bench.core.lifecycle.fork_is_safe`, else the figures are
    drawn here (as when the fork fails). A worker exits when this process dies
    (:func:`puma_bench.core.lifecycle.watch_parent`),
    so none outlives it holding an inherited file lock. Other threads started by libraries (BLAS pools,
    rerun's) are not touched by a child that only draws with matplotlib."""
    outer = _POOL.get()
    executor = outer[0] if outer is not None else None
    if executor is None and workers > 0 and fork_is_safe():
        try:
            executor = ProcessPoolExecutor(int(workers), mp_context=multiprocessing.get_context("fork"),
                                           initializer=watch_parent, initargs=(os.getpid(),))
            executor.submit(int).result()   # fork every worker now, while this is the only thread
        except OSError:   # e.g. no memory for a fork: draw here
            if executor is not None:
                executor.shutdown(wait=True, cancel_futures=True)
            executor = None
    if executor is None:
        yield False
        return
    futures: list = []
    token = _POOL.set((executor, futures))
    ok = False
    try:
        yield True
        ok = True
    finally:
        _POOL.reset(token)
        try:
            if ok:
                for fut in futures:
                    fut.result()
            else:
                for fut in futures:
                    fut.cancel()
        finally:
            if outer is None:
                executor.shutdown(wait=True, cancel_futures=not ok)


def eval_grid(members) -> np.ndarray:
    """Evaluation counts at which a group's curves are drawn: the history's n_evals (generation ends),
    else 60 points up to the budget."""
    vals = set()
    for res in members:
        h = res.run.history
        if h is not None and "n_evals" in h:
            v = h["n_evals"].to_numpy(dtype=float)
            vals.update(int(x) for x in v[np.isfinite(v)] if x > 0)
    if not vals:
        top = max(r.run.n_evals for r in members)
        vals = set(np.unique(np.linspace(1, top, 60).astype(int)))
    return np.array(sorted(vals), dtype=float)


# ---------------------------------------------------------------- page width, legends by factor, the HV scale
# A report is read at page width: no PNG wider than MAX_WIDTH_PX (tested on a report of many groups). Figures
# are built at most MAX_WIDTH_IN wide; the tight bounding box adds a few pixels of margin, well under the cap.
MAX_WIDTH_PX = 1600
MAX_WIDTH_IN = 13.0          # 1,430 px at DPI 110
BOXES_PER_ROW = 24           # box plot: groups per row of panels, wrapped beyond
PANEL_COLS = 3               # small multiples: panels per row
_STYLES = ("-", "--", ":", "-.")


def hv_label(norm, what: str = "archive HV") -> str:
    """The axis label of an HV on the section's scale (``sec.norm``): what the number is a fraction of."""
    if norm.kind == "reference":
        return f"{what} (dominated fraction of [0, r], r = the problem's reference point)"
    base = "log10 objectives, pooled ideal and nadir" if norm.kind == "log" else "pooled ideal and nadir"
    return f"{what} ({base}; reference point {norm.reference:g}, max {norm.box_volume:.3g})"


def is_random_search(d: dict) -> bool:
    return d.get("algorithm") == "random" or d.get("backend") == "random"


def roles(sec) -> dict:
    """How the groups are drawn, by factor rather than one legend entry per group: ``colour`` (the compared
    factor, e.g. operators), ``style`` (line style: pop_size; a curve's n_gen is where it ends), ``panels``
    (small multiples: the other factors that vary, e.g. algorithm), random search drawn grey in every panel."""
    f = list(sec.group_by)
    d = {k: dict(zip(f, k)) for k in sec.groups}
    rnd = [k for k in sec.groups if is_random_search(d[k])]
    tuned = [k for k in sec.groups if k not in rnd] or rnd
    varying = [x for x in f if len({d[k][x] for k in tuned}) > 1]
    compare = [x for x in sec.compare if x in varying]
    others = [x for x in varying if x not in ("pop_size", "n_gen")]
    colour = (compare or others or varying or [None])[0]
    style = "pop_size" if "pop_size" in varying and colour != "pop_size" else None
    panel_by = [x for x in varying if x not in (colour, style, "n_gen")]

    def levels(x):
        if x is None:
            return [None]
        out = []
        for k in tuned:
            if d[k][x] not in out:
                out.append(d[k][x])
        return out

    panels = [] if not panel_by else sorted({tuple(d[k][x] for x in panel_by) for k in tuned}, key=str)
    return {"d": d, "random": [k for k in rnd if k not in tuned] if rnd != tuned else [], "tuned": tuned,
            "colour": colour, "colours": dict(zip(levels(colour), _colors(len(levels(colour))))),
            "style": style, "styles": {v: _STYLES[i % len(_STYLES)] for i, v in enumerate(levels(style))},
            "panel_by": panel_by, "panels": panels or [()]}


def _order(v):
    return (0, v, "") if isinstance(v, (int, float)) else (1, 0, str(v))


def _panel_axes(fig: Figure, n: int, sharey: bool = True):
    cols = min(PANEL_COLS, n)
    rows = -(-n // cols)
    axes = fig.subplots(rows, cols, squeeze=False, sharey=sharey).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return axes[:n]


def _factor_figure(sec, height: float = 4.0):
    """A figure with one panel per level of the panel factors; (fig, [(ax, title, group keys)], roles)."""
    ro = roles(sec)
    n = len(ro["panels"])
    cols = min(PANEL_COLS, n)
    fig = Figure(figsize=(min(MAX_WIDTH_IN, 7.5 if n == 1 else 4.3 * cols), height * -(-n // cols) + 1.0),
                 layout="constrained")
    out = []
    for ax, p in zip(_panel_axes(fig, n), ro["panels"]):
        keys = [k for k in ro["tuned"] if tuple(ro["d"][k][x] for x in ro["panel_by"]) == p]
        title = ", ".join(f"{x}={v}" for x, v in zip(ro["panel_by"], p))
        out.append((ax, title, keys + ro["random"]))
    return fig, out, ro


def _line_style(ro, key) -> dict:
    d = ro["d"][key]
    if key in ro["random"]:
        return {"color": "0.35", "ls": "-", "lw": 1.0}
    return {"color": ro["colours"][d[ro["colour"]]] if ro["colour"] else "C0",
            "ls": ro["styles"][d[ro["style"]]] if ro["style"] else "-", "lw": 1.3}


def _factor_legend(fig: Figure, ro, title: str = "") -> None:
    """One legend for the figure: the colour factor's levels, the style factor's, random search."""
    from matplotlib.lines import Line2D

    h = [Line2D([], [], color=c, lw=2, label=f"{ro['colour']}={v}" if ro["colour"] else "runs")
         for v, c in ro["colours"].items()]
    if ro["style"]:
        h += [Line2D([], [], color="k", ls=s, lw=1.2, label=f"{ro['style']}={v}") for v, s in ro["styles"].items()]
    if ro["random"]:
        h.append(Line2D([], [], color="0.35", lw=1.0, label="random search"))
    fig.legend(handles=h, loc="outside lower center", ncols=min(len(h), 6), fontsize=7, title=title or None,
               title_fontsize=7)


def hv_vs_evals(sec, path: Path) -> Path:
    fig, panels, ro = _factor_figure(sec)
    for ax, title, keys in panels:
        for key in keys:
            members = sec.groups[key]
            grid = eval_grid(members)
            Y = np.array([[m.curve.at(b) for b in grid] for m in members])
            q1, med, q3 = np.percentile(Y, [25, 50, 75], axis=0)
            st = _line_style(ro, key)
            ax.plot(grid, med, **st)
            ax.fill_between(grid, q1, q3, color=st["color"], alpha=0.12, linewidth=0)
        for b in sec.budgets:
            ax.axvline(b, color="0.6", lw=0.6, ls=":")
        ax.set_xscale("log")
        ax.set_xlabel("evaluations")
        ax.set_title(title, fontsize=8)
        ax.grid(alpha=0.3)
    fig.supylabel(hv_label(sec.norm), fontsize=8)
    fig.suptitle(f"{sec.name}: archive HV vs evaluations (median per group, IQR band)", fontsize=9)
    _factor_legend(fig, ro, "a curve ends at its group's budget (pop_size × (n_gen + 1))" if ro["style"] else "")
    return _save(fig, path)


def box_hv(sec, path: Path) -> Path:
    """Final HV per group, boxes coloured by the compared factor, wrapped BOXES_PER_ROW groups to a row."""
    ro = roles(sec)
    # the compared factor's levels side by side within each cell of the other factors (random search last)
    col = list(sec.group_by).index(ro["colour"]) if ro["colour"] else None
    keys = sorted(sec.groups, key=lambda k: (k in ro["random"], [_order(v) for i, v in enumerate(k) if i != col],
                                             list(sec.groups).index(k)))
    chunks = [keys[i:i + BOXES_PER_ROW] for i in range(0, len(keys), BOXES_PER_ROW)]
    width = 2.0 + 0.5 * max(len(c) for c in chunks)
    specs = [(attr, title, c) for c in chunks
             for attr, title in (("hv_archive", "archive HV (final)"), ("hv_population", "final population HV"))]
    cols = 2 if 2 * width <= MAX_WIDTH_IN else 1   # few groups: the two HVs side by side
    fig = Figure(figsize=(min(MAX_WIDTH_IN, max(9.0 if cols == 2 else 7.0, cols * width)),
                          3.6 * len(specs) / cols + 0.8), layout="constrained")
    axes = fig.subplots(len(specs) // cols, cols, squeeze=False).ravel()
    for ax, (attr, title, chunk) in zip(axes, specs):
        data = [[getattr(m, attr) for m in sec.groups[k]] for k in chunk]
        # every run is drawn as a dot below, so the box draws no fliers of its own (else outliers twice)
        bp = ax.boxplot(data, showmeans=True, showfliers=False, patch_artist=True)
        for patch, k in zip(bp["boxes"], chunk):
            patch.set_facecolor(_line_style(ro, k)["color"])
            patch.set_alpha(0.45)
        ax.set_xticks(range(1, len(chunk) + 1), [sec.group_label(k) for k in chunk], rotation=40, ha="right",
                      fontsize=6)
        for j, d in enumerate(data):
            ax.scatter(np.full(len(d), j + 1) + np.linspace(-0.12, 0.12, len(d)), d, s=6, color="k", alpha=0.5,
                       zorder=3)
        ax.set_ylabel(title, fontsize=8)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(f"{sec.name}: final HV per group, {hv_label(sec.norm, 'HV')}", fontsize=9)
    if ro["colour"] or ro["random"]:
        from matplotlib.patches import Patch

        h = [Patch(color=c, alpha=0.45, label=f"{ro['colour']}={v}") for v, c in ro["colours"].items()]
        h += [Patch(color="0.35", alpha=0.45, label="random search")] if ro["random"] else []
        fig.legend(handles=h, loc="outside lower center", ncols=min(len(h), 6), fontsize=7)
    return _save(fig, path)


def ecdf_plot(sec, path: Path) -> Path | None:
    if not sec.targets or not sec.hv_best > 0:   # no run beat the reference: no target to reach
        return None
    fig, panels, ro = _factor_figure(sec)
    top = max(r.run.n_evals for r in sec.results)
    grid = np.unique(np.geomspace(1, top, 400).astype(int)).astype(float)
    for ax, title, keys in panels:
        for key in keys:
            y = an.ind.ecdf([m.evals_to for m in sec.groups[key]], len(sec.targets), grid)
            ax.step(grid, y, where="post", **_line_style(ro, key))
        ax.set_xscale("log")
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("evaluations")
        ax.set_title(title, fontsize=8)
        ax.grid(alpha=0.3)
    fig.supylabel("fraction of (run, target) pairs reached", fontsize=8)
    fr = ", ".join(f"{t / sec.hv_best:g}" for t in sec.targets)
    fig.suptitle(f"{sec.name}: ECDF of evaluations to reach HV targets\n(targets = {fr} x best archive HV "
                 f"{sec.hv_best:.4f}, {hv_label(sec.norm, 'HV')})", fontsize=8)
    _factor_legend(fig, ro)
    return _save(fig, path)


def parallel_coordinates(sec, path: Path, max_lines: int = 1500) -> Path:
    norm = sec.norm
    F = norm.front_normalised
    names = [n for n, k in zip(norm.objective_names, norm.kept) if k]
    fig = Figure(figsize=(8, 5.0), layout="constrained")
    ax = fig.add_subplot()
    x = np.arange(norm.k)
    if len(F) > max_lines:
        F = F[np.random.default_rng(0).choice(len(F), max_lines, replace=False)]
    from matplotlib.collections import LineCollection

    ax.add_collection(LineCollection([np.column_stack([x, row]) for row in F], colors="0.7", linewidths=0.4, alpha=0.5))
    ax.set_xlim(-0.2, norm.k - 0.8)
    ax.set_ylim(-0.05, max(1.05, float(F.max()) + 0.05) if len(F) else 1.05)
    ro = roles(sec)
    for key in sec.groups:
        z = an.group_best_compromise(sec, key)
        if z is not None:
            ax.plot(x, z, marker="o", ms=3, **{**_line_style(ro, key), "lw": 1.4})
    ax.set_xticks(x, names)
    ax.set_ylabel("IAE / the problem's reference point (1 = the reference)" if norm.kind == "reference" else
                  f"normalised {'log10 ' if norm.kind == 'log' else ''}IAE (0 = ideal, 1 = nadir of pooled front)")
    ax.set_title(f"{sec.name}: pooled reference front ({len(norm.front)} points"
                 f"{f', {int(max_lines)} drawn' if len(norm.front) > max_lines else ''}) and each group's best "
                 "compromise", fontsize=9)
    ax.grid(alpha=0.3)
    _factor_legend(fig, ro)
    return _save(fig, path)


def spearman_heatmap(sec, path: Path) -> tuple[Path | None, np.ndarray | None]:
    norm = sec.norm
    F = norm.front
    if norm.k < 2 or len(F) < 3:
        return None, None
    if norm.k == 2:
        r = float(stats.spearmanr(F[:, 0], F[:, 1]).statistic)
        rho = np.array([[1.0, r], [r, 1.0]])
    else:
        rho = np.asarray(stats.spearmanr(F).statistic, dtype=float)
    rho = np.nan_to_num(rho, nan=0.0)
    names = [n for n, k in zip(norm.objective_names, norm.kept) if k]
    fig = Figure(figsize=(5.5, 4.6))
    ax = fig.add_subplot()
    im = ax.imshow(rho, vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(norm.k), names, rotation=45, ha="right")
    ax.set_yticks(range(norm.k), names)
    for i in range(norm.k):
        for j in range(norm.k):
            ax.text(j, i, f"{rho[i, j]:.2f}", ha="center", va="center", fontsize=8)
    fig.colorbar(im, ax=ax, label="Spearman ρ")
    ax.set_title(f"{sec.name}: objective correlation on the pooled front", fontsize=9)
    return _save(fig, path), rho


def cd_diagram(fr, path: Path) -> Path | None:
    """Demsar-style critical-difference diagram: average ranks on an axis (1 = best), the Nemenyi CD
    as a scale bar above it, and thick bars under it joining variants whose ranks differ by less than CD.

    Drawn here rather than by ``scikit_posthocs.critical_difference_diagram``: that one takes its cliques from a
    pairwise p-value matrix (the same cliques, tested via :func:`.statistics.nemenyi_cd`) and would make
    scikit-posthocs and seaborn runtime dependencies of every report for one figure; this one is a plain
    ``Figure`` like the others, pickled to the figure workers."""
    if not fr.avg_ranks:
        return None
    k = len(fr.levels)
    ranks = np.asarray(fr.avg_ranks)
    order = np.argsort(ranks)
    cliques = []
    for i in range(k):
        j = i
        while j + 1 < k and ranks[order[j + 1]] - ranks[order[i]] < fr.cd:
            j += 1
        if j > i and not any(a <= i and j <= b for a, b in cliques):
            cliques.append((i, j))
    fig = Figure(figsize=(7, 1.6 + 0.4 * k))
    ax = fig.add_subplot()
    y_lab = -0.45 - 0.25 * len(cliques)
    ax.set_xlim(0.6, k + 0.9)
    ax.set_ylim(y_lab - 0.5 * k - 0.2, 1.2)
    ax.hlines(0, 1, k, color="k")
    for r in range(1, k + 1):
        ax.vlines(r, -0.08, 0.08, color="k")
        ax.text(r, 0.18, str(r), ha="center", fontsize=8)
    ax.hlines(0.75, 1, 1 + fr.cd, color="k", lw=2)
    ax.vlines([1, 1 + fr.cd], 0.68, 0.82, color="k")
    ax.text(1 + fr.cd + 0.05, 0.75, f"CD = {fr.cd:.2f} (Nemenyi, α = 0.05)", va="center", fontsize=8)
    for c, (i, j) in enumerate(cliques):
        y = -0.3 - 0.25 * c
        ax.hlines(y, ranks[order[i]] - 0.03, ranks[order[j]] + 0.03, color="C3", lw=4)
    for i, j in enumerate(order):
        y = y_lab - 0.5 * i
        ax.plot([ranks[j], ranks[j], ranks[j] + 0.1], [0, y, y], color="C0", lw=0.8)
        ax.text(ranks[j] + 0.13, y, f"{fr.levels[j]} ({ranks[j]:.2f})", va="center", fontsize=8)
    ax.axis("off")
    ax.set_title(f"average ranks of archive HV (1 = best), Friedman p = {fr.pvalue:.3g}; red bars: "
                 "no significant difference", fontsize=9)
    return _save(fig, path)


def suite_ecdf(sc, path: Path, title: str) -> Path:
    """COCO-style aggregated ECDF of a :class:`~.suite.SuiteCell`: one step curve per variant over every
    (run, target, problem) triple, log x axis (evaluations, or evaluations / budget)."""
    fig = Figure(figsize=(7.5, 4.5))
    ax = fig.add_subplot()
    lo, hi = sc.ecdf_range
    grid = np.unique(np.geomspace(lo, hi, 400))
    for color, lv in zip(_colors(len(sc.levels)), sc.levels):
        y = sc.ecdf(lv, grid)
        ax.step(grid, y, where="post", color=color,
                label=f"{lv} (area {sc.ecdf_area(lv):.3f}, final {sc.ecdf_final(lv):.3f})")
    ax.set_xscale("log")
    ax.set_xlim(lo, hi)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("evaluations / problem budget" if sc.ecdf_normalised else "evaluations")
    ax.set_ylabel("fraction of (run, target, problem) triples")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def best_run_figures(sim, names, path_angles: Path, path_iae: Path, title: str,
                     labels=("best compromise", "paper Table 1")) -> tuple[Path, Path]:
    """``sim``: SimResult (record=True) of [best compromise] or [best compromise, reference gains];
    ``labels``: one per simulated gain vector."""
    t, q, qd = sim.t, sim.q, sim.q_des
    n = q.shape[2]
    m = min(q.shape[1], len(labels))
    rows = (n + 1) // 2
    # constrained layout keeps tick labels off the neighbouring axis labels; shared t axis: the time
    # ticks are written once, under the bottom row
    fig = Figure(figsize=(10, 2.0 * rows + 0.6), layout="constrained")
    axes = fig.subplots(rows, 2, sharex=True, squeeze=False).ravel()
    for j, ax in enumerate(axes):
        if j >= n:
            ax.set_visible(False)
            continue
        ax.plot(t, qd[:, 0, j], "k--", lw=1.2, label="desired")
        for c in range(m):
            ax.plot(t, q[:, c, j], color=f"C{c}", label=labels[c])
        ax.set_ylabel(f"q{j + 1} (rad)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if j >= n - 2:
            ax.set_xlabel("t (s)", fontsize=8)
            ax.tick_params(labelbottom=True)
    handles, legend_labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, legend_labels, loc="outside lower center", ncols=len(legend_labels), fontsize=7)
    fig.suptitle(title, fontsize=10)
    _save(fig, path_angles)
    fig = Figure(figsize=(7.5, 4))
    ax = fig.add_subplot()
    x = np.arange(n)
    iae = np.asarray(sim.iae, dtype=float)[:m]
    w = 0.8 / m
    for c in range(m):
        ax.bar(x + (c - (m - 1) / 2) * w, iae[c], w, label=labels[c])
    if np.all(iae > 0) and iae.max() / iae.min() > 100:
        ax.set_yscale("log")
    ax.set_xticks(x, names[:n])
    ax.set_ylabel("IAE (rad)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(title, fontsize=9)
    _save(fig, path_iae)
    return path_angles, path_iae
