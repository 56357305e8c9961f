# Thresholds and budgets of the validity check, `python -m puma_bench.validity robot=... scenario=...`
# (puma_bench/checks/validity.py): does a robot x scenario measure search, or its search box?
# Not a Hydra group: read by puma_bench.checks.validity only. Budget keys may be overridden on the command
# line (smaller budgets for tests); thresholds may not (they are the issue's bars, see issue 12).
budget:
  # NSGA-II (pymoo, Deb et al. 2002 defaults: SBX eta 15 p 0.9, PM eta 20) on the in-box problem:
  # 100 x (40 + 1) = 4,100 evaluations. Enough to push a bound-seeking gain to within a few % of its
  # bound (what the box-binding test needs), short enough to keep the check at ~10k simulations
  # (~1.5 s at 7,000 simulations/s, plus the kernel's start-up).
  pop_size: 100
  n_gen: 40
  # Uniform random sampling in the box gets the same number of evaluations as NSGA-II (so it is
  # also the "random search at equal evaluations" baseline).
  # 1-D sweeps: grid points per gain over [lower, upper] (bounds included) around the best
  # compromise. 21 points = a step of 5 % of the box width, the same as boundary_rtol: a minimum
  # at the end point of the grid is a minimum within boundary_rtol of the bound.
  n_sweep: 21
  # 1-D family of uniform gain vectors x = lower + s (upper - lower), s = 1/n .. 1 (trivial baseline);
  # they are also in NSGA-II's initial population (all of them and random vectors for the rest, or
  # pop_size of them evenly spread if pop_size < n_uniform), so NSGA-II's HV below is at least the
  # best uniform vector's by construction.
  n_uniform: 50
  # Front points re-evaluated with eps halved and with the substeps doubled (a seeded subsample
  # beyond this; the doubled substeps cost two simulations each).
  front_max: 400
  # Front points simulated once more for the settling check (recorded, on the reference path, every
  # plant variant): a seeded subsample beyond this, plus each objective's minimiser.
  settle_max: 100
thresholds:
  # A gain is "on the boundary" when it is within boundary_rtol x (upper - lower) of a bound.
  # 5 %: the grid step of the sweeps; a short NSGA-II run gets bound-seeking gains that close, and
  # issue 12 asks for an optimum "not within 10 % of its upper corner".
  boundary_rtol: 0.05
  # Objective activity (issue 12, "Done when"): among the non-diverged of the first span_samples
  # random in-box gain vectors each IAE must span more than dead_span rad (IAE = sum of |error| over
  # the samples, so 0.1 rad over 100 samples is a 1 mrad mean error); below it an objective is dead.
  span_samples: 200
  dead_span: 0.1              # rad
  # Numerical objective (issue 12, item 3): halving the Coulomb smoothing eps or doubling the RK4
  # substeps changes an IAE on the front by more than this, as sum|F' - F| / sum F over the front
  # points of that objective (the mean absolute change relative to the front's mean).
  sensitivity_rtol: 0.05
  # Outside probes: uniform gain vectors kp = c kp_max with kd = 2 sqrt(kp) (critical damping of
  # the nominal double integrator) and kp = a kp_max, kd = b kd_max for a, b in {1} + these scales,
  # (a, b) != (1, 1); plus the robot's reference_gains.paper_table1 when it has them. 1.5 and 2 probe
  # just beyond the box, 5 and 10 far beyond (issue 12 found kp = 3000 = 30 x the old bound best).
  probe_scales: [1.5, 2.0, 5.0, 10.0]
  # Hypervolume of the baselines on objectives / hv_reference (reference point 1): exact (moocore
  # hypervolume) up to hv_exact_max non-dominated points (measured in 6-D: 300 points 0.16 s,
  # 728 points 2 s), else moocore hv_approx, method Rphi-FWE+ (deterministic: no seed involved)
  # with hv_approx_samples directions (measured: within 6e-4 of exact at 728 points, 0.15 s).
  hv_exact_max: 300
  hv_approx_samples: 16384
  # Settling after the motion (what an engineer checks first on a tuned servo): every front point is
  # simulated with the reference held at q_f for settle_hold s after the motion (the scenario's own
  # window where longer): 2 s, twice realistic's hold, since the arm's coupled loops (the payload
  # also couples the joints, which the per-joint margins leave out) settle more slowly than one joint
  # alone (measured: on the Panda some front points still move by 2 mrad 0.5 s into a 1 s hold, none
  # by more than 1.4 mrad in the last 0.5 s of a 2 s hold). It has settled when, over the last settle_tail s, the error moves by at most
  # settle_tol or by at most settle_ratio of its move over the whole hold (it decays: a mode at the
  # stable space's settling radius 0.9616 keeps 0.14 of itself after 0.5 s; a limit cycle moves as
  # much in the tail as before, ratio ~1). settle_tol: 1 mrad (0.057 deg), ten encoder counts of the
  # PUMA 560's joint 1 (1000 counts per motor revolution [CA94] x gear ratio 62.6: 1.0e-4 rad). A
  # constant offset (a PD loop against an unknown payload's gravity has one) does not move.
  settle_hold: 2.0            # s
  settle_tail: 0.5            # s
  settle_tol: 1.0e-3          # rad
  settle_ratio: 0.5
  # How the IAE optimum moves with the margin: the best IAE per joint on the stiffest face of the
  # stable space built with these maximum-sensitivity bounds instead of the scenario's (Astrom and
  # Hagglund's range 1.2-2, and beyond it).
  margin_ms: [1.4, 1.7, 2.0, 2.5]
