"""The validity check's tables, one builder each, from one :class:`Search` (NSGA-II and random sampling on
the problem, :func:`puma_bench.checks.validity.search`): the objectives (best value, own gains, activity,
numerical sensitivity), the 1-D sweeps of each gain, the probes outside the search space, the trivial
baselines and the engineer's checks. Each builder appends its failure lines to ``reasons``; they run in
this order, so that the draws of the one generator come in the same order (same arguments, same bits)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pandas as pd

from puma_bench.indicators.hypervolume import unit_hypervolume as hypervolume
from puma_bench.model.robots import robot_data
from puma_bench.model.scenario import Scenario
from puma_bench.model.stable_gains import contains
from puma_bench.problem.problem import decode, encode

from . import engineering
from .validity_measures import boundary_side, dominated_counts, minimum_at_end, nondominated, relative_change


@dataclass(frozen=True)
class Search:
    """What the check's search found, in the optimisers' variables (rad for IAE): ``X``, ``F`` every
    evaluated vector (random first, then NSGA-II; ``source`` 0 / 1), ``idx`` the non-diverged rows,
    ``front`` the rows of the in-box front (``Xf``, ``Ff``; ``Gf`` its gains), ``Fr, Dr`` / ``Fg, Dg``
    random search's and NSGA-II's values and divergence flags, ``U`` the uniform family, ``ref`` the HV
    reference point, ``rho_front`` the front's nominal spectral radii (None off a sampled-data loop)."""

    sc: Scenario
    robot: str
    lo: np.ndarray
    hi: np.ndarray
    names: list
    objs: list
    ref: np.ndarray
    U: np.ndarray
    X: np.ndarray
    F: np.ndarray
    source: np.ndarray
    idx: np.ndarray
    front: np.ndarray
    Xf: np.ndarray
    Ff: np.ndarray
    Gf: np.ndarray
    Fr: np.ndarray
    Dr: np.ndarray
    Fg: np.ndarray
    Dg: np.ndarray
    rho_front: np.ndarray | None

    @property
    def n(self) -> int:
        return self.sc.n_joints

    @property
    def stable(self) -> bool:
        """A stable gain space: its faces are margins, not a box's arbitrary bounds."""
        return self.sc.space is not None


def _unpack(s: Search):
    return (s.sc, s.n, s.lo, s.hi, s.stable, s.ref, s.names, s.objs, s.X, s.F, s.idx, s.Ff, s.Xf, s.Gf)


