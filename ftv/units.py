"""Quantities with units on the command line and in study specs: ``"288 km/h"``, ``20deg``,
``"2 deg/s"``, ``500m``. Values are converted to SI (angles to rad); a bare number is SI.
Also the unit table used for FMI ``UnitDefinitions`` and SSP connectors.
"""

from __future__ import annotations

import math
import re

#: unit -> (SI unit, factor, offset): SI = value * factor + offset
UNITS: dict[str, tuple[str, float, float]] = {
    "1": ("1", 1.0, 0.0),
    "%": ("1", 0.01, 0.0),
    "m": ("m", 1.0, 0.0),
    "km": ("m", 1000.0, 0.0),
    "ft": ("m", 0.3048, 0.0),
    "s": ("s", 1.0, 0.0),
    "min": ("s", 60.0, 0.0),
    "m/s": ("m/s", 1.0, 0.0),
    "km/h": ("m/s", 1 / 3.6, 0.0),
    "kt": ("m/s", 1852 / 3600, 0.0),
    "m/s2": ("m/s2", 1.0, 0.0),
    "rad": ("rad", 1.0, 0.0),
    "deg": ("rad", math.pi / 180, 0.0),
    "rad/s": ("rad/s", 1.0, 0.0),
    "deg/s": ("rad/s", math.pi / 180, 0.0),
    "rad/s2": ("rad/s2", 1.0, 0.0),
    "rpm": ("rad/s", 2 * math.pi / 60, 0.0),
    "kg": ("kg", 1.0, 0.0),
    "g": ("kg", 1e-3, 0.0),
    "kg/s": ("kg/s", 1.0, 0.0),
    "g/min": ("kg/s", 1e-3 / 60, 0.0),
    "N": ("N", 1.0, 0.0),
    "N.m": ("N.m", 1.0, 0.0),
    "K": ("K", 1.0, 0.0),
    "degC": ("K", 1.0, 273.15),
    "Pa": ("Pa", 1.0, 0.0),
    "kPa": ("Pa", 1000.0, 0.0),
    "W": ("W", 1.0, 0.0),
    "kW": ("W", 1000.0, 0.0),
    "kg/m3": ("kg/m3", 1.0, 0.0),
    "kg.m2": ("kg.m2", 1.0, 0.0),
    "m2": ("m2", 1.0, 0.0),
    "1/s": ("1/s", 1.0, 0.0),
    "J/kg": ("J/kg", 1.0, 0.0),
}
_ALIASES = {
    "°": "deg",
    "degree": "deg",
    "degrees": "deg",
    "°/s": "deg/s",
    "kmh": "km/h",
    "kph": "km/h",
    "mps": "m/s",
    "kts": "kt",
    "knots": "kt",
    "m/s^2": "m/s2",
    "nm": "N.m",
    "N*m": "N.m",
    "Nm": "N.m",
    "": "1",
    "-": "1",
}

#: SI base-unit exponents (kg, m, s, A, K, mol, cd, rad) for FMI BaseUnit elements
BASE_UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "m": {"m": 1},
    "s": {"s": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "kg": {"kg": 1},
    "kg/s": {"kg": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "K": {"K": 1},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3},
    "kg/m3": {"kg": 1, "m": -3},
    "kg.m2": {"kg": 1, "m": 2},
    "m2": {"m": 2},
    "1/s": {"s": -1},
    "J/kg": {"m": 2, "s": -2},
}


class UnitError(ValueError):
    """A quantity that cannot be parsed, or a unit that does not convert."""


def canonical(unit: str) -> str:
    u = unit.strip()
    u = _ALIASES.get(u, u)
    if u not in UNITS:
        raise UnitError(f"unknown unit {unit!r}; known units: {', '.join(sorted(UNITS))}")
    return u


def to_si(value: float, unit: str) -> float:
    """Convert ``value`` in ``unit`` to SI."""
    _, f, o = UNITS[canonical(unit)]
    return value * f + o


def from_si(value: float, unit: str) -> float:
    """Convert an SI value to ``unit``."""
    _, f, o = UNITS[canonical(unit)]
    return (value - o) / f


def convert(value: float, from_unit: str, to_unit: str) -> float:
    """Convert between two units of the same dimension; UnitError if they do not convert."""
    a, b = canonical(from_unit), canonical(to_unit)
    if UNITS[a][0] != UNITS[b][0]:
        raise UnitError(
            f"cannot convert {from_unit!r} ({UNITS[a][0]}) to {to_unit!r} ({UNITS[b][0]})"
        )
    return from_si(to_si(value, a), b)


def compatible(a: str, b: str) -> bool:
    return UNITS[canonical(a)][0] == UNITS[canonical(b)][0]


_QTY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def parse_quantity(text: str | float, expect: str | None = None) -> float:
    """Parse ``"288 km/h"`` into SI (80.0). ``expect`` is the SI unit it must convert to
    (e.g. ``"m/s"``); a bare number is taken as already SI."""
    if isinstance(text, int | float):
        val = float(text)
    else:
        m = _QTY.match(str(text))
        if not m:
            raise UnitError(
                f"cannot read {text!r} as a quantity (a number and a unit, e.g. '288 km/h')"
            )
        unit = m.group(2) or (expect or "1")
        u = canonical(unit)
        if expect is not None and UNITS[u][0] != expect:
            raise UnitError(f"{text!r} is not in a unit of {expect} (got {UNITS[u][0]})")
        val = to_si(float(m.group(1)), u)
    if not math.isfinite(val):
        raise UnitError(f"quantity {text!r} is not finite")
    return val
