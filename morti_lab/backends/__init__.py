"""PLACEHOLDER: backend registrations."""
from morti_lab import registry

registry.register("backend", "mujoco", lambda options: options)
