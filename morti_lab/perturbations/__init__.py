"""Perturbations of a rollout (kind ``perturbation``): push, step, rough, friction and
sensor_dropout, each registered when the registry first looks it up; base.py holds the
interface."""
