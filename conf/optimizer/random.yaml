# Uniform random search over the search-space box (the baseline).
name: random
