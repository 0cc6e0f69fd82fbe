"""Contact reflexes of supplement S3 (late/early touchdown, late/early toe-off), each a
registered ``reflex`` plugin behind :class:`morti_lab.reflexes.base.Reflex` (its module imported
when the registry first looks it up)."""
