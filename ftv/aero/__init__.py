"""aero of the ftv physics core."""
