"""propulsion of the ftv physics core."""
