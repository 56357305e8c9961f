# The app's launcher, the default of every sweep (conf/config.yaml): puma_bench.app.launcher.PoolLauncher.
# n_jobs jobs at once (at most one per job of the batch) in worker processes forked from the app's
# process, so they start without a new interpreter; a serial kernel not yet compiled is compiled
# once, before the fork. Each job gets cores // (jobs at once) evaluator threads (num_threads: auto). A batch of one job, or n_jobs: 1, runs in the app's process, as
# Hydra's basic launcher does (hydra/launcher=basic is that launcher; hydra/launcher=joblib and
# submitit_* work as before). Same jobs, folders and bits under every launcher.
_target_: hydra_plugins.puma_bench_study.PoolLauncher
n_jobs: auto   # auto: one per core this process may use (its CPU affinity); or an integer >= 1
lockstep: auto # jobs a worker runs together in lockstep, one kernel call per round of their candidates
               # (puma_bench.app.gathering; the same bits as one by one): auto = groups of up to 16, at least one
               # per worker; 1 = one job after another, as before