def objectives_table(s: Search, ev, rng: np.random.Generator, B: dict, T: dict, reasons: list):
    """(table, dead, sub): per objective its best value and minimiser's own gains, its activity (span over
    random samples, ``dead``) and its change with the Coulomb smoothing halved and the RK4 substeps doubled
    on ``sub``, a sample of the front's rows (at most ``front_max``, drawn from ``rng``)."""
    sc, n, lo, hi, stable, ref, names, objs, X, F, idx, Ff, Xf, Gf = _unpack(s)
    Fr, Dr, source, front, rho_front = s.Fr, s.Dr, s.source, s.front, s.rho_front
    # --- objective activity
    span_rows = ~Dr[: T["span_samples"]]
    Fs = Fr[: T["span_samples"]][span_rows]
    span = Fs.max(0) - Fs.min(0) if len(Fs) else np.zeros(n)
    dead = span < T["dead_span"]
    sub = np.arange(len(front))
    if len(sub) > B["front_max"]:
        sub = np.sort(rng.choice(len(sub), B["front_max"], replace=False))
    base = Ff[sub]
    F_eps, _ = ev(Gf[sub], dataclasses.replace(sc, coulomb_smoothing=sc.coulomb_smoothing / 2))
    F_sub, _ = ev(Gf[sub], dataclasses.replace(sc, substeps=2 * sc.substeps))
    # a front point diverging under a variant gets the penalty: a huge change, as it should be
    ch_eps, ch_sub = relative_change(base, F_eps), relative_change(base, F_sub)
    numerical = (ch_eps > T["sensitivity_rtol"]) | (ch_sub > T["sensitivity_rtol"])

    # --- box binding: per-objective minimisers (in a stable space the faces are margins: reported)
    rows = []
    for j in range(n):
        i = idx[np.argmin(F[idx, j])]
        side = boundary_side(X[i], lo, hi, T["boundary_rtol"])
        gi = decode(X[i:i + 1], sc)[0]
        own = [j, n + j]
        bound_own = [f"{names[k]}={X[i, k]:.4g} ({'upper' if side[k] > 0 else 'lower'})" for k in own if side[k]]
        others = [names[k] for k in range(sc.n_var) if side[k] and k not in own]
        binding = bool(bound_own) and not dead[j] and not stable
        rows.append({
            "objective": objs[j], "best_iae": F[i, j], "found_by": ("random", "nsga2")[source[i]],
            "kp": gi[j], "kd": gi[n + j], **({"u": X[i, j], "v": X[i, n + j]} if stable else {}),
            "kp_side": int(side[j]), "kd_side": int(side[n + j]), "other_gains_on_bound": ", ".join(others),
            **({} if rho_front is None else {"rho_nominal": float(engineering.loop_radius(sc, gi[None])[0, j])}),
            "span_random": span[j], "front_mean_error_rad": Ff[:, j].mean() / sc.n_samples,
            "front_min_error_rad": Ff[:, j].min() / sc.n_samples,
            "change_eps_half": ch_eps[j], "change_substeps_x2": ch_sub[j],
            "dead": bool(dead[j]), "numerical": bool(numerical[j]),
            ("on_margin" if stable else "box_bound"): bool(bound_own) if stable else binding,
        })
        if dead[j]:
            reasons.append(f"dead objective: {objs[j]} spans {span[j]:.3g} rad over the {len(Fs)} non-diverged of "
                           f"{min(T['span_samples'], len(Fr))} random in-box gain vectors (< {T['dead_span']:g} rad)")
        if binding:
            reasons.append(
                f"box binding: the best {objs[j]} found, {F[i, j]:.4g} rad, has "
                f"{' and '.join(bound_own)} on the box boundary (within {T['boundary_rtol']:g} of the width)"
            )
        for what, ch in (("eps halved", ch_eps[j]), ("RK4 substeps doubled", ch_sub[j])):
            if ch > T["sensitivity_rtol"]:
                reasons.append(f"numerical objective: {objs[j]} on the front changes by {100 * ch:.3g} % with {what} "
                               f"(> {100 * T['sensitivity_rtol']:g} %; front mean error "
                               f"{Ff[:, j].mean() / sc.n_samples:.3g} rad)")
    return pd.DataFrame(rows), dead, sub



def sweeps_table(s: Search, ev, dead, B: dict, T: dict, reasons: list):
    """(table, xb): 1-D sweeps of each variable over its range around the best compromise ``xb``, and where
    its joint's IAE and the normalised IAE sum are smallest."""
    sc, n, lo, hi, stable, ref, names, objs, X, F, idx, Ff, Xf, Gf = _unpack(s)
    # --- box binding: 1-D sweeps around the best compromise
    from puma_bench.indicators.metrics import best_compromise

    xb = Xf[best_compromise(Ff)]
    grid = np.linspace(0.0, 1.0, B["n_sweep"])
    S = np.repeat(xb[None, :], sc.n_var * len(grid), axis=0)
    for k in range(sc.n_var):
        S[k * len(grid):(k + 1) * len(grid), k] = lo[k] + grid * (hi[k] - lo[k])
    Fsw, Dsw = ev(decode(S, sc), sc)
    rows = []
    for k in range(sc.n_var):
        j = k % n
        blk = slice(k * len(grid), (k + 1) * len(grid))
        own = Fsw[blk, j]
        total = (Fsw[blk] / ref).sum(1)
        end_own, end_sum = minimum_at_end(own), minimum_at_end(total)
        a, b = int(np.argmin(own)), int(np.argmin(total))
        rows.append({
            "gain": names[k], "compromise": xb[k], "lower": lo[k], "upper": hi[k], "objective": objs[j],
            "argmin_own": S[blk][a, k], "min_own_iae": own[a], "own_min_side": end_own,
            "argmin_sum": S[blk][b, k], "min_norm_sum": total[b], "sum_min_side": end_sum,
            "diverged": int(Dsw[blk].sum()),
        })
        if end_own and not dead[j] and not stable:
            where = "upper" if end_own > 0 else "lower"
            inside = np.delete(own, 0 if end_own < 0 else -1).min()
            reasons.append(f"box binding: sweeping {names[k]} over [{lo[k]:g}, {hi[k]:g}] around the best compromise, "
                           f"{objs[j]} is smallest at the {where} bound ({own[a]:.4g} rad; {inside:.4g} rad inside)")
    return pd.DataFrame(rows), xb



