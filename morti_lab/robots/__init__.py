"""Robots: Morti's parameters and the simulator model files generated from them. The ``morti``
robot is registered when the registry first looks it up (morti.py)."""
