"""``python -m puma_bench.runs``: the command (:mod:`puma_bench.app.runs`)."""
