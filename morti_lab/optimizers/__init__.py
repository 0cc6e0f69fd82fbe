"""PLACEHOLDER: optimizer registrations."""
from morti_lab import registry

registry.register("optimizer", "skopt_gp", lambda options: options)
