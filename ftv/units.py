"""Quantities with units on the command line and in study specs: ``"288 km/h"``, ``20deg``,
``"2 deg/s"``, ``500m``, ``"1200 ft/min"``, ``"150 kn"``, ``"30 lbf"``. Values are converted to
SI (angles to rad); a bare number is SI, except for angles and angular rates, where a bare
number is refused (``30`` could be degrees or radians: write ``30deg`` or ``0.52rad``).

Two layers:

* ``UNITS``: the units the FMUs declare (FMI ``UnitDefinitions``, SSP connectors, study
  columns), derived from the one table :data:`ftv.core.fmi.units.UNITS` (the core cannot
  import this module; this module reads the core's). The FMI/SSP writers and validators
  use it.
* any other unit a user writes is read with `pint <https://pint.readthedocs.io>`_ (loaded
  only then: its import costs about a second), converted to the SI unit of the table with
  the same base-unit exponents. ``tests/test_units.py`` checks that every entry of the
  table converts as pint converts it, so both layers agree.

pint evaluates what it reads (``m/s*9**9**9`` computes 9**(9**9) and never returns), so a
unit text reaches pint only once it has passed a grammar that cannot compute without bound
(:func:`unit_syntax_problem`): unit names joined by ``*``, ``.``, ``/`` or a space, each with at
most one integer exponent from -9 to 9 (``m/s**2``, ``s^-1``, ``m²``), at most
:data:`MAX_UNIT_NAMES` names, :data:`MAX_UNIT_DEPTH` levels of parentheses and
:data:`MAX_UNIT_CHARS` characters; a quantity is at most :data:`MAX_QUANTITY_CHARS`
characters, its number at most :data:`MAX_NUMBER_CHARS`. Every path from a user's text to
pint goes through :func:`user_unit` (the command line, ``--set``, study specs, mission
files, the Python API).
"""

from __future__ import annotations

import math
import re

from .core.fmi import units as _fmi_units
from .messages import quote

#: the one unit table, the FMUs' (FMI UnitDefinitions): unit -> (exponents, factor, offset)
_FMI = _fmi_units.UNITS


def _si_name(unit: str) -> str:
    """The SI unit of ``unit``: itself if it has factor 1 and offset 0, else the first such
    unit of the table with the same base-unit exponents (``kN`` -> ``N``)."""
    exps, factor, offset = _FMI[unit]
    if factor == 1.0 and offset == 0.0:
        return unit
    return next(u for u, (e, f, o) in _FMI.items() if e == exps and f == 1.0 and o == 0.0)


