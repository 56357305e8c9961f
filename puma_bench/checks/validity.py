"""Validity check of a tuning problem: does a robot x scenario measure search, or its search box?

``python -m puma_bench.validity robot=puma560 scenario=realistic [seed=0] [pop_size=.. n_gen=..]``
prints four tables and exits 0 with a ``PASS`` line, or 1 with one ``FAIL:`` line per reason
(issue 12, item 4). Thresholds and budgets, with the reason for each value: ``conf/validity.yaml``.

1. *Box binding*: per objective, the best value found by uniform random sampling plus a short
   NSGA-II run (pymoo; its first population holds the uniform gain vectors of 4) and whether the
   gains of that joint at the minimiser lie on the box boundary (within ``boundary_rtol`` of the
   box width); one-dimensional sweeps of each gain over its range around the best compromise, and
   whether that joint's IAE is smallest at a bound.
2. *Outside the box*: fixed out-of-box gain vectors (scaled uniform vectors, the paper's Table 1
   when the robot has it), evaluated with ``allow_out_of_bounds=True``, and how many points of the
   in-box front each Pareto-dominates.
3. *Objective activity*: per objective, the mean tracking error on the front (rad = IAE /
   n_samples), its span over random samples (dead below ``dead_span``), and its change when the
   front is re-evaluated with the Coulomb smoothing eps halved and the RK4 substeps doubled.
4. *Trivial baselines*: HV of the corner point (every gain at its upper bound), of the best uniform
   gain vector, and of random search at equal evaluations, against NSGA-II, on objectives divided
   by the scenario's HV reference point.

A failure is box binding (1), a dominating outside probe (2), or a dead or numerical objective (3);
the baselines (4) are reported, not judged. The "own gains" of objective IAE_j are kp_j and kd_j:
computed torque decouples the joints nominally, so IAE_j is governed by them; the other gains at
the minimiser of IAE_j are whatever the search left there and are listed, not judged.

For a report: :func:`check_validity` returns a :class:`ValidityResult` whose ``tables`` are tidy
pandas DataFrames; :func:`validity_section` renders one as a markdown section. Same arguments ->
same bits: every draw comes from ``numpy.random.default_rng(seed)`` (pymoo seeds its own
``default_rng(seed)``).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass, field

import moocore
import numpy as np
import pandas as pd
import yaml

from puma_bench.core.paths import conf_dir, group_options
from puma_bench.core.schema import variable_names
from puma_bench.core.settings import VALIDITY, check, unknown_key_error
from puma_bench.indicators.hypervolume import unit_hypervolume as hypervolume
from puma_bench.model.robots import robot_data
from puma_bench.model.scenario import Scenario, load_scenario
from puma_bench.model.stability import spectral_radius
from puma_bench.model.stable_gains import contains
from puma_bench.problem import problem
from puma_bench.problem.problem import batch_problem, decode, encode, evaluate, variable_box

from . import engineering

BUDGET_KEYS = tuple(VALIDITY["budget"].schema)   # the check's budget: settings.VALIDITY


# ----------------------------------------------------------------------------------------------
# settings


def load_settings(**budget) -> dict:
    """``conf/validity.yaml`` as {"budget": {...}, "thresholds": {...}}, budget keys overridden."""
    with open(conf_dir() / "validity.yaml") as fh:
        cfg = check(yaml.safe_load(fh), VALIDITY, "validity")
    rules = VALIDITY["budget"].schema
    for key, value in budget.items():
        if key not in rules:
            raise unknown_key_error(key, rules, how=" (a budget key)")
        cfg["budget"][key] = rules[key](value, key)
    return cfg


def hv_reference(sc: Scenario) -> np.ndarray:
    """The scenario's HV reference point, rad: ``problem.hv_reference(sc)`` where the suite has it
    (reference points resolved outside the Scenario), else the Scenario's own field."""
    fn = getattr(problem, "hv_reference", None)
    return np.asarray(fn(sc) if callable(fn) else sc.hv_reference, dtype=float)


# ----------------------------------------------------------------------------------------------
# pieces with closed forms (unit-tested on their own)


def boundary_side(X, lower, upper, rtol: float) -> np.ndarray:
    """Per gain, -1 if within ``rtol`` x (upper - lower) of the lower bound, +1 of the upper, else 0."""
    X = np.asarray(X, dtype=float)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    tol = rtol * (upper - lower)
    side = np.zeros(X.shape, dtype=int)
    side[X <= lower + tol] = -1
    side[X >= upper - tol] = 1
    return side


def minimum_at_end(values) -> int:
    """-1 if the first value of a sweep is strictly below every other, +1 if the last is, else 0
    (a flat sweep has no minimum at a bound; flat objectives are the activity check's business)."""
    v = np.asarray(values, dtype=float)
    if len(v) < 2:
        return 0
    if v[0] < v[1:].min():
        return -1
    if v[-1] < v[:-1].min():
        return 1
    return 0


