"""morti-lab: closed-loop CPGs with contact reflexes, tuned by Bayesian optimisation to match the
natural dynamics of the elastic-legged quadruped Morti (Ruppert & Badri-Spröwitz)."""

__version__ = "0.1.0"

LEGS = ("FL", "FR", "HL", "HR")
"""Leg order of every per-leg array: front left, front right, hind left, hind right."""