def probes_table(s: Search, ev, xb, T: dict, reasons: list) -> pd.DataFrame:
    """Gain vectors outside the search space (:func:`probes`), evaluated with ``allow_out_of_bounds``, and
    how many points of the in-box front each dominates."""
    sc, n, lo, hi, stable, ref, names, objs, X, F, idx, Ff, Xf, Gf = _unpack(s)
    robot = s.robot
    # --- outside the box (or the stable space): informative there, a failure for a box
    probes = outside_probes(sc, T["probe_scales"], robot, decode(xb[None], sc)[0])
    P = np.array([p for _, p in probes])
    Fp, Dp = ev(P, sc, allow_out_of_bounds=True)
    in_box = contains(sc.space, P) if stable else ((P >= sc.gain_lower) & (P <= sc.gain_upper)).all(1)
    counts = dominated_counts(Fp[~Dp], Ff)
    dom = np.zeros(len(P), int)
    dom[~Dp] = counts
    rho_p = engineering.loop_radius(sc, P)
    rows = []
    for (label, p), f, d, inb, c, k in zip(probes, Fp, Dp, in_box, dom, range(len(P))):
        rows.append({"probe": label, "in_box": bool(inb), "diverged": bool(d), "iae_sum": f.sum(),
                     "norm_sum": (f / ref).sum(), "front_dominated": int(c),
                     **({} if rho_p is None else {"rho_nominal": float(rho_p[k].max())}),
                     "kp": " ".join(f"{v:.4g}" for v in p[:n]), "kd": " ".join(f"{v:.4g}" for v in p[n:])})
        if c and not inb and not stable:
            reasons.append(f"outside probe dominates: {label} (IAE sum {f.sum():.4g} rad) Pareto-dominates {c} of the "
                           f"{len(Ff)} points of the in-box front (front's smallest IAE sum {Ff.sum(1).min():.4g} rad)")
    return pd.DataFrame(rows)



def baselines_table(s: Search, ev, B: dict, T: dict) -> pd.DataFrame:
    """HV (objectives / the reference point) of the corner point, the best uniform gain vector, random
    search, NSGA-II and their joint front."""
    sc, n, lo, hi, stable, ref, names, objs, X, F, idx, Ff, Xf, Gf = _unpack(s)
    U, Fr, Dr, Fg, Dg = s.U, s.Fr, s.Dr, s.Fg, s.Dg
    # --- trivial baselines on objectives / hv_reference
    Fu, Du = ev(decode(U, sc), sc)
    hv = lambda Z: hypervolume(Z, T["hv_exact_max"], T["hv_approx_samples"])  # noqa: E731
    rows = []
    corner = Fu[-1]                         # s = 1: every gain at its upper bound
    h, m = hv(corner[None] / ref)
    rows.append({"baseline": "corner point (all variables at the upper bound)", "evaluations": 1, "points": 1,
                 "hv": h, "method": m})
    hu = [hv(f[None] / ref)[0] if not d else 0.0 for f, d in zip(Fu, Du)]
    s_best = int(np.argmax(hu))
    rows.append({"baseline": f"best uniform gain vector (s = {(s_best + 1) / B['n_uniform']:.3g} of the box)",
                 "evaluations": len(U), "points": 1, "hv": hu[s_best], "method": "exact"})
    for label, FF, DD in (("random search", Fr, Dr),
                          ("NSGA-II (all evaluated, from a random start)", Fg, Dg),
                          ("random + NSGA-II front", Ff, np.zeros(len(Ff), bool))):
        G = FF[~DD]
        G = G[nondominated(G)] if len(G) else G
        h, m = hv(G / ref)
        rows.append({"baseline": label, "evaluations": len(FF) if label != "random + NSGA-II front" else len(F),
                     "points": len(G), "hv": h, "method": m})
    return pd.DataFrame(rows)



