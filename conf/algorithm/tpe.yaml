# Multi-objective TPE (Ozaki et al. 2020/2022; Optuna's TPESampler), backend=optuna only: a model-based
# sampler, the contrast to the generational MOEAs. A "generation" is a batch of pop_size trials sampled
# from one model and evaluated together; the operators group is not used.
name: tpe
n_startup_trials: 10    # random trials before the model is used (Optuna's default)
multivariate: false     # Optuna's default: one Parzen estimator per variable
constant_liar: false    # true: trials asked but not yet told count as worst, to spread a batch
