"""The study spec's error, below every module that reads a spec (spec, mission sweep,
uncertain inputs)."""


class StudySpecError(ValueError):
    """A study spec that cannot run: the message names the file, the entry and the fix."""
