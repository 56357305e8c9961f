"""``python -m puma_bench.bench``: the command (:mod:`puma_bench.checks.bench`)."""
