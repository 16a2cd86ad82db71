"""environment of the ftv physics core."""