#: unit -> (SI unit, factor, offset): SI = value * factor + offset (from ftv.core.fmi.units)
UNITS: dict[str, tuple[str, float, float]] = {
    u: (_si_name(u), factor, offset) for u, (_, factor, offset) in _FMI.items()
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

#: SI base-unit exponents (kg, m, s, A, K, mol, cd, rad) of each SI unit of the table
BASE_UNITS: dict[str, dict[str, int]] = {si: dict(_FMI[si][0]) for si, _, _ in UNITS.values()}


class UnitError(ValueError):
    """A quantity that cannot be parsed, or a unit that does not convert."""


#: the bounds of a unit text handed to pint (and of a quantity's text)
MAX_UNIT_CHARS = 64
MAX_UNIT_NAMES = 8
MAX_UNIT_DEPTH = 2
MAX_EXPONENT = 9
MAX_QUANTITY_CHARS = 100
MAX_NUMBER_CHARS = 40
#: the rule a refused unit is told
UNIT_RULE = (
    "a unit is unit names (m, ft, km, kn, deg, s, ...) joined by '*', '.', '/' or a space, each "
    f"with at most one integer exponent from -{MAX_EXPONENT} to {MAX_EXPONENT} ('m/s**2', "
    f"'kg*m^2', 's^-1', 'm²'), at most {MAX_UNIT_NAMES} names, {MAX_UNIT_DEPTH} levels of "
    f"parentheses and {MAX_UNIT_CHARS} characters"
)
_SUPERSCRIPT = "⁰¹²³⁴⁵⁶⁷⁸⁹"
_UNIT_TOKEN = re.compile(
    r"(?P<ws>[ \t]+)"
    r"|(?P<name>[A-Za-z°µμΩÅ][A-Za-z0-9_µμΩÅ]*|%)"
    r"|(?P<one>1(?![0-9]))"
    rf"|(?P<pow>(?:\*\*|\^)[ \t]*[-+]?[0-9]+|⁻?[{_SUPERSCRIPT}]+)"
    r"|(?P<op>[*/.])"
    r"|(?P<open>\()"
    r"|(?P<close>\))"
)


def _exponent(text: str) -> int | None:
    """The integer of an exponent token (``**-2``, ``^3``, ``⁻¹``), None if too large."""
    t = text.lstrip("*^ \t")
    if t.startswith("⁻"):
        digits, sign = t[1:], -1
    else:
        sign = -1 if t[:1] == "-" else 1
        digits = t.lstrip("+-")
    if len(digits) != 1:
        return None
    return sign * (_SUPERSCRIPT.index(digits) if digits in _SUPERSCRIPT else int(digits))


def unit_syntax_problem(unit: str) -> str | None:
    """Why ``unit`` is not a unit text pint may be given (None if it is): see
    :data:`UNIT_RULE`. Linear in the length, and the length is bounded first."""
    if len(unit) > MAX_UNIT_CHARS:
        return f"{len(unit)} characters, more than {MAX_UNIT_CHARS}"
    pos, depth, names = 0, 0, 0
    operand, spaced, powered = True, False, True  # an operand is due; after a space
    while pos < len(unit):
        m = _UNIT_TOKEN.match(unit, pos)
        if m is None:
            return f"{unit[pos]!r} at character {pos + 1} is not part of a unit"
        kind, tok, pos = m.lastgroup, m.group(), m.end()
        if kind == "ws":
            spaced = True
            continue
        if kind in ("name", "one", "open"):
            if not operand and not spaced:
                return f"{tok!r} at character {m.start() + 1} follows a unit without '*' or '/'"
            if kind == "open":
                depth += 1
                if depth > MAX_UNIT_DEPTH:
                    return f"more than {MAX_UNIT_DEPTH} levels of parentheses"
            else:
                names += 1
                if names > MAX_UNIT_NAMES:
                    return f"more than {MAX_UNIT_NAMES} unit names"
            operand, powered = kind == "open", kind == "open"
        elif kind == "close":
            if operand or depth == 0:
                return f"')' at character {m.start() + 1} closes nothing or follows an operator"
            depth -= 1
            operand, powered = False, False
        elif kind == "pow":
            if operand or powered:
                return (
                    f"exponent {tok!r} at character {m.start() + 1} does not follow a unit name "
                    "or ')', or follows another exponent (no exponent towers such as m**2**3)"
                )
            e = _exponent(tok)
            if e is None or abs(e) > MAX_EXPONENT:
                return f"exponent {tok!r}: give an integer from -{MAX_EXPONENT} to {MAX_EXPONENT}"
            powered = True
        else:  # '*' or '/'
            if operand:
                return f"{tok!r} at character {m.start() + 1} does not follow a unit"
            operand, powered = True, True
        spaced = False
    if names == 0:
        return "no unit name"
    if operand:
        return "it ends with an operator or '('"
    if depth:
        return "a '(' is not closed"
    return None


def check_unit_syntax(unit: str) -> None:
    """UnitError (naming the rule) unless ``unit`` passes :func:`unit_syntax_problem`."""
    problem = unit_syntax_problem(unit)
    if problem is not None:
        raise UnitError(f"unit {quote(unit)}: {problem}; {UNIT_RULE}")


#: units read with pint on demand: text -> (SI unit of the table, factor, offset)
PINT_UNITS: dict[str, tuple[str, float, float]] = {}
_PINT = {}
#: pint base unit -> the name of that dimension in ``BASE_UNITS``
_PINT_BASE = {
    "kilogram": "kg",
    "meter": "m",
    "second": "s",
    "ampere": "A",
    "kelvin": "K",
    "mole": "mol",
    "candela": "cd",
    "radian": "rad",
}


def pint_registry():
    """The shared pint UnitRegistry (created on first use)."""
    if "ureg" not in _PINT:
        import pint

        try:
            _PINT["ureg"] = pint.UnitRegistry(cache_folder=":auto:")
        except Exception:  # noqa: BLE001 - a read-only cache folder: no cache
            _PINT["ureg"] = pint.UnitRegistry()
    return _PINT["ureg"]


def _from_pint(unit: str) -> tuple[str, float, float] | None:
    """(SI unit of the table, factor, offset) of a unit pint knows, else None."""
    if unit in PINT_UNITS:
        return PINT_UNITS[unit]
    if unit_syntax_problem(unit) is not None:
        return None  # never handed to pint (it would evaluate it)
    try:
        ureg = pint_registry()
        zero = ureg.Quantity(0.0, unit).to_base_units()
        one = ureg.Quantity(1.0, unit).to_base_units()
    except ImportError:
        return None
    except Exception:  # noqa: BLE001 - pint raises many kinds for a text it cannot read
        return None
    if not (one.units == zero.units):
        return None
    exps = {}
    for name, e in one.units._units.items():
        base = _PINT_BASE.get(name)
        if base is None or e != int(e):
            return None
        exps[base] = int(e)
    si = next((k for k, v in BASE_UNITS.items() if v == exps), None)
    if si is None:
        return None
    offset = float(zero.magnitude)
    entry = (si, float(one.magnitude) - offset, offset)
    PINT_UNITS[unit] = entry
    return entry


def canonical(unit: str) -> str:
    """The table's name of ``unit`` (aliases resolved); UnitError if the table does not
    hold it (the FMI/SSP side: the units an FMU may declare)."""
    u = unit.strip()
    u = _ALIASES.get(u, u)
    if u not in UNITS:
        raise UnitError(f"unknown unit {quote(unit)}; known units: {', '.join(sorted(UNITS))}")
    return u


def user_unit(unit: str) -> str:
    """A unit a user wrote: the table's name, or the text itself if pint reads it and it
    converts to a unit of the table (``ft``, ``kn``, ``mph``, ``lbf``, ``ft/min``, ...)."""
    u = unit.strip()
    u = _ALIASES.get(u, u)
    if u in UNITS:
        return u
    check_unit_syntax(u)  # before pint sees it
    if _from_pint(u) is not None:
        return u
    raise UnitError(
        f"unknown unit {quote(unit)}: give a unit pint reads, in a dimension the FMUs use "
        f"(e.g. m, ft, km/h, kn, mph, ft/min, deg, deg/s, kg, lbf, N*m, Pa, K)"
    )


def _entry(unit: str) -> tuple[str, float, float]:
    u = user_unit(unit)
    return UNITS[u] if u in UNITS else PINT_UNITS[u]


def si_unit(unit: str) -> str:
    """The SI unit (of the table) that ``unit`` converts to."""
    return _entry(unit)[0]


def to_si(value: float, unit: str) -> float:
    """Convert ``value`` in ``unit`` to SI."""
    _, f, o = _entry(unit)
    return value * f + o


def from_si(value: float, unit: str) -> float:
    """Convert an SI value to ``unit``."""
    _, f, o = _entry(unit)
    return (value - o) / f


def convert(value: float, from_unit: str, to_unit: str) -> float:
    """Convert between two units of the table (the FMI/SSP side: connectors, parameter
    files) of the same dimension; UnitError if they do not convert or are not in it."""
    a, b = canonical(from_unit), canonical(to_unit)
    if UNITS[a][0] != UNITS[b][0]:
        raise UnitError(
            f"cannot convert {from_unit!r} ({UNITS[a][0]}) to {to_unit!r} ({UNITS[b][0]})"
        )
    return from_si(to_si(value, a), b)


def compatible(a: str, b: str) -> bool:
    """Two units of the table of one dimension (the FMI/SSP side)."""
    return UNITS[canonical(a)][0] == UNITS[canonical(b)][0]


#: SI units whose bare numbers are refused (an angle could be read in deg or rad)
ANGULAR = ("rad", "rad/s", "rad/s2")
#: the pint syntax of each table unit, for result headers (``m/s**2``, ``1``)
PINT_SYNTAX = {
    "m/s2": "m/s**2",
    "rad/s2": "rad/s**2",
    "kg/m3": "kg/m**3",
    "kg.m2": "kg*m**2",
    "m2": "m**2",
    "m3": "m**3",
    "deg/s2": "deg/s**2",
    "N.m": "N*m",
    "-": "1",
    "": "1",
    "SI": "1",
}


def header_unit(unit: str | None) -> str:
    """The unit as written in a result header: one syntax pint parses (``m/s**2``,
    ``N*m``, ``1`` for dimensionless)."""
    u = (unit or "1").strip()
    return PINT_SYNTAX.get(u, u)


#: the number at the start of a quantity's text (anchored: linear)
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


_EXAMPLE = {"rad": "30deg or 0.52rad", "rad/s": "2deg/s or 0.035rad/s", "rad/s2": "5deg/s**2"}
#: examples of a unit, by the SI unit a quantity must convert to (for the refusals)
_UNIT_EXAMPLES = {
    **_EXAMPLE,
    "m/s": "'288 km/h', '150 kn' or '80 m/s'",
    "m": "'1000 m' or '3000 ft'",
    "s": "'2 s' or '500 ms'",
    "N": "'50 N' or '10 lbf'",
    "kg": "'46 kg' or '100 lb'",
}


def split_quantity(text: str) -> tuple[str, str]:
    """The number and the unit text of a quantity's text (``"288 km/h"`` -> ``("288",
    "km/h")``; the unit ``""`` if none); UnitError if it does not begin with a number or is
    longer than :data:`MAX_QUANTITY_CHARS` (its number: :data:`MAX_NUMBER_CHARS`)."""
    t = text.strip()
    if len(t) > MAX_QUANTITY_CHARS:
        raise UnitError(
            f"quantity {quote(text)}: more than {MAX_QUANTITY_CHARS} characters; write a "
            "number and a unit, e.g. '288 km/h'"
        )
    m = _NUMBER.match(t)
    if not m:
        raise UnitError(
            f"cannot read {quote(text)} as a quantity (a number and a unit, e.g. '288 km/h')"
        )
    if m.end() > MAX_NUMBER_CHARS:
        raise UnitError(
            f"quantity {quote(text)}: its number has {m.end()} characters, more than "
            f"{MAX_NUMBER_CHARS}; write it shorter (scientific notation: 1.5e3)"
        )
    return m.group(), t[m.end() :].strip()


def parse_quantity(
    text: str | float, expect: str | None = None, *, bare_angles: bool = True
) -> float:
    """Parse ``"288 km/h"`` into SI (80.0). ``expect`` is the SI unit it must convert to
    (e.g. ``"m/s"``); a bare number is taken as already SI, except, with
    ``bare_angles=False``, for an angle or an angular rate (refused: write the unit)."""
    if isinstance(text, bool):
        raise UnitError(f"{text!r} is not a quantity")
    if isinstance(text, int | float):
        if not bare_angles and expect in ANGULAR:
            raise UnitError(
                f"{text!r}: give the unit of an angle, e.g. {_EXAMPLE[expect]} "
                "(a bare number could be read in degrees or radians)"
            )
        val = float(text)
    else:
        number, unit_text = split_quantity(str(text))
        if not unit_text and not bare_angles and expect in ANGULAR:
            raise UnitError(
                f"{quote(text)}: give the unit of an angle, e.g. {_EXAMPLE[expect]} "
                "(a bare number could be read in degrees or radians)"
            )
        u = user_unit(unit_text or (expect or "1"))
        si = si_unit(u)
        if expect is not None and si != expect:
            example = _UNIT_EXAMPLES.get(expect)
            raise UnitError(
                f"{quote(text)}: {u} is a unit of {si}, not of {expect}"
                + (f": write e.g. {example}" if example else "")
            )
        val = to_si(float(number), u)
    if not math.isfinite(val):
        raise UnitError(f"quantity {quote(text)} is not finite")
    return val
