# Optuna (Akiba et al. 2019), optional extra: pip install -e '.[optuna]'. Ask-tell: pop_size trials
# asked, evaluated in one batched call, told, per generation. algorithm=nsga2 (NSGAIISampler),
# nsga3 (NSGAIIISampler) or tpe (multi-objective TPESampler); operators=sbx_pm (SBX + polynomial)
# or realvalued (BLX-alpha + GEATbx mutation). Details: puma_bench/optimise/backends/optuna_backend.py.
name: optuna
