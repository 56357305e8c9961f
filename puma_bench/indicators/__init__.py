"""Quality indicators of objective sets: Pareto dominance, hypervolume and the archive."""