def dominated_counts(P, F) -> np.ndarray:
    """(len(P),) int: how many rows of ``F`` each row of ``P`` Pareto-dominates (minimisation:
    <= in every objective, < in one)."""
    P, F = np.atleast_2d(np.asarray(P, dtype=float)), np.atleast_2d(np.asarray(F, dtype=float))
    if P.size == 0 or F.size == 0:
        return np.zeros(len(P), dtype=int)
    le = (P[:, None, :] <= F[None, :, :]).all(2)
    lt = (P[:, None, :] < F[None, :, :]).any(2)
    return (le & lt).sum(1)


def relative_change(F, G) -> np.ndarray:
    """Per column, sum|G - F| / sum F (0 where both are 0, 1 where only F sums to 0)."""
    F, G = np.asarray(F, dtype=float), np.asarray(G, dtype=float)
    num, den = np.abs(G - F).sum(0), F.sum(0)
    out = np.where(num == 0, 0.0, 1.0)
    return np.divide(num, den, out=out, where=den > 0)


def nominal_radius(sc: Scenario, kp, kd):
    """Spectral radius of the nominal sampled-data loop per joint (puma_bench.model.stability: double
    integrator, ZOH, the scenario's delay and velocity estimate) for gains kp, kd (broadcast), or
    None when the scenario is not a sampled-data loop. A diagnostic, not a verdict: >= 1 means the
    nominal loop is unstable, which a 1 s horizon with saturated torques may not show as divergence."""
    if sc.control != "zoh":
        return None
    return spectral_radius(np.asarray(kp, float), np.asarray(kd, float), sc.dt,
                           int(getattr(sc, "delay_periods", 0)), str(getattr(sc, "velocity", "measured")))


def nondominated(F) -> np.ndarray:
    """(N,) bool: non-dominated rows, one of each set of duplicates kept (moocore)."""
    F = np.asarray(F, dtype=float)
    return np.asarray(moocore.is_nondominated(F), dtype=bool) if len(F) else np.zeros(0, bool)


# ----------------------------------------------------------------------------------------------
# the check


@dataclass(frozen=True)
class ValidityResult:
    """Outcome of :func:`check_validity`.

    tables (tidy pandas DataFrames, IAE in rad, gains in 1/s^2 (kp) and 1/s (kd)):
      ``objectives``: one row per objective -- best value found, who found it, its own gains and
          their boundary side, other gains on the boundary, span over random samples, mean error on
          the front, relative change with eps halved and with substeps doubled, verdicts;
      ``sweeps``: one row per gain -- the grid's range, the gain and IAE of its joint at the sweep's
          minimum, the minimum of the normalised IAE sum, the bound side of both;
      ``probes``: one row per probe -- gains, in box?, diverged?, IAE sum, front points dominated;
      ``baselines``: one row per baseline -- evaluations, points, HV and how it was computed.
    reasons: one line per failure (empty = PASS).
    """

    robot: str
    scenario: str
    seed: int
    settings: dict
    n_front: int
    n_evaluations: int
    front_unstable: float | None = None   # fraction of front points with a nominally unstable joint
    tables: dict = field(default_factory=dict)
    reasons: tuple = ()

    @property
    def passed(self) -> bool:
        return not self.reasons


class _Counter:
    def __init__(self):
        self.n = 0

    def __call__(self, X, sc, **kw):
        F, div = evaluate(X, sc, return_diverged=True, **kw)
        self.n += len(F)
        return F, div


def _nsga2(sc: Scenario, pop_size: int, n_gen: int, seed: int, X0: np.ndarray):
    """All (X, F, diverged) a pymoo NSGA-II run evaluates on the in-box problem (default operators),
    from the initial population ``X0`` (pop_size, n_var): the back end's pymoo problem, which keeps what
    it evaluated."""
    from pymoo.algorithms.moo.nsga2 import NSGA2

    from puma_bench.optimise.backends.pymoo_backend import PymooProblem

    problem = PymooProblem(batch_problem(sc))
    algo = NSGA2(pop_size=pop_size, sampling=X0)
    algo.setup(problem, termination=("n_gen", n_gen + 1), seed=seed, verbose=False)
    while algo.has_next():
        algo.next()
    X, F, D = problem.drain()
    return X, F, np.asarray(D, dtype=bool)


def _probes(sc: Scenario, scales, robot: str, best: np.ndarray) -> list[tuple[str, np.ndarray]]:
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


