"""What a control engineer checks of a finished run, from outside, with the Python API.

    python docs/engineer_check.py experiments/realvalued/<date_time>

reads the run's archive (every non-dominated controller it found) and reports: how many diverge
with torque saturation off, the share nominally stable on every joint at every payload of the
range, and the best compromise held at q_f for 2 s after the motion (how far its error still
moves in the last 0.5 s, rad). The run's scenario and robot are read from its summary.
"""

import sys

import pandas as pd

from puma_bench.checks import engineering
from puma_bench.indicators.metrics import best_compromise
from puma_bench.model.scenario import load_scenario
from puma_bench.run.results import read_summary

run = sys.argv[1]
summary = read_summary(run)
sc = load_scenario(summary["scenario"], robot=summary["robot"])
arc = pd.read_parquet(f"{run}/archive.parquet")
n = sc.n_joints
G = arc[[f"kp{j}" for j in range(1, n + 1)] + [f"kd{j}" for j in range(1, n + 1)]].to_numpy()
F = arc[[f"iae{j}" for j in range(1, n + 1)]].to_numpy()
print("archive points", len(G))
print("diverge with saturation off:", int(engineering.unsaturated_divergence(sc, G).sum()))
rho = engineering.loop_radius(sc, G)
print("nominally stable on every joint at every payload:", f"{100 * (rho < 1).all(1).mean():.1f} %",
      f"(largest spectral radius {rho.max():.4f})")
b = best_compromise(F)
drift, swing, turns = engineering.settling(sc, G[b:b + 1], hold=2.0, tail=0.5)
print("best compromise IAE", F[b].round(4))
print("best compromise held 2 s at q_f: its error moves by at most", f"{drift.max():.2g} rad", "in the last 0.5 s")
