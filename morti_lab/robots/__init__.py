"""Robots: Morti's parameters and the simulator model files generated from them. Importing this
package registers the ``morti`` robot."""

from morti_lab.robots import morti  # noqa: F401
