"""The default system's trimmed cruise start, as the FMUs' own start values (issue 29).

``ftv/data/ctat/trimmed_start.json`` holds the start point the build trims the default
system to (288 km/h cruise at sea level, ftv/data/ctat/system.toml [start]): the Controls'
commands and the Airframe's initial state, each with its unit, rounded to
:data:`SIGNIFICANT_DIGITS`. The component scripts declare them as start values, so a host
that applies no parameter set (``fmpy.ssp.simulate_ssp``) starts the system where the
packed SSP's parameter sets start it. The file is data, never rewritten by a build:
``ftv.builder.trimmed_start`` checks it against the build's fresh trim (within
``ftv.ssp.generated.TRIM``) and a maintainer writes it with
``python -m ftv.builder.regenerate_start --write`` (docs/MAINTAINING.md).

This module is on the FMU side (the FMUs carry ``ftv/data/``): plain ``json``, no host code.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

__all__ = ["SIGNIFICANT_DIGITS", "TRIMMED_START_FILE", "StartPointError", "start_value"]

TRIMMED_START_FILE = Path(__file__).resolve().parents[1] / "data" / "ctat" / "trimmed_start.json"
#: digits kept of each trimmed number: 5e-13 relative, far inside the trim tolerance
#: (1e-9) and far above another machine's last-digit differences (6e-15, MAINTAINING.md)
SIGNIFICANT_DIGITS = 12
#: the groups of the file: the component whose start values they are
GROUPS = ("controls", "airframe")


class StartPointError(ValueError):
    """The trimmed-start file is missing, malformed, or a value lacks the unit asked."""


@cache
def _table() -> dict:
    try:
        data = json.loads(TRIMMED_START_FILE.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise StartPointError(
            f"{TRIMMED_START_FILE}: {exc}; write it with `python -m ftv.builder.regenerate_start "
            "--write` (docs/MAINTAINING.md)"
        ) from None
    missing = [g for g in GROUPS if not isinstance(data.get(g), dict)]
    if missing:
        raise StartPointError(f"{TRIMMED_START_FILE}: no group {missing} (of {GROUPS})")
    return data


def start_value(group: str, name: str, unit: str) -> float:
    """The trimmed start value of ``group`` (``controls``, ``airframe``) variable ``name``,
    in ``unit`` (the unit the FMU variable declares: the file must give that unit, SI;
    a different or missing unit raises :class:`StartPointError`, naming it)."""
    entry = _table()[group].get(name)
    if not isinstance(entry, dict) or "value" not in entry:
        raise StartPointError(f"{TRIMMED_START_FILE}: no {group}.{name} {{value, unit}}")
    if entry.get("unit") != unit:
        raise StartPointError(
            f"{TRIMMED_START_FILE}: {group}.{name} has unit {entry.get('unit')!r}, the FMU "
            f"variable {unit!r}"
        )
    return float(entry["value"])
