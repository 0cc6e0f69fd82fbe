"""The config nodes of morti-hardware (``backend/hardware``, ``task/hardware_validation``,
``task/sim2real``): the one place their defaults are written. The schemas read them
(``@defaults_from(..., package="morti_hardware.conf")``) and :func:`morti_hardware.plugin.register`
stores them in Hydra's ConfigStore."""
