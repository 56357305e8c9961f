"""``python -m puma_bench.study``: the command (:mod:`puma_bench.app.study`)."""
