"""``python -m puma_bench.validity``: the command (:mod:`puma_bench.checks.validity`)."""
