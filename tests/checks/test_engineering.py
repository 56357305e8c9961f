"""The engineer's checks: each measures what it says on loops whose answer is known."""

import subprocess
import sys
from pathlib import Path

import numpy as np

from puma_bench.checks import engineering
from puma_bench.model.scenario import load_scenario
from puma_bench.model.stability import spectral_radius
from puma_bench.problem.problem import decode

ROOT = Path(__file__).resolve().parents[2]


def test_loop_radius_is_the_worst_nominal_radius_over_the_payload_range():
    sc = load_scenario("realistic")
    G = decode(np.random.default_rng(0).uniform(size=(5, 12)), sc)
    rho = engineering.loop_radius(sc, G)
    lo, hi = engineering.alpha_range(sc)
    for a in (lo, hi, 0.5 * (lo + hi)):        # the worst over the range is at least each of these
        assert np.all(rho >= spectral_radius(a * G[:, :6], a * G[:, 6:], sc.dt, 1, "measured") - 1e-12)
    assert engineering.loop_radius(load_scenario("paper"), G) is None     # continuous control: no sampled loop


def test_a_limit_cycle_fails_settling_and_diverges_unsaturated_and_a_margin_loop_does_not():
    """The former problem's stiffest box corner chatters on the torque limits (nominal radius > 1);
    a point of the stable space settles and survives without saturation."""
    old = load_scenario("realistic_saturating")
    corner = old.gain_upper[None] * 0.9
    assert (engineering.loop_radius(old, corner) > 1).any()
    assert engineering.unsaturated_divergence(old, corner)[0]
    drift, swing, turns = engineering.settling(old, corner, hold=2.0, tail=0.5)
    assert drift.max() > 0.01 and (drift / swing).max() > 0.5 and turns.max() >= 10
    sc = load_scenario("realistic")
    G = decode(np.full((1, 12), 0.5), sc)
    assert not engineering.unsaturated_divergence(sc, G)[0]
    drift, swing, turns = engineering.settling(sc, G, hold=2.0, tail=0.5)
    assert drift.max() < 1e-4


def test_the_margin_sweep_moves_the_optimum_with_the_bound():
    rows = engineering.margin_sweep(load_scenario("realistic"), [1.7, 2.0, 2.5], n_grid=5)
    iae = np.array([[r[f"IAE_{j}"] for j in range(1, 7)] for r in rows])
    kp = np.array([[r[f"kp_{j}"] for j in range(1, 7)] for r in rows])
    assert np.all(np.diff(kp, axis=0) > 0)      # a looser bound admits stiffer loops ...
    assert np.all(np.diff(iae, axis=0) < 0)     # ... and IAE falls: the margin is active at the optimum


def test_a_default_style_run_checked_from_outside(tmp_path):
    """docs/engineer_check.py on a real (small) run: no divergence unsaturated, 100 % stable."""
    run = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "puma_bench", "experiment=smoke", "tracking=none", f"hydra.run.dir={run}"],
                   check=True, capture_output=True, cwd=tmp_path)
    out = subprocess.run([sys.executable, str(ROOT / "docs" / "engineer_check.py"), str(run)], check=True,
                         capture_output=True, text=True).stdout
    assert "diverge with saturation off: 0" in out
    assert "nominally stable on every joint at every payload: 100.0 %" in out
    moved = float(out.rsplit("at most", 1)[1].split()[0])
    assert moved < 1e-3
