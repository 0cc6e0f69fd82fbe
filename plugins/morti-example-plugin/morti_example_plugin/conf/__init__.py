"""The example plugin's option files: the one place its defaults are written (read by the
schemas' ``@defaults_from(..., package="morti_example_plugin.conf")``)."""