def check_validity(robot: str = "puma560", scenario: str | Scenario = "realistic", seed: int = 0,
                   **budget) -> ValidityResult:
    """Run the validity check of ``robot`` x ``scenario`` (names of conf/robot, conf/scenario; or a
    loaded :class:`Scenario`, e.g. a variant made with ``dataclasses.replace``, for that robot).

    ``budget``: overrides of conf/validity.yaml's budget (pop_size, n_gen, n_sweep, n_uniform,
    front_max). Raises ValueError naming the key and the allowed values for bad arguments.
    """
    if isinstance(scenario, Scenario):
        _check_names(robot, "realistic")
        sc, scenario = scenario, scenario.name
    else:
        _check_names(robot, scenario)
        sc = load_scenario(scenario, robot=robot)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    cfg = load_settings(**budget)
    B, T = cfg["budget"], cfg["thresholds"]
    n, lo, hi = sc.n_joints, *variable_box(sc)      # the optimisers' variables (gains, or the unit squares)
    stable = sc.space is not None                     # a stable gain space: its faces are margins
    ref = hv_reference(sc)
    names = variable_names(n) if not stable else [f"u{j}" for j in range(1, n + 1)] + [f"v{j}" for j in range(1, n + 1)]
    objs = [f"IAE_{j + 1}" for j in range(n)]
    ev = _Counter()
    rng = np.random.default_rng(seed)
    reasons: list[str] = []

    # --- search: NSGA-II from a random start, as the benchmarked algorithms start, then random
    # sampling at the same number of evaluations
    U = lo + np.linspace(0.0, 1.0, B["n_uniform"] + 1)[1:, None] * (hi - lo)   # the uniform family (baseline)
    X0 = rng.uniform(lo, hi, (B["pop_size"], sc.n_var))
    Xg, Fg, Dg = _nsga2(sc, B["pop_size"], B["n_gen"], seed, X0)
    ev.n += len(Fg)
    Xr = rng.uniform(lo, hi, (len(Fg), sc.n_var))
    Fr, Dr = ev(decode(Xr, sc), sc)
    X = np.vstack([Xr, Xg])
    F = np.vstack([Fr, Fg])
    ok = ~np.r_[Dr, Dg]
    source = np.r_[np.zeros(len(Fr), int), np.ones(len(Fg), int)]
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        raise ValueError(f"every one of the {len(F)} in-box gain vectors diverged on robot {robot!r} x scenario "
                         f"{scenario!r}: there is no front to check")
    front = idx[nondominated(F[idx])]
    Ff, Xf = F[front], X[front]
    Gf = decode(Xf, sc)                                # the front's gains
    rho_front = engineering.loop_radius(sc, Gf)
    front_unstable = None if rho_front is None else float((rho_front >= 1).any(1).mean())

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
    objectives = pd.DataFrame(rows)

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
    sweeps = pd.DataFrame(rows)

    # --- outside the box (or the stable space): informative there, a failure for a box
    probes = _probes(sc, T["probe_scales"], robot, decode(xb[None], sc)[0])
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
    probe_table = pd.DataFrame(rows)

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
    baselines = pd.DataFrame(rows)

    engineer, margins = _engineering(sc, Gf, Ff, sub, idx, front, F, rng, B, T, reasons)
    tables = {"objectives": objectives, "sweeps": sweeps, "probes": probe_table, "baselines": baselines,
              "engineering": engineer, "margins": margins}
    return ValidityResult(robot=robot, scenario=scenario, seed=int(seed), settings=cfg, n_front=len(Ff),
                          n_evaluations=ev.n, front_unstable=front_unstable, tables=tables, reasons=tuple(reasons))


def _engineering(sc, Gf, Ff, sub, idx, front, F, rng, B, T, reasons) -> tuple[pd.DataFrame, pd.DataFrame]:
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


def _check_names(robot, scenario) -> None:
    for key, value in (("robot", robot), ("scenario", scenario)):
        options = group_options(key)
        if value not in options:
            raise ValueError(f"{key} must be one of {', '.join(options)}, got {value!r}")


# ----------------------------------------------------------------------------------------------
# rendering


def _fmt(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (float, np.floating)):
        return f"{v:.4g}"
    return str(v)


def _side(v: int) -> str:
    return {-1: "lower", 1: "upper"}.get(int(v), "-")


def _display(result: ValidityResult) -> dict:
    """The tables with readable columns (shared by the text and markdown renderings)."""
    t = result.tables
    o = t["objectives"].copy()
    o["kp_side"] = o["kp_side"].map(_side)
    o["kd_side"] = o["kd_side"].map(_side)
    for c in ("change_eps_half", "change_substeps_x2"):
        o[c] = (100 * o[c]).map(lambda v: f"{v:.3g} %")
    o["other_gains_on_bound"] = o["other_gains_on_bound"].replace("", "-")
    s = t["sweeps"].copy()
    s["own_min_side"] = s["own_min_side"].map(_side)
    s["sum_min_side"] = s["sum_min_side"].map(_side)
    return {"objectives": o, "sweeps": s, "probes": t["probes"], "baselines": t["baselines"],
            "engineering": t["engineering"], **({"margins": t["margins"]} if len(t["margins"]) else {})}


