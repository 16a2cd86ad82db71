"""fmi of the ftv physics core."""
