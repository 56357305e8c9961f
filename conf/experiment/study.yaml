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
# Seeds: 73 in every arm, what the power calculation asks for (puma_bench.report.power.seeds_for_power,
# 4,000 simulated replicates per n): two-sided Wilcoxon rank-sum, Holm over the headline's declared family,
# one family over every cell, pair and indicator it states: 2 pairs (realvalued and realvalued_line vs
# sbx_pm) x 4 indicators (HV, IGD+, best IAE sum, best Chebyshev) x 22 cells (the 16 of the grid,
# NSGA-III, AGE-MOEA, the 4 other suite robots) = m = 176; Holm's first step alpha/m = 0.05/176 =
# 0.000284; power 0.8 at A12 = 0.71 needs n = 73 (simulated power 0.807; at n = 30 it is 0.18).
# The report's design section recomputes both from the family it tested.
#
# Budget, measured on this 2-core machine (AMD EPYC, AVX2): `python -m puma_bench experiment=study` from an
# empty folder ran the 5,986 runs and 5,732,544 evaluations below in 68 min 51 s wall on a quiet machine (runs
# 57.5 min, in lockstep groups prepared by puma_bench.app.lean_job; validity of the 5 problems and the report
# 11.4 min, of it 417 s the report's indicators and statistics and 157 s reading the runs); the kernel alone
# beside it needs 47 min 00 s for them (its last line: 68 % of the wall; the issue's bar is 75 %; docs/speed.md).
# The study before it: 92 min 59 s, 46 %. Evaluations per run:
# pop_size x (n_gen + 1).
#   grid     3 families x 73 seeds x sum(pop) x sum(n_gen + 1) = 219 x 120 x 124 = 3,258,720
#   random   73 seeds x 14,880                                                  = 1,086,240
#   manyobj  2 algorithms x 3 families x 73 x 1,056                             =   462,528
#   suite    4 robots x 3 families x 73 x 1,056 (the PUMA 560's cell is the grid's) = 925,056
#   5,732,544 evaluations, 82 configurations x 73 = 5,986 runs.
# The issue's example grid (pop 20-200 x n_gen 25-200, 140,230 evaluations per seed and family) at
# 73 seeds would take about 10 hours here: this grid keeps 16 cells, their 8 x 8 spread of budgets
# (72 to 4,160 evaluations) and the equal-budget diagonals, at the small budgets the paper's own run
# (pop 2, 3 generations) sits below.
defaults:
  - override /algorithm: nsga2
  - override /scenario: realistic
  - override /robot: puma560
  - override /tracking: none
experiment_name: study
print_every: 0
max_jobs: 6000       # the study's 5,986 jobs are meant (conf/config.yaml's guard of 1,000 is for a mistyped sweep)
study:
  a12: 0.71          # the large effect the design must detect
  power: 0.8
  alpha: 0.05
  tests: 176         # the headline's Holm family: 2 pairs x 4 indicators x 22 cells (above)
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
      seed: range(0,73)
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
        seed: range(0,73)
      suite:
        operators: realvalued,realvalued_line,sbx_pm
        robot: ur5,ur10,panda,z1   # the PUMA 560's arm is the grid's 32 x 32 cell (the same jobs)
        pop_size: 32
        n_gen: 32
        seed: range(0,73)
