"""The physics core: what an FMU carries (plain Python on numpy; no host side)."""
