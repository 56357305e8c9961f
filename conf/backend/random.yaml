# Random search (the trivial baseline): pop_size gain vectors drawn uniformly in the box per generation,
# pop_size * (n_gen + 1) evaluations as an MOEA run with the same budget. Use with algorithm=random.
name: random
