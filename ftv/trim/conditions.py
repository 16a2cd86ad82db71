"""A trim's requested flight condition against the ranges the components declare: an
airspeed or altitude that an input fed by the airframe's ``V`` or ``h`` would refuse is
refused before any trim (every trim there would fail at that component)."""

from __future__ import annotations

import math

from ..master.adapter import unit_of
from ..units import UnitError, convert
from .phases import CONDITIONS

__all__ = ["CONDITION_OUTPUTS", "CONDITION_SOURCE", "ConditionRangeError", "check_declared_ranges"]

#: the airframe's outputs that carry a trim's flight condition to the other components:
#: (condition of the phase registry, its option, the airframe's output connector)
CONDITION_SOURCE = "airframe"
CONDITION_OUTPUTS = (("speed", "--speed", "V"), ("altitude", "--altitude", "h"))


class ConditionRangeError(ValueError):
    """A requested flight condition outside a component's declared input range."""


def _bare(text: str) -> bool:
    """Is ``text`` a number without a unit?"""
    try:
        float(text)
    except ValueError:
        return False
    return True


def check_declared_ranges(system, texts: dict[str, str], kw: dict) -> None:
    """Raise :class:`ConditionRangeError` when a requested condition (``texts``: the
    option's text by condition name, ``kw``: the trim's SI arguments) is outside the range
    a component declares for the input the airframe's ``V`` or ``h`` feeds."""
    for cond, option, connector in CONDITION_OUTPUTS:
        c = CONDITIONS[cond]
        text, value = texts[cond], kw[c.argument]
        for conn in system.structure.connections:
            if (conn.start_element, conn.start_connector) != (CONDITION_SOURCE, connector):
                continue
            comp, name = system.component(f"{conn.end_element}.{conn.end_connector}")
            var = comp.vars[name]
            unit = unit_of(var)
            try:
                v = convert(value, c.unit, unit) if unit else value
            except (UnitError, KeyError):
                continue  # a unit outside the table: the component judges it itself
            lo = -math.inf if var.min is None else float(var.min)
            hi = math.inf if var.max is None else float(var.max)
            if lo <= v <= hi:
                continue
            read = ""
            if cond == "speed" and _bare(text):
                read = (
                    f" (a number without a unit is {c.unit}; for km/h write {option} '{text} km/h')"
                )
            raise ConditionRangeError(
                f"{option} {text}: {v:.6g} {unit or ''} is outside [{lo:g}, {hi:g}] "
                f"{unit or ''}, the range component {conn.end_element!r} ({comp.path.name}) "
                f"declares for its input {conn.end_connector}: no trim exists there{read}"
            )
