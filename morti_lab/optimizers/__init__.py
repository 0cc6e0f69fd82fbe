"""Optimisers: the ask/tell interface and its plugins (kind ``optimizer``).

Importing this package registers skopt_gp, tpe, cmaes, gp, nsga2 and random; the optimiser libraries
themselves (scikit-optimize, Optuna) are imported only when an optimiser is built.
"""

from morti_lab.optimizers import optuna_samplers, random_search, skopt_gp  # noqa: F401
from morti_lab.optimizers.base import Optimizer
from morti_lab.optimizers.space import Dimension, SearchSpace

__all__ = ["Dimension", "Optimizer", "SearchSpace"]
