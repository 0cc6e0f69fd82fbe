"""Optimisers: the ask/tell interface and its plugins (kind ``optimizer``).

The registry imports the module of skopt_gp, skopt_gp_safe, tpe, cmaes, gp, nsga2 or random when
it is first looked up; the optimiser libraries themselves (scikit-optimize, Optuna: the extra
``[optim]``) are imported only when an optimiser is built.
"""

from morti_lab.optimizers.base import Optimizer
from morti_lab.optimizers.space import Dimension, SearchSpace

__all__ = ["Dimension", "Optimizer", "SearchSpace"]
