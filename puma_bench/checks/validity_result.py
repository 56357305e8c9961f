"""The validity check's result and how it reads: :class:`ValidityResult` (its tidy tables and its reasons
for failing), rendered for the console (:func:`format_text`) and as a report's markdown section
(:func:`markdown`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd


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


def markdown(result: ValidityResult, level: int = 2) -> str:
    """A markdown section of a report: the check's verdict and its tables; ``level``: the title's heading level."""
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
