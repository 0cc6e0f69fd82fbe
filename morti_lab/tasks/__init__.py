"""Tasks: what a run does (each a ``task`` config choice), each module imported when the registry
first looks its task up."""
