"""The tuning problem: the run-time interfaces and the batched objective."""
