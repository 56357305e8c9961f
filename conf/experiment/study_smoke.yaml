# @package _global_
# The study's machinery at toy size, for the tests: 2 x 2 cells x 3 families x 3 seeds, NSGA-III at
# one cell, random search in every cell, the fixed baselines; no validity check (it costs a minute).
# 36 grid + 6 NSGA-III + 12 random-search runs = 54; evaluations pop x (n_gen + 1) <= 8 x 3 = 24 per run.
defaults:
  - study
  - _self_
experiment_name: study_smoke
archive_mc_samples: 1024
study:
  tests: 4
  report: null       # the sweep folder's report.md
  validity: false
  simulate: false
hydra:
  sweep:
    dir: ${output_root}/study_smoke/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      seed: range(0,3)
    arms:
      grid:
        operators: realvalued,realvalued_line,sbx_pm
        pop_size: 6,8
        n_gen: 1,2
      manyobj:
        algorithm: nsga3
        operators: realvalued,sbx_pm
        pop_size: 6
        n_gen: 2
      random:
        backend: random
        algorithm: random
        pop_size: 6,8
        n_gen: 1,2
        seed: range(0,3)
      suite: null
