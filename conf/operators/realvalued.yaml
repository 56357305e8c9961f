# The paper's operators (section 4, ref [20]): GEATbx "real valued recombination" (intermediate)
# and "real valued mutation" (H. Pohlheim, GEATbx documentation; after the Breeder GA of
# Muehlenbein & Schlierkamp-Voosen 1993). Formulas and repair rules: puma_bench/optimise/operators.py.
# Every key is required; override from the command line, e.g. operators.crossover.d=0.5.
name: realvalued
crossover:
  type: intermediate   # child_i = P1_i + alpha_i (P2_i - P1_i), alpha_i ~ U[-d, 1+d] drawn anew per variable
  prob: 0.9            # per mating; paper section 4.2 "Crossover probability=0.9"
  d: 0.25              # GEATbx default (keeps the variables' variance statistically unchanged)
mutation:
  type: realvalued     # x_i' = x_i + s_i r (xu_i - xl_i) 2^(-u k), s_i = +-1 equiprobable, u ~ U[0, 1)
  prob_var: null       # per variable; null = 1/n_var; paper section 4.2 "Mutation probability=1/12" (n_var = 12)
  range: 0.1           # r, relative to the domain width xu - xl; GEATbx default
  precision: 16        # k, smallest step r (xu - xl) 2^-k; GEATbx default
repair: clip           # offspring outside the box: clip (onto the bound) | reflect (mirror) | random (U[xl, xu]); our choice, not in the paper
