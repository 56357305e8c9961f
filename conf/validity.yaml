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
