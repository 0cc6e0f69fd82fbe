# No perturbation (the same as leaving the group empty): a name for sweeps, `perturbations=none`.
