"""Perturbations of a rollout (kind ``perturbation``): push, step, rough, friction and
sensor_dropout. Importing this package registers them; base.py holds the interface."""

from morti_lab.perturbations import dropout, push, terrain  # noqa: F401
