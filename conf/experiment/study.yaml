# @package _global_
# The study (issue 14): `python -m puma_bench experiment=study` runs every arm below into
# experiments/study/ (re-running the same command resumes: finished jobs are skipped) and writes
# reports/study.md + reports/study.csv (one long table, baselines included).
#
# Arms (the union of Cartesian products, puma_bench.app.study.StudySweeper), PUMA 560, realistic:
#   grid     NSGA-II x {realvalued, realvalued_line, sbx_pm} x pop {8,16,32,64} x n_gen {8,16,32,64}
#   manyobj  NSGA-III and AGE-MOEA x the 3 families at the study's default cell 32 x 32 (the grid's centre)
#   random   random search (backend=random algorithm=random) in every grid cell, equal evaluations
#   suite    NSGA-II x the 3 families x every other arm of conf/robot at 32 x 32 (the PUMA 560's is the grid's cell)
#   fixed-point baselines (best uniform gain vector, the paper's Table 1): evaluated once per problem by
#            the report (puma_bench.app.study.fixed_baselines), rows of the same long table.
#
# Seeds: 30 in every arm (Arcuri & Briand's minimum). The power calculation
# (puma_bench.report.power.seeds_for_power, 4,000 simulated replicates per n): two-sided Wilcoxon
# rank-sum, Holm over the m = 16 tests of one question (one indicator, one pair of families, every
# pop x gen cell), first step alpha/m = 0.003125, power 0.8: A12 = 0.71 needs n = 53 (power at n = 30:
# 0.43); n = 30 reaches power 0.8 from A12 = 0.78 (or 0.22) on. The report's design section states both.
# Why not 53: the budget below. A significant result at n = 30 is as valid; a non-significant one
# says less, and the report never reads it as "level" (TOST decides equivalence).
#
# Budget, measured on this 2-core machine on 2026-12-16 (a slower day than the README's speed table:
# the kernel ran 2,533 simulations/s on one thread at N = 100, 3,376 on two): a 40-run probe of the
# grid (tracking off, joblib, 2 workers) ran 1,770 simulations/s over the whole sweep, with about
# 0.8 s per job outside the run (Hydra's job set-up, the results files with their fsync) and ~15-20 ms
# of optimiser and indicator work per generation. Evaluations per run: pop_size x (n_gen + 1).
#   grid     3 families x 30 seeds x sum(pop) x sum(n_gen + 1) = 90 x 120 x 124 = 1,339,200
#   random   30 seeds x 14,880                                                 =   446,400
#   manyobj  2 algorithms x 3 families x 30 x 1,056                            =   190,080
#   suite    5 arms x 3 families x 30 x 1,056                                  =   475,200
#   2,355,840 simulations, 1,440 + 480 + 180 + 360 = 2,460 runs: ~23 min of simulation and optimiser
#   work and ~17 min of per-job cost on two workers, plus the validity check and the report.
# The issue's example grid (pop 20-200 x n_gen 25-200, 140,230 evaluations per seed and family) and
# 53 seeds would take about 7 hours here: this grid keeps 16 cells, their 8 x 8 spread of budgets
# (72 to 4,160 evaluations) and the equal-budget diagonals, at the small budgets the paper's own run
# (pop 2, 3 generations) sits below.
defaults:
  - override /algorithm: nsga2
  - override /scenario: realistic
  - override /robot: puma560
  - override /tracking: none
experiment_name: study
print_every: 0
study:
  a12: 0.71          # the large effect the design must detect
  power: 0.8
  alpha: 0.05
  tests: 16          # Holm family: one indicator x one pair of families x the 16 cells
  margin: 0.06       # TOST equivalence margin on A12 (|A12 - 0.5| < 0.06 = negligible)
  report: reports/study.md
  validity: true     # run puma_bench.checks.validity's check for the report's first section
  simulate: true
hydra:
  launcher:
    n_jobs: 2        # the app's launcher (conf/hydra/launcher/puma_bench.yaml): 2 workers, jobs in lockstep groups
  sweep:
    dir: ${output_root}/study        # fixed: the same command resumes into it
    subdir: ${hydra.job.override_dirname}   # named by the overrides, not by a job number, so edits keep finished runs
  job:
    config:
      override_dirname:
        # the same run whatever the report options or folders: they do not name its folder (a path
        # value would nest folders)
        exclude_keys: [experiment, study.report, study.validity, study.simulate, output_root, print_every]
  callbacks:
    sweep_outputs:
      _target_: puma_bench.app.study.StudyOutputs
  sweeper:
    params:
      seed: range(0,30)
    arms:
      grid:
        operators: realvalued,realvalued_line,sbx_pm
        pop_size: 8,16,32,64
        n_gen: 8,16,32,64
      manyobj:
        algorithm: nsga3,agemoea
        operators: realvalued,realvalued_line,sbx_pm
        pop_size: 32
        n_gen: 32
      random:
        backend: random
        algorithm: random
        pop_size: 8,16,32,64
        n_gen: 8,16,32,64
        seed: range(0,30)
      suite:
        operators: realvalued,realvalued_line,sbx_pm
        robot: ur5,ur10,panda,z1   # the PUMA 560's arm is the grid's 32 x 32 cell (the same jobs)
        pop_size: 32
        n_gen: 32
        seed: range(0,30)
