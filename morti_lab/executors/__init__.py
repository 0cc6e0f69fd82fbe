"""PLACEHOLDER: executor registrations."""
from morti_lab import registry

registry.register("executor", "process", lambda options: options)
