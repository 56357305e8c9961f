# The study's sweeper (puma_bench.study.StudySweeper): Hydra's basic sweeper over the UNION of the
# Cartesian products listed under `arms` (one arm = {key: sweep string}); `params` apply to every
# arm (e.g. the seeds); a key given on the command line replaces that key in every arm.
_target_: hydra_plugins.puma_bench_study.StudySweeper
max_batch_size: null
params: null
arms: {}
