"""Tasks: what a run does (each a ``task`` config choice). Importing this package registers them."""

from morti_lab.tasks import plugins  # noqa: F401
