# List every registered plugin by kind, with where it comes from.
name: plugins
