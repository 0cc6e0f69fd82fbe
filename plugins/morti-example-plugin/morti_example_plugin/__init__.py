"""An example third-party extension of morti-lab (entry point: :func:`plugin.register`)."""
