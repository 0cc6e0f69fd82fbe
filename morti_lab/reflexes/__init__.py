"""Contact reflexes of supplement S3 (late/early touchdown, late/early toe-off), each a
registered ``reflex`` plugin behind :class:`morti_lab.reflexes.base.Reflex`."""

from morti_lab.reflexes import etd, eto, ltd, lto  # noqa: F401
