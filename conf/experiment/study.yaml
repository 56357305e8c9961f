# @package _global_
# The study (issue 14): `python -m puma_bench experiment=study` runs every arm below into
# experiments/study/ (re-running the same command resumes: finished jobs are skipped) and writes
# reports/study.md + reports/study.csv (one long table, baselines included).
#
# Arms (the union of Cartesian products, puma_bench.study.StudySweeper), PUMA 560, realistic:
#   grid     NSGA-II x {realvalued, realvalued_line, sbx_pm} x pop {20,50,100,200} x n_gen {25,50,100,200}
#   manyobj  NSGA-III and AGE-MOEA x the 3 families at the default cell 100 x 100
#   random   random search (backend=random algorithm=random) in every grid cell, equal evaluations
#   suite    NSGA-II x the 3 families x every arm of conf/robot at 40 x 50
#   fixed-point baselines (best uniform gain vector, the paper's Table 1): evaluated once per problem by
#            the report (puma_bench.study.fixed_baselines), rows of the same long table.
#
# Seeds (power calculation, puma_bench.report.power.seeds_for_power, 4,000 simulated replicates per n):
#   two-sided Wilcoxon rank-sum, Holm over the m = 16 tests of one question (one indicator, one pair
#   of families, every pop x gen cell); Holm's first step is alpha/m = 0.05/16 = 0.003125; large
#   effect A12 = 0.71 (normal shift delta = sqrt2 * Phi^-1(0.71) = 0.783 sd); power 0.8
#   -> n = 53 per group (simulated power 0.812; normal approximation / ARE 3/pi: 49.3). m = 6: 44,
#   m = 3: 38; at n = 30 and m = 16 the power is only 0.43. Arcuri & Briand's minimum: 30.
#   -> 53 seeds for every MOEA arm; random search and the suite 30 (random search's deficit is far
#   beyond A12 = 0.71: tests/test_backends.py; the suite's test is per arm with Holm over 5 arms x 2
#   pairs = 10, n = 30 gives power 0.72 there -- stated in the report, not hidden).
#
# Budget (evaluations = pop_size x (n_gen + 1); ~15,000 simulations/s on the 2 cores, 2 joblib workers
# of 1 thread each; realistic simulations cost about the same as the former scenario):
#   grid per seed and family: sum(pop) x sum(n_gen + 1) = 370 x 379 = 140,230 evaluations
#   grid     3 families x 53 seeds x 140,230            = 22,296,570
#   manyobj  2 algorithms x 3 families x 53 x 10,100    =  3,211,800
#   random   30 seeds x 140,230                         =  4,206,900
#   suite    5 arms x 3 families x 30 x 2,040           =    918,000
#   total 30,633,270 simulations / 15,000 per s = 2,042 s = 34.0 min of simulation, leaving 11 min of
#   the 45 for optimiser overhead, per-run start-up and the report. 2,544 + 318 + 480 + 450 = 3,792 runs.
#   The minimum the issue asks (16 cells x 3 families x 30 seeds = 12.6 M evaluations, 14.0 min) fits
#   easily; the full power (53 seeds) fits only if the overhead stays below ~30 %: measure it on the
#   first cells (`wall_time` vs `eval_time` in each summary.json). If it does not fit, keep the 16
#   cells and the 53 seeds on the diagonal-adjacent pair real-valued vs SBX/PM and cut realvalued_line
#   to 30 seeds (-3.2 M), and say so in the report.
defaults:
  - override /algorithm: nsga2
  - override /scenario: realistic
  - override /robot: puma560
  - override /tracking: none
  - override /hydra/launcher: joblib
  - override /hydra/sweeper: study
experiment_name: study
print_every: 0
study:
  a12: 0.71          # the large effect the design must detect
  power: 0.8
  alpha: 0.05
  tests: 16          # Holm family: one indicator x one pair of families x the 16 cells
  margin: 0.06       # TOST equivalence margin on A12 (|A12 - 0.5| < 0.06 = negligible)
  report: reports/study.md
  validity: true     # run puma_bench.validity's check for the report's first section
  simulate: true
hydra:
  launcher:
    n_jobs: 2
  sweep:
    dir: ${output_root}/study        # fixed: the same command resumes into it
    subdir: ${hydra.job.override_dirname}   # named by the overrides, not by a job number, so edits keep finished runs
  callbacks:
    sweep_outputs:
      _target_: puma_bench.study.StudyOutputs
  sweeper:
    params:
      seed: range(0,53)
    arms:
      grid:
        operators: realvalued,realvalued_line,sbx_pm
        pop_size: 20,50,100,200
        n_gen: 25,50,100,200
      manyobj:
        algorithm: nsga3,agemoea
        operators: realvalued,realvalued_line,sbx_pm
        pop_size: 100
        n_gen: 100
      random:
        backend: random
        algorithm: random
        pop_size: 20,50,100,200
        n_gen: 25,50,100,200
        seed: range(0,30)
      suite:
        operators: realvalued,realvalued_line,sbx_pm
        robot: puma560,ur5,ur10,panda,z1
        pop_size: 40
        n_gen: 50
        seed: range(0,30)
