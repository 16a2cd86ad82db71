"""Stand-in FMUs for the SSP tests (see ``build.py``)."""
