"""Walker models: one concept a file."""
