# Random search: uniform sampling in the box at the run's budget (puma_bench/optimise/backends/random_backend.py).
# Only backend=random runs it; the operators group is ignored by it.
name: random
