"""models of the ftv physics core."""
