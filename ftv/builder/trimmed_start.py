"""The tracked trimmed start (``ftv/data/ctat/trimmed_start.json``): checked, or written.

The FMUs' own start values are the default system's trimmed cruise
(:mod:`ftv.core.start_point`). The build checks the file against its fresh trim of the
default variant (:func:`check`, called by ``ftv.builder.default_system.trim_and_write``)
and never writes it: another machine's trim differs in the last digits. When the physics
moved the trim beyond ``ftv.ssp.generated.TRIM``, the build fails naming the number, and
a maintainer writes the file again with :mod:`.regenerate_start` (then rebuilds, so the
FMUs carry it)::

    .venv/bin/python -m ftv.builder.regenerate_start --write   # trims fmus/ (built first)
    .venv/bin/python build_fmus.py
"""

from __future__ import annotations

import json

from ..core.start_point import SIGNIFICANT_DIGITS, TRIMMED_START_FILE, start_value
from ..fmi.errors import FmuBuildError
from ..ssp.generated import TRIM

__all__ = ["StaleStartError", "check", "render", "require_current"]

SOURCE = (
    "trim of the default system by build_fmus.py (ftv.builder.default_system.cruise_trim: "
    "variant 'default' at the system.toml [start] speed and altitude, 288 km/h at sea level)"
)
_WRITE = "python -m ftv.builder.regenerate_start --write"


class StaleStartError(FmuBuildError):
    """The tracked trimmed start disagrees with a fresh trim beyond the tolerance (a build
    error: ``build_fmus.py`` and ``ftv build`` fail with its message)."""


def _groups(trim: dict) -> dict[str, dict[str, float]]:
    """``{"controls": {...}, "airframe": {...}}`` of a ``cruise_trim``-style result."""
    return {"controls": dict(trim["controls"]), "airframe": dict(trim["initial_state"])}


def _units() -> dict[str, dict[str, str]]:
    """The unit of every value (those the FMU variables declare)."""
    from ..core.models.rigid_body import STATE_NAMES, STATE_UNITS

    controls = ("throttle_L", "throttle_R", "ms_pitch_L", "ms_pitch_R", "ms_yaw")
    return {
        "controls": {f"{n}_cmd": "1" for n in controls},
        "airframe": {f"{n}_0": u for n, u in zip(STATE_NAMES, STATE_UNITS, strict=True)},
    }


def render(trim: dict) -> str:
    """The file's text for a fresh trim (``{"controls": ..., "initial_state": ...}``)."""
    units, groups = _units(), _groups(trim)
    data = {
        "description": "the default system's trimmed cruise start: the Controls' commands and "
        "the Airframe's initial state, the FMUs' own start values (ftv.core.start_point)",
        "source": SOURCE,
        "significant_digits": SIGNIFICANT_DIGITS,
        "check": f"the build compares a fresh trim with these values to {TRIM.rtol:g} "
        f"relative, {TRIM.atol:g} absolute (ftv.ssp.generated.TRIM) and never writes this "
        f"file; `{_WRITE}` does (docs/MAINTAINING.md)",
    }
    lines = [json.dumps(data, indent=2)[:-2] + ","]  # the header, then a group a line each
    for k, (g, names) in enumerate(units.items()):
        rows = [
            f'    "{n}": {{"value": {float(f"{groups[g][n]:.{SIGNIFICANT_DIGITS}g}") + 0.0!r}, '
            f'"unit": "{u}"}}'
            for n, u in names.items()
        ]
        end = "," if k < len(units) - 1 else ""
        lines.append(f'  "{g}": {{\n' + ",\n".join(rows) + f"\n  }}{end}")
    return "\n".join(lines) + "\n}\n"


def check(trim: dict) -> list[str]:
    """What of the tracked file disagrees with ``trim`` beyond ``TRIM`` (empty: agrees)."""
    groups, bad = _groups(trim), []
    for g, names in _units().items():
        for n, unit in names.items():
            old, new = start_value(g, n, unit), groups[g][n]
            if not TRIM.agree(old, new):
                bad.append(f"{g}.{n}: file {old!r} {unit}, fresh trim {new!r} {unit}")
    return bad


def require_current(trim: dict) -> None:
    """Raise :class:`StaleStartError` naming what moved, and the command that writes it."""
    bad = check(trim)
    if bad:
        raise StaleStartError(
            f"{TRIMMED_START_FILE} (the FMUs' start values) is stale beyond {TRIM}: "
            + "; ".join(bad)
            + f". If the trim moved as your change should move it, run `{_WRITE}`, then "
            "`python build_fmus.py`, and commit the file (docs/MAINTAINING.md)"
        )
