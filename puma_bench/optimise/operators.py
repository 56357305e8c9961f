"""Variation operators: GEATbx real-valued recombination/mutation and the SBX + PM baseline.

The paper (Benzater & Chouraqui, section 4) replaces NSGA-II's SBX crossover and polynomial
mutation by the "real valued recombination" and "real valued mutation" of its reference [20],
H. Pohlheim, *GEATbx: Genetic and Evolutionary Algorithm Toolbox for use with Matlab*
(documentation, "Evolutionary Algorithms: Overview, Methods and Operators", sections on real
valued recombination and mutation; the operators go back to the Breeder Genetic Algorithm of
Muehlenbein & Schlierkamp-Voosen, Evol. Comput. 1(1), 1993). Its parameters: crossover
probability 0.9 per mating, mutation probability 1/12 per variable (n_var = 12).

Three layers, all parameters coming from ``conf/operators/<name>.yaml`` (nothing numeric is
defaulted here):

1. Pure-numpy cores over (M, n) arrays, every random draw from an explicit
   ``numpy.random.Generator`` (never numpy's global state): :func:`intermediate_recombination`
   (``line=True`` for line recombination), :func:`realvalued_mutation`, :func:`repair`.
   The cores do not repair; the operators below do.
2. pymoo operators :class:`IntermediateRecombination`, :class:`LineRecombination` (``Crossover``,
   2 parents -> 2 offspring) and :class:`RealValuedMutation` (``Mutation``); pymoo 0.6.2 passes a
   seeded Generator as ``random_state``. :func:`make_pymoo_operators` builds these, or pymoo's own
   ``SBX``/``PM`` for the baseline, from a config.
3. :func:`make_numpy_operators`: plain callables ``crossover(P1, P2, rng) -> (C1, C2)`` and
   ``mutation(X, rng) -> X'`` for the DEAP back end (the DEAP back end uses DEAP's own
   ``cxSimulatedBinaryBounded``/``mutPolynomialBounded`` for the baseline; numpy SBX/PM are
   provided anyway, wrapping pymoo's functional cores, so that any config also runs here).

Decisions
---------
* Repair (configurable, key ``repair``) is applied *inside* the real-valued operators, to every
  offspring they return: after recombination and again after mutation, so the output of each
  operator is always inside ``[xl, xu]`` (the DEAP side may call either one alone). Only
  out-of-bounds entries are touched. Rules (:data:`REPAIR_RULES`):

  - ``clip`` (default): x -> min(max(x, xl), xu); an out-of-bounds value lands *on* the bound.
  - ``reflect``: mirror at the violated bound, x = xl - e -> xl + e (x = xu + e -> xu - e); an
    overshoot larger than the box width is folded repeatedly (a triangle wave of period
    2 (xu - xl)), so the result is always inside. Unlike ``clip`` it puts no probability mass on
    the bounds.
  - ``random``: resample the out-of-bounds variable uniformly in [xl, xu] with the operator's
    Generator (loses all information about the parent for that variable).

  SBX (pymoo clamps inside ``cross_sbx``) and bounded polynomial mutation cannot leave the box by
  construction, i.e. they behave like ``clip``; a config with both baseline operators and
  ``repair`` other than ``clip`` is rejected, because the setting would silently do nothing.
* pymoo's ``Mutation.do`` mutates each individual with probability ``self.prob`` and only then
  applies the operator's own per-variable rate. Both mutation operators built here fix the
  individual-level ``prob`` at 1.0, so the *per-variable* rate is exactly ``prob_var``
  (``null`` in the config = 1/n_var = 1/12 for the PUMA problem). ``prob_var`` is set
  explicitly (pymoo's own fallback would be min(0.5, 1/n_var)).
* Mutation is vectorised: one Boolean (M, n) mask, then signs and exponents drawn only for the
  selected entries; no Python loop over individuals.
* Crossover probability is per mating (pymoo's ``Crossover.do`` draws it; a mating that does not
  cross returns copies of its two parents). The numpy crossover from :func:`make_numpy_operators`
  applies it too, row by row, unless built with ``apply_crossover_prob=False`` (for a DEAP loop
  that applies ``cxpb`` itself).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from pymoo.core.crossover import Crossover
from pymoo.core.mutation import Mutation
from pymoo.core.variable import get
from pymoo.operators.crossover.sbx import SBX, cross_sbx
from pymoo.operators.mutation.pm import PM, mut_pm

from puma_bench.core.paths import group_options, load_group, to_plain

# the operators' config schema (types, keys, ranges): settings.OPERATORS; its mode names used here
from puma_bench.core.settings import CROSSOVER_TYPES, MUTATION_TYPES, OPERATORS, REPAIR_RULES, check  # noqa: F401

# ---------------------------------------------------------------------------------------------
# Pure-numpy cores
# ---------------------------------------------------------------------------------------------


def _check_rng(rng) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"rng must be a numpy.random.Generator (e.g. numpy.random.default_rng(seed)), got {type(rng).__name__}"
        )
    return rng


def _bounds(xl, xu, n: int) -> tuple[np.ndarray, np.ndarray]:
    xl = np.broadcast_to(np.asarray(xl, dtype=float), (n,))
    xu = np.broadcast_to(np.asarray(xu, dtype=float), (n,))
    if not (np.all(np.isfinite(xl)) and np.all(np.isfinite(xu))):
        raise ValueError("bounds xl, xu must be finite")
    if np.any(xl > xu):
        raise ValueError("bounds must satisfy xl <= xu for every variable")
    return xl, xu


def intermediate_recombination(P1, P2, d: float, rng: np.random.Generator, line: bool = False):
    """GEATbx intermediate (``line=False``) or line (``line=True``) recombination, no repair.

    For each mating (row) of the parents P1, P2 (both (M, n)) two offspring are produced,

        C_k,i = P1_i + alpha_k,i (P2_i - P1_i),   alpha_k,i ~ U[-d, 1 + d],   k = 1, 2,

    with alpha drawn anew for every variable i (intermediate recombination) or once per offspring
    and shared by all its variables (line recombination: the offspring lies on the line through
    both parents). The two offspring have independent alphas (C1's drawn first). ``d`` >= 0
    extends the hypercube (line) spanned by the parents; GEATbx's default d = 0.25 keeps the
    variance of the variables statistically unchanged. Each offspring therefore lies in
    [min(P1, P2) - d |P2 - P1|, max(P1, P2) + d |P2 - P1|] per variable, which may be outside the
    search box: see :func:`repair`.

    Returns (C1, C2), float arrays of the parents' (broadcast) shape; 1-D parents (one mating)
    give 1-D offspring.
    """
    rng = _check_rng(rng)
    P1 = np.asarray(P1, dtype=float)
    P2 = np.asarray(P2, dtype=float)
    if P1.shape != P2.shape:
        raise ValueError(f"parents must have the same shape, got {P1.shape} and {P2.shape}")
    d = float(d)
    if not np.isfinite(d) or d < 0:
        raise ValueError(f"d must be a finite number >= 0, got {d!r}")
    one_d = P1.ndim == 1
    A, B = np.atleast_2d(P1), np.atleast_2d(P2)
    shape = (A.shape[0], 1) if line else A.shape
    diff = B - A
    a1 = rng.uniform(-d, 1.0 + d, size=shape)
    a2 = rng.uniform(-d, 1.0 + d, size=shape)
    C1 = A + a1 * diff
    C2 = A + a2 * diff
    if one_d:
        return C1[0], C2[0]
    return C1, C2


def realvalued_mutation(X, xl, xu, prob_var, mut_range: float, precision: float, rng: np.random.Generator):
    """GEATbx real-valued mutation (the Breeder GA mutation), no repair.

    Each variable of each row of X ((M, n)) is mutated independently with probability
    ``prob_var`` (``None`` = 1/n) as

        x_i' = x_i + s_i * r * (xu_i - xl_i) * 2^(-u * k),

    s_i = -1 or +1 with equal probability, u ~ U[0, 1), r = ``mut_range`` (mutation range relative
    to the domain width, GEATbx default 0.1) and k = ``precision`` (GEATbx default 16). The step
    size is thus log-uniform between r (xu - xl) 2^-k and r (xu - xl): small steps are as likely
    as large ones on a log scale. (Muehlenbein's original BGA uses the discrete
    sum_{j<k} a_j 2^-j with a_j = 1 w.p. 1/k; GEATbx's continuous 2^(-u k) is used here.)

    Returns a new float array; unmutated entries are bit-identical to X.
    """
    rng = _check_rng(rng)
    X = np.asarray(X, dtype=float)
    one_d = X.ndim == 1
    X2 = np.atleast_2d(X)
    n = X2.shape[1]
    xl, xu = _bounds(xl, xu, n)
    p = 1.0 / n if prob_var is None else float(prob_var)
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"prob_var must be in [0, 1] or None (= 1/n), got {prob_var!r}")
    if not (np.isfinite(mut_range) and mut_range > 0):
        raise ValueError(f"mut_range must be a finite number > 0, got {mut_range!r}")
    if not (np.isfinite(precision) and precision > 0):
        raise ValueError(f"precision must be a finite number > 0, got {precision!r}")
    mask = rng.random(X2.shape) < p
    rows, cols = np.nonzero(mask)
    m = rows.size
    sign = 2.0 * rng.integers(0, 2, size=m) - 1.0
    u = rng.random(m)
    step = sign * float(mut_range) * (xu - xl)[cols] * np.exp2(-u * float(precision))
    out = X2.copy()
    out[rows, cols] += step
    return out[0] if one_d else out


def repair(X, xl, xu, rule: str, rng: np.random.Generator | None = None):
    """Bring every entry of X back into [xl, xu] by ``rule`` (see the module docstring).

    ``clip``: onto the violated bound. ``reflect``: mirror at the violated bound, folded
    repeatedly for overshoots larger than the width, i.e. y = (x - xl) mod 2w,
    x' = xl + (y if y <= w else 2w - y), w = xu - xl. ``random``: x' ~ U[xl, xu] drawn from ``rng``
    (required for this rule). In-bounds entries are returned unchanged. Returns a new array.
    """
    if rule not in REPAIR_RULES:
        raise ValueError(f"repair must be one of {', '.join(REPAIR_RULES)}; got {rule!r}")
    X = np.array(X, dtype=float)  # copy
    n = X.shape[-1] if X.ndim else 1
    xl, xu = _bounds(xl, xu, n)
    L = np.broadcast_to(xl, X.shape)
    U = np.broadcast_to(xu, X.shape)
    out = (X < L) | (X > U)
    if not out.any():
        return X
    if rule == "clip":
        X[out] = np.clip(X[out], L[out], U[out])
    elif rule == "reflect":
        lo, hi = L[out], U[out]
        w = hi - lo
        with np.errstate(invalid="ignore", divide="ignore"):
            y = np.mod(X[out] - lo, 2.0 * w)
            y = np.where(y > w, 2.0 * w - y, y)
        X[out] = np.clip(np.where(w > 0, lo + y, lo), lo, hi)  # clip: floating-point safety only
    else:  # random
        if rng is None:
            raise ValueError("repair rule 'random' needs a numpy.random.Generator (rng)")
        rng = _check_rng(rng)
        lo, hi = L[out], U[out]
        X[out] = np.minimum(lo + rng.random(lo.size) * (hi - lo), hi)
    return X


# ---------------------------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------------------------


def _plain(cfg: Any) -> dict:
    """A plain dict from a config name, mapping or OmegaConf DictConfig."""
    if isinstance(cfg, str):
        return load_operators_config(cfg)
    if not isinstance(cfg, Mapping):
        raise TypeError(f"operators config must be a mapping or a config name, got {type(cfg).__name__}")
    return {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in to_plain(cfg).items()}


def load_operators_config(name: str) -> dict:
    """Read ``conf/operators/<name>.yaml``; unknown names raise ValueError listing the options."""
    return load_group("operators", name)


def operator_options() -> list[str]:
    """Names of the operator configs in ``conf/operators/``."""
    return group_options("operators")


def resolve_config(cfg: Any, n_var: int) -> dict:
    """Validate an operators config and return it as a plain dict with ``prob_var: null`` resolved.

    ``cfg``: a config name (``"realvalued"``), a mapping or a DictConfig with keys ``name``,
    ``crossover`` ({type: intermediate|line, prob, d} or {type: sbx, prob, prob_var, eta,
    prob_bin}), ``mutation`` ({type: realvalued, prob_var, range, precision} or {type: polynomial,
    prob_var, eta}) and ``repair`` (clip|reflect|random). Every key is required (the YAML files
    are the single source of the values); bad values raise ValueError naming the key and what
    is allowed. Mutation ``prob_var: null`` becomes 1/n_var.
    """
    if isinstance(n_var, bool) or int(n_var) != n_var or n_var < 1:
        raise ValueError(f"n_var must be an integer >= 1, got {n_var!r}")
    out = check(_plain(cfg), OPERATORS, "operators")
    if out["mutation"]["prob_var"] is None:
        out["mutation"]["prob_var"] = 1.0 / int(n_var)
    rule, ct, mt = out["repair"], out["crossover"]["type"], out["mutation"]["type"]
    if ct == "sbx" and mt == "polynomial" and rule != "clip":
        raise ValueError(
            f"operators.repair={rule!r} has no effect with sbx + polynomial (both keep offspring in "
            "bounds, as clip would); allowed: clip"
        )
    return out


# ---------------------------------------------------------------------------------------------
# pymoo operators
# ---------------------------------------------------------------------------------------------


def _problem_bounds(problem) -> tuple[np.ndarray, np.ndarray]:
    if getattr(problem, "xl", None) is None or getattr(problem, "xu", None) is None:
        raise ValueError("the real-valued operators need a problem with finite bounds xl, xu")
    return _bounds(problem.xl, problem.xu, problem.n_var)


def _need_rng(random_state) -> np.random.Generator:
    if random_state is None:
        raise ValueError("random_state (a numpy.random.Generator) is required; pymoo's do() passes one")
    return _check_rng(random_state)


class IntermediateRecombination(Crossover):
    """pymoo ``Crossover`` (2 parents -> 2 offspring) around :func:`intermediate_recombination`.

    ``prob``: probability of recombining a mating (pymoo's ``Crossover.do`` draws it; otherwise
    the parents are copied). ``d``: alpha ~ U[-d, 1 + d]. ``line``: one alpha per offspring
    (GEATbx line recombination). ``repair``: rule of :func:`repair`, applied to the offspring.
    """

    def __init__(self, *, prob: float, d: float, repair: str, line: bool = False, **kwargs):
        super().__init__(2, 2, prob=prob, **kwargs)
        if repair not in REPAIR_RULES:
            raise ValueError(f"repair must be one of {', '.join(REPAIR_RULES)}; got {repair!r}")
        if not (np.isfinite(d) and d >= 0):
            raise ValueError(f"d must be a finite number >= 0, got {d!r}")
        self.d = float(d)
        self.line = bool(line)
        self.repair_rule = repair  # NB: pymoo's Operator.repair is a Repair object; not used here

    def _do(self, problem, X, *args, random_state=None, **kwargs):
        rng = _need_rng(random_state)
        xl, xu = _problem_bounds(problem)
        C1, C2 = intermediate_recombination(X[0], X[1], self.d, rng, line=self.line)
        return np.stack([repair(C1, xl, xu, self.repair_rule, rng), repair(C2, xl, xu, self.repair_rule, rng)])


class LineRecombination(IntermediateRecombination):
    """GEATbx line recombination: :class:`IntermediateRecombination` with ``line=True``."""

    def __init__(self, *, prob: float, d: float, repair: str, **kwargs):
        super().__init__(prob=prob, d=d, repair=repair, line=True, **kwargs)


class RealValuedMutation(Mutation):
    """pymoo ``Mutation`` around :func:`realvalued_mutation`, then :func:`repair`.

    The individual-level probability pymoo's ``Mutation.do`` applies is fixed at ``prob = 1``, so
    every variable is mutated with probability exactly ``prob_var`` (``None`` = 1/n_var). Vectorised
    over the population.
    """

    def __init__(self, *, prob_var: float | None, mut_range: float, precision: float, repair: str, **kwargs):
        if "prob" in kwargs:
            raise TypeError("RealValuedMutation fixes the per-individual prob at 1; set prob_var instead")
        super().__init__(prob=1.0, prob_var=prob_var, **kwargs)
        if repair not in REPAIR_RULES:
            raise ValueError(f"repair must be one of {', '.join(REPAIR_RULES)}; got {repair!r}")
        if not (np.isfinite(mut_range) and mut_range > 0):
            raise ValueError(f"mut_range must be a finite number > 0, got {mut_range!r}")
        if not (np.isfinite(precision) and precision > 0):
            raise ValueError(f"precision must be a finite number > 0, got {precision!r}")
        self.mut_range = float(mut_range)
        self.precision = float(precision)
        self.repair_rule = repair

    def get_prob_var(self, problem, **kwargs):
        # pymoo's fallback is min(0.5, 1/n_var); ours is exactly 1/n_var.
        return 1.0 / problem.n_var if self.prob_var is None else float(get(self.prob_var))

    def _do(self, problem, X, *args, random_state=None, **kwargs):
        rng = _need_rng(random_state)
        xl, xu = _problem_bounds(problem)
        Xm = realvalued_mutation(X, xl, xu, self.get_prob_var(problem), self.mut_range, self.precision, rng)
        return repair(Xm, xl, xu, self.repair_rule, rng)


def make_pymoo_operators(cfg: Any, n_var: int):
    """Build ``(crossover, mutation)`` pymoo operators from an operators config (see :func:`resolve_config`).

    ``intermediate``/``line`` -> :class:`IntermediateRecombination`/:class:`LineRecombination`;
    ``sbx`` -> ``pymoo.operators.crossover.sbx.SBX(prob, prob_var, eta, prob_bin, prob_exch=1)``;
    ``realvalued`` -> :class:`RealValuedMutation`; ``polynomial`` ->
    ``pymoo.operators.mutation.pm.PM(prob=1, prob_var, eta, at_least_once=False)``
    (individual-level prob 1, so the per-variable rate is ``prob_var``, 1/n by default, as in
    Deb et al. 2002).
    """
    c = resolve_config(cfg, n_var)
    cx, mu, rule = c["crossover"], c["mutation"], c["repair"]
    if cx["type"] == "sbx":
        crossover = SBX(prob=cx["prob"], prob_var=cx["prob_var"], eta=cx["eta"], prob_bin=cx["prob_bin"],
                        prob_exch=1.0)
    else:
        cls = LineRecombination if cx["type"] == "line" else IntermediateRecombination
        crossover = cls(prob=cx["prob"], d=cx["d"], repair=rule)
    if mu["type"] == "polynomial":
        mutation = PM(prob=1.0, prob_var=mu["prob_var"], eta=mu["eta"], at_least_once=False)
    else:
        mutation = RealValuedMutation(prob_var=mu["prob_var"], mut_range=mu["range"],
                                      precision=mu["precision"], repair=rule)
    return crossover, mutation


# ---------------------------------------------------------------------------------------------
# numpy operators (DEAP back end)
# ---------------------------------------------------------------------------------------------


class NumpyCrossover:
    """``crossover(P1, P2, rng) -> (C1, C2)`` over (M, n) (or (n,)) parent arrays, one mating per row.

    With ``apply_prob`` each mating recombines with probability ``prob`` (one draw per row, made
    first) and otherwise returns copies of its parents; offspring are repaired into [xl, xu].
    Attributes ``type``, ``prob``, ``params``, ``repair_rule`` describe it.
    """

    def __init__(self, type_: str, prob: float, params: Mapping, xl, xu, repair_rule: str, apply_prob: bool):
        self.type, self.prob, self.params = type_, prob, dict(params)
        self.xl, self.xu = xl, xu
        self.repair_rule, self.apply_prob = repair_rule, apply_prob

    def __call__(self, P1, P2, rng: np.random.Generator):
        rng = _check_rng(rng)
        P1 = np.asarray(P1, dtype=float)
        P2 = np.asarray(P2, dtype=float)
        one_d = P1.ndim == 1
        A, B = np.atleast_2d(P1), np.atleast_2d(P2)
        if A.shape != B.shape or A.shape[1] != len(self.xl):
            raise ValueError(f"parents must both be (M, {len(self.xl)}), got {P1.shape} and {P2.shape}")
        cross = rng.random(A.shape[0]) < self.prob if self.apply_prob else np.ones(A.shape[0], bool)
        if self.type == "sbx":
            M = A.shape[0]
            col = lambda v: np.full((M, 1), float(v))  # noqa: E731
            Q = cross_sbx(np.stack([A, B]), self.xl, self.xu, col(self.params["eta"]),
                          col(self.params["prob_var"]), col(self.params["prob_bin"]), random_state=rng)
            C1, C2 = Q[0], Q[1]
        else:
            C1, C2 = intermediate_recombination(A, B, self.params["d"], rng, line=self.type == "line")
            C1 = repair(C1, self.xl, self.xu, self.repair_rule, rng)
            C2 = repair(C2, self.xl, self.xu, self.repair_rule, rng)
        C1 = np.where(cross[:, None], C1, A)
        C2 = np.where(cross[:, None], C2, B)
        return (C1[0], C2[0]) if one_d else (C1, C2)


class NumpyMutation:
    """``mutation(X, rng) -> X'`` over an (M, n) (or (n,)) array; each variable w.p. ``prob_var``."""

    def __init__(self, type_: str, prob_var: float, params: Mapping, xl, xu, repair_rule: str):
        self.type, self.prob_var, self.params = type_, prob_var, dict(params)
        self.xl, self.xu, self.repair_rule = xl, xu, repair_rule

    def __call__(self, X, rng: np.random.Generator):
        rng = _check_rng(rng)
        X = np.asarray(X, dtype=float)
        one_d = X.ndim == 1
        X2 = np.atleast_2d(X)
        if X2.shape[1] != len(self.xl):
            raise ValueError(f"X must be (M, {len(self.xl)}), got {X.shape}")
        if self.type == "polynomial":
            M = X2.shape[0]
            out = mut_pm(X2, self.xl, self.xu, np.full(M, float(self.params["eta"])),
                         np.full(M, self.prob_var), at_least_once=False, random_state=rng)
        else:
            out = realvalued_mutation(X2, self.xl, self.xu, self.prob_var, self.params["range"],
                                      self.params["precision"], rng)
            out = repair(out, self.xl, self.xu, self.repair_rule, rng)
        return out[0] if one_d else out


def make_numpy_operators(cfg: Any, xl, xu, *, apply_crossover_prob: bool = True):
    """Build plain numpy callables ``(crossover(P1, P2, rng) -> (C1, C2), mutation(X, rng) -> X')``.

    Same semantics as :func:`make_pymoo_operators` (n_var = len(xl)): per-mating crossover
    probability (unless ``apply_crossover_prob=False``), per-variable mutation rate ``prob_var``,
    repair into [xl, xu]. The baseline types use pymoo's functional ``cross_sbx``/``mut_pm``
    cores (the DEAP back end may prefer DEAP's own bounded SBX/PM).
    """
    xl = np.asarray(xl, dtype=float).ravel()
    xl, xu = _bounds(xl, xu, xl.size)
    xl, xu = np.array(xl), np.array(xu)  # writable, owned copies
    c = resolve_config(cfg, xl.size)
    cx, mu, rule = c["crossover"], c["mutation"], c["repair"]
    crossover = NumpyCrossover(cx["type"], cx["prob"], {k: v for k, v in cx.items() if k not in ("type", "prob")},
                               xl, xu, rule, apply_crossover_prob)
    mutation = NumpyMutation(mu["type"], mu["prob_var"], {k: v for k, v in mu.items() if k not in ("type", "prob_var")},
                             xl, xu, rule)
    return crossover, mutation
