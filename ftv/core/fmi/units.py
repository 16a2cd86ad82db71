"""Units an FMU variable may carry, as FMI 2.0 ``UnitDefinitions`` need them.

Each unit is given by its exponents of the SI base units (FMI 2.0 ``BaseUnit``: kg, m, s,
A, K, mol, cd, rad) and by ``factor``/``offset`` so that ``value_SI = factor * value +
offset`` (FMI 2.0 spec, section 2.2.2). Display units of a unit are given as
``display = factor * value + offset`` (the FMI ``DisplayUnit`` convention).

The physics core computes in SI with angles in rad; an FMU variable normally carries an SI
unit from this table, and where a person reads it in another unit (deg for rad, km/h for
m/s) the variable gets a ``displayUnit``. ``DEFAULT_DISPLAY_UNIT`` names the display unit
a variable gets when its declaration does not say (angles are shown in degrees).

This is the one unit table of the project: the host side (``ftv.units``: command line,
study specs, SSP writer and validator) derives its table from this one.

To use a unit that is not here, add it to ``UNITS`` (and its display units to
``DISPLAY_UNITS``); the FMU build fails on an unknown unit.

This module is stdlib-only and uses no absolute import: it is vendored inside each FMU.
"""

from __future__ import annotations

import math

_DEG = math.pi / 180.0

#: FMI 2.0 BaseUnit exponent attribute names, in schema order
BASE_UNITS: tuple[str, ...] = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

#: unit name -> (exponents of the SI base units, factor, offset); value_SI = factor*v + offset
UNITS: dict[str, tuple[dict[str, int], float, float]] = {
    "1": ({}, 1.0, 0.0),
    "%": ({}, 0.01, 0.0),
    "rad": ({"rad": 1}, 1.0, 0.0),
    "deg": ({"rad": 1}, _DEG, 0.0),
    "m": ({"m": 1}, 1.0, 0.0),
    "km": ({"m": 1}, 1e3, 0.0),
    "ft": ({"m": 1}, 0.3048, 0.0),  # international foot (exact)
    "m2": ({"m": 2}, 1.0, 0.0),
    "m3": ({"m": 3}, 1.0, 0.0),
    "s": ({"s": 1}, 1.0, 0.0),
    "min": ({"s": 1}, 60.0, 0.0),
    "1/s": ({"s": -1}, 1.0, 0.0),
    "m/s": ({"m": 1, "s": -1}, 1.0, 0.0),
    "km/h": ({"m": 1, "s": -1}, 1.0 / 3.6, 0.0),
    "kt": ({"m": 1, "s": -1}, 1852 / 3600, 0.0),  # knot: international nautical mile per hour
    "m/s2": ({"m": 1, "s": -2}, 1.0, 0.0),
    "rad/s": ({"rad": 1, "s": -1}, 1.0, 0.0),
    "deg/s": ({"rad": 1, "s": -1}, _DEG, 0.0),
    "rpm": ({"rad": 1, "s": -1}, 2.0 * math.pi / 60.0, 0.0),
    "rad/s2": ({"rad": 1, "s": -2}, 1.0, 0.0),
    "rad.s": ({"rad": 1, "s": 1}, 1.0, 0.0),  # an integral of an angle error (autopilot)
    "deg/s2": ({"rad": 1, "s": -2}, _DEG, 0.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0, 0.0),
    "kN": ({"kg": 1, "m": 1, "s": -2}, 1e3, 0.0),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, 1.0, 0.0),
    "kg": ({"kg": 1}, 1.0, 0.0),
    "g": ({"kg": 1}, 1e-3, 0.0),
    "kg.m2": ({"kg": 1, "m": 2}, 1.0, 0.0),
    "kg/s": ({"kg": 1, "s": -1}, 1.0, 0.0),
    "g/s": ({"kg": 1, "s": -1}, 1e-3, 0.0),
    "g/min": ({"kg": 1, "s": -1}, 1e-3 / 60.0, 0.0),
    "kg/m3": ({"kg": 1, "m": -3}, 1.0, 0.0),
    "K": ({"K": 1}, 1.0, 0.0),
    "degC": ({"K": 1}, 1.0, 273.15),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, 1.0, 0.0),
    "kPa": ({"kg": 1, "m": -1, "s": -2}, 1e3, 0.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0, 0.0),
    "kW": ({"kg": 1, "m": 2, "s": -3}, 1e3, 0.0),
    "J": ({"kg": 1, "m": 2, "s": -2}, 1.0, 0.0),
    "J/kg": ({"m": 2, "s": -2}, 1.0, 0.0),
    "J/(kg.K)": ({"m": 2, "s": -2, "K": -1}, 1.0, 0.0),
}

#: unit name -> {display unit name: (factor, offset)}; display = factor * value + offset
DISPLAY_UNITS: dict[str, dict[str, tuple[float, float]]] = {
    "1": {"%": (100.0, 0.0)},
    "rad": {"deg": (1.0 / _DEG, 0.0)},
    "rad/s": {"deg/s": (1.0 / _DEG, 0.0), "rpm": (60.0 / (2.0 * math.pi), 0.0)},
    "rad/s2": {"deg/s2": (1.0 / _DEG, 0.0)},
    "m/s": {"km/h": (3.6, 0.0)},
    "m": {"km": (1e-3, 0.0)},
    "N": {"kN": (1e-3, 0.0)},
    "kg/s": {"g/s": (1e3, 0.0), "g/min": (6e4, 0.0)},
    "K": {"degC": (1.0, -273.15)},
    "Pa": {"kPa": (1e-3, 0.0)},
    "W": {"kW": (1e-3, 0.0)},
}

#: unit name -> display unit a variable gets when its declaration does not name one
DEFAULT_DISPLAY_UNIT: dict[str, str] = {"rad": "deg", "rad/s": "deg/s", "rad/s2": "deg/s2"}


class UnitError(ValueError):
    """A variable names a unit or display unit that the unit table does not define."""


def check_unit(unit: str, display_unit: str | None = None, *, what: str = "variable") -> None:
    """Raise :class:`UnitError` unless ``unit`` (and ``display_unit`` of it) is defined."""
    if unit not in UNITS:
        raise UnitError(
            f"{what}: unit {unit!r} is not defined; known units are "
            f"{', '.join(sorted(UNITS))}. Use one of them or add it to ftv/core/fmi/units.py"
        )
    if display_unit is not None and display_unit not in DISPLAY_UNITS.get(unit, {}):
        known = ", ".join(sorted(DISPLAY_UNITS.get(unit, {}))) or "none"
        raise UnitError(
            f"{what}: display unit {display_unit!r} is not defined for unit {unit!r} "
            f"(defined: {known}); add it to DISPLAY_UNITS in ftv/core/fmi/units.py"
        )


def fmt(x: float) -> str:
    """A float as the shortest string that reads back to the same double."""
    return repr(float(x))