def engineering_tables(sc, Gf, Ff, sub, idx, front, F, rng, B, T, reasons) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The engineer's checks on the front (engineering module): (a) no divergence without saturation,
    (b) settled after the motion, (c) nominally stable on every joint at every payload, (d) the share
    of front points on the stable space's margins and the IAE optimum against the Ms bound."""
    n = sc.n_joints
    rows = []
    div = engineering.unsaturated_divergence(sc, Gf)
    rows.append({"check": "(a) diverges with saturation and rate limit off", "front_points": len(Gf),
                 "failing": int(div.sum()), "worst": f"{div.mean():.3g} of the front"})
    if div.any():
        reasons.append(f"(a) unsaturated divergence: {int(div.sum())} of the {len(Gf)} front points diverge with "
                       "torque saturation off (the limits hold an unstable loop)")
    pick = np.arange(len(Gf))
    if len(pick) > B["settle_max"]:
        pick = np.sort(rng.choice(len(Gf), B["settle_max"], replace=False))
    minimisers = [int(np.flatnonzero(front == idx[np.argmin(F[idx, j])])[0]) for j in range(n)]
    pick = np.union1d(pick, minimisers)
    drift, swing, turns = engineering.settling(sc, Gf[pick], T["settle_hold"], T["settle_tail"])
    ratio = np.divide(drift, swing, out=np.zeros_like(drift), where=swing > 0)
    bad_j = (drift > T["settle_tol"]) & (ratio > T["settle_ratio"])
    bad = bad_j.any(1)
    rows.append({"check": f"(b) error in the last {T['settle_tail']:g} s of a {T['settle_hold']:g} s hold moves "
                          f"> {T['settle_tol']:g} rad and > {T['settle_ratio']:g} x its move over the hold",
                 "front_points": len(pick), "failing": int(bad.sum()),
                 "worst": f"{np.max(drift):.3g} rad, tail/hold {np.max(ratio):.3g}, "
                          f"{int(turns.max())} direction changes"})
    if bad.any():
        j = int(np.unravel_index(np.argmax(np.where(bad_j, drift, 0)), drift.shape)[1])
        reasons.append(f"(b) not settled after the motion: {int(bad.sum())} of {len(pick)} front points still move by "
                       f"up to {np.max(np.where(bad_j, drift, 0)):.3g} rad (joint {j + 1}) in the last "
                       f"{T['settle_tail']:g} s of a {T['settle_hold']:g} s hold, as much as before (limit cycle)")
    rho = engineering.loop_radius(sc, Gf)
    if rho is not None:
        unstable = (rho >= 1).any(1)
        rows.append({"check": "(c) nominal loop unstable on a joint at some payload", "front_points": len(Gf),
                     "failing": int(unstable.sum()), "worst": f"spectral radius {rho.max():.4g}"})
        if unstable.any():
            reasons.append(f"(c) nominally unstable: {int(unstable.sum())} of the {len(Gf)} front points have a joint "
                           f"whose nominal loop is unstable at some payload (spectral radius up to {rho.max():.4g})")
    if sc.space is not None:
        U = encode(Gf, sc)
        on = ((U <= T["boundary_rtol"]) | (U >= 1 - T["boundary_rtol"])).any(1)
        rows.append({"check": "(d) on a margin (a face of the stable space, within boundary_rtol)",
                     "front_points": len(Gf), "failing": 0, "worst": f"{on.mean():.3g} of the front (allowed)"})
    margins = pd.DataFrame(engineering.margin_sweep(sc, T["margin_ms"]))
    return pd.DataFrame(rows), margins


def outside_probes(sc: Scenario, scales, robot: str, best: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Gain vectors outside the search space: for a box, multiples of its upper corner; for a stable
    space, the best compromise's kp and kd scaled beyond it. And the paper's Table 1 where the robot has it."""
    n = sc.n_joints
    out = []
    if sc.space is not None:
        for c in scales:
            out.append((f"best compromise, kp x {c:g}", np.r_[c * best[:n], best[n:]]))
            out.append((f"best compromise, kp and kd x {c:g}", c * best))
    else:
        hi = sc.gain_upper
        kp_max, kd_max = hi[:n], hi[n:]
        for c in scales:
            kp = c * kp_max
            out.append((f"kp={c:g}*kp_max, kd=2*sqrt(kp)", np.r_[kp, 2.0 * np.sqrt(kp)]))
        grid = [1.0] + [float(c) for c in scales]
        for a in grid:
            for b in grid:
                if a == 1.0 and b == 1.0:
                    continue
                out.append((f"kp={a:g}*kp_max, kd={b:g}*kd_max", np.r_[a * kp_max, b * kd_max]))
    refs = robot_data(robot).get("reference_gains", {}) or {}
    if "paper_table1" in refs and len(refs["paper_table1"]["kp"]) == n:
        out.append(("paper Table 1", np.asarray(refs["paper_table1"]["kp"] + refs["paper_table1"]["kd"], float)))
    return out
