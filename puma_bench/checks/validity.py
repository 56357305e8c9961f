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
pandas DataFrames; :func:`validity_section` renders one as a markdown section. The pieces:
:mod:`.validity_measures` (closed forms), :mod:`.validity_tables` (one builder per table),
:mod:`.validity_result` (the result and its renderings); this module searches, assembles and is the
command. Same arguments ->
same bits: every draw comes from ``numpy.random.default_rng(seed)`` (pymoo seeds its own
``default_rng(seed)``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import yaml

from puma_bench.core import cpu_target
from puma_bench.core.disk_cache import cached_arrays
from puma_bench.core.paths import conf_dir, group_options
from puma_bench.core.provenance import package_versions
from puma_bench.core.schema import variable_names
from puma_bench.core.settings import VALIDITY, check, unknown_key_error
from puma_bench.model.scenario import Scenario, load_scenario
from puma_bench.problem.problem import batch_problem, decode, evaluate, variable_box

from . import engineering
from .validity_measures import hv_reference, nondominated
from .validity_result import ValidityResult, format_text, markdown
from .validity_tables import (
    Search,
    baselines_table,
    engineering_tables,
    objectives_table,
    probes_table,
    sweeps_table,
)

__all__ = ["BUDGET_KEYS", "ValidityResult", "check_validity", "format_text", "load_settings", "main",
           "validity_section"]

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


# ----------------------------------------------------------------------------------------------
# the check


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
    s = Search(sc=sc, robot=robot, lo=lo, hi=hi, names=names, objs=objs, ref=ref, U=U, X=X, F=F, source=source,
               idx=idx, front=front, Xf=Xf, Ff=Ff, Gf=Gf, Fr=Fr, Dr=Dr, Fg=Fg, Dg=Dg, rho_front=rho_front)

    # --- the tables, in this order (the draws of rng: the front sample, then the settling sample)
    objectives, dead, sub = objectives_table(s, ev, rng, B, T, reasons)
    sweeps, xb = sweeps_table(s, ev, dead, B, T, reasons)
    probe_table = probes_table(s, ev, xb, T, reasons)
    baselines = baselines_table(s, ev, B, T)
    engineer, margins = engineering_tables(sc, Gf, Ff, sub, idx, front, F, rng, B, T, reasons)
    tables = {"objectives": objectives, "sweeps": sweeps, "probes": probe_table, "baselines": baselines,
              "engineering": engineer, "margins": margins}
    return ValidityResult(robot=robot, scenario=scenario, seed=int(seed), settings=cfg, n_front=len(Ff),
                          n_evaluations=ev.n, front_unstable=front_unstable, tables=tables, reasons=tuple(reasons))


def _check_names(robot, scenario) -> None:
    for key, value in (("robot", robot), ("scenario", scenario)):
        options = group_options(key)
        if value not in options:
            raise ValueError(f"{key} must be one of {', '.join(options)}, got {value!r}")


def validity_section(result: ValidityResult | None = None, *, robot: str = "puma560",
                     scenario: str = "realistic", seed: int = 0, level: int = 2, **budget) -> str:
    """A markdown section of a report: the check's verdict and its tables (:func:`.validity_result.markdown`).

    Pass a :class:`ValidityResult`, or the arguments of :func:`check_validity` to run it here.
    ``level``: heading level of the section title.
    """
    if result is None:
        result = check_validity(robot, scenario, seed, **budget)
    return markdown(result, level)


def cached_section(robot: str, scenario: str, level: int = 2) -> tuple[str, bool]:
    """(:func:`validity_section` of the default check of ``robot`` x ``scenario``, passed?), computed once per
    machine and code: the study's report checks every problem it reads (about 13 s each), again at each report.

    Kept by :func:`puma_bench.core.disk_cache.cached_arrays`, named by the SHA-256 of the arguments, the package
    versions, the CPU target and the bytes of every source file of the layers the check may reach and of conf/:
    any change of that code, a config or a dependency is another file, computed again. The check is the same
    bits for the same arguments on the same target, so a kept section is the text the check would give."""
    root = Path(__file__).resolve().parents[1]
    # every layer the check may import (tests/test_layers.py: none above checks but app and testing)
    sources = sorted([*(p for p in root.rglob("*.py") if p.relative_to(root).parts[0] not in ("app", "testing")),
                      *conf_dir().rglob("*.yaml")])
    key = {"robot": robot, "scenario": scenario, "level": level, "versions": package_versions(),
           "cpu_target": cpu_target.describe()}

    def compute():
        result = check_validity(robot, scenario)
        return {"markdown": np.array(validity_section(result, level=level)), "passed": np.array(result.passed)}

    out = cached_arrays("validity", key, sources, compute)
    return str(out["markdown"]), bool(out["passed"])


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