TITLES = {
    "objectives": "Objectives: best value, own gains of the minimiser, activity and numerical sensitivity",
    "sweeps": "1-D sweeps of each gain around the best compromise",
    "probes": "Outside the box: probes evaluated with allow_out_of_bounds=True",
    "baselines": "Trivial baselines (HV of objectives / hv_reference, reference point 1)",
    "engineering": "What an engineer checks on the front: (a) saturation off, (b) settling, (c) stability, (d) margins",
    "margins": "The IAE optimum against the maximum-sensitivity bound (best IAE per joint, stiffest face)",
}


def _header(result: ValidityResult) -> str:
    b = result.settings["budget"]
    return (f"validity of robot={result.robot} scenario={result.scenario} seed={result.seed}: NSGA-II "
            f"{b['pop_size']} x ({b['n_gen']} + 1) + random sampling at equal evaluations, "
            f"{result.n_evaluations} simulations, in-box front of {result.n_front} points"
            + ("" if result.front_unstable is None else
               f", {100 * result.front_unstable:.3g} % of them nominally unstable (spectral radius >= 1 on a joint)"))


def _verdict(result: ValidityResult) -> list[str]:
    if result.passed:
        return [f"PASS: robot={result.robot} scenario={result.scenario} measures search, not its box"]
    return [f"FAIL: {r}" for r in result.reasons]


def format_text(result: ValidityResult) -> str:
    """The console rendering: header, the four tables, then PASS or one FAIL line per reason."""
    out = [_header(result)]
    for key, df in _display(result).items():
        out += ["", TITLES[key], df.to_string(index=False, float_format=lambda v: f"{v:.4g}")]
    return "\n".join(out + [""] + _verdict(result))


def _md_table(df: pd.DataFrame) -> list[str]:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for _, row in df.iterrows():
        lines.append("| " + " | ".join(_fmt(row[c]).replace("|", "\\|") for c in cols) + " |")
    return lines


def validity_section(result: ValidityResult | None = None, *, robot: str = "puma560",
                     scenario: str = "realistic", seed: int = 0, level: int = 2, **budget) -> str:
    """A markdown section of a report: the check's verdict and its four tables.

    Pass a :class:`ValidityResult`, or the arguments of :func:`check_validity` to run it here.
    ``level``: heading level of the section title.
    """
    if result is None:
        result = check_validity(robot, scenario, seed, **budget)
    h = "#" * level
    out = [
        f"{h} Validity of the problem: {result.robot} x {result.scenario}",
        "",
        ("**PASS**" if result.passed else "**FAIL**")
        + f" -- {_header(result)}"
        + (f" (`python -m puma_bench.validity robot={result.robot} scenario={result.scenario} seed={result.seed}`)."),
        "",
    ]
    if not result.passed:
        out += [f"- {r}" for r in result.reasons] + [""]
    for key, df in _display(result).items():
        out += [f"{h}# {TITLES[key]}", ""] + _md_table(df) + [""]
    return "\n".join(out)


# ----------------------------------------------------------------------------------------------
# command line


def parse_args(argv) -> dict:
    """``key=value`` arguments -> check_validity keyword arguments; ValueError names a bad key."""
    allowed = ("robot", "scenario", "seed") + BUDGET_KEYS
    kw: dict = {}
    for arg in argv:
        key, sep, value = arg.partition("=")
        if not sep or key not in allowed:
            raise ValueError(f"arguments are key=value with key one of {', '.join(allowed)}, got {arg!r}")
        if key in ("robot", "scenario"):
            kw[key] = value
            continue
        try:
            kw[key] = int(value)
        except ValueError:
            raise ValueError(f"{key} must be an integer, got {value!r}") from None
    _check_names(kw.get("robot", "puma560"), kw.get("scenario", "realistic"))
    if "seed" in kw and kw["seed"] < 0:
        raise ValueError(f"seed must be an integer >= 0, got {kw['seed']}")
    load_settings(**{k: v for k, v in kw.items() if k in BUDGET_KEYS})
    load_scenario(
        kw.get("scenario", "realistic"), robot=kw.get("robot", "puma560")
    )  # e.g. a trajectory the robot lacks
    return kw


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        kw = parse_args(argv)
    except ValueError as err:
        print(f"puma_bench.validity: error: {err}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    result = check_validity(**kw)
    print(format_text(result))
    # timing on stderr: stdout is the same bits for the same arguments
    print(f"validity: {time.perf_counter() - t0:.1f} s, {result.n_evaluations} simulations", file=sys.stderr)
    return 0 if result.passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
