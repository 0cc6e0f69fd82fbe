"""PLACEHOLDER: robot registrations."""
from morti_lab import registry

registry.register("robot", "morti", lambda options: options)
