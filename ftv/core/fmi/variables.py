"""The component contract's variable table: ``Var`` declarations, checked and completed.

When a component class is defined, :func:`compile_table` checks its tuple of :class:`Var`
(FmuDeclarationError names the variable, the class and the fix) and completes it into
:class:`VarSpec` rows (defaults applied, value references in order). Independent of the
FMI version and of pythonfmu; the type names are FMI 2.0's (Real, Integer, ...).
"""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass
from functools import partial
from typing import Any, NoReturn

from .errors import FmuDeclarationError
from .units import DEFAULT_DISPLAY_UNIT, check_unit

__all__ = ["DEFAULT_VALUE", "PY_TYPE", "Experiment", "Var", "VarSpec", "compile_table"]

_CAUSALITIES = ("parameter", "calculatedParameter", "input", "output", "local")
#: the causalities that declare a range (an output's: the bounds its values lie in)
_RANGED = ("input", "parameter", "output")
_TYPES = {
    float: "Real",
    int: "Integer",
    bool: "Boolean",
    str: "String",
    "Real": "Real",
    "Integer": "Integer",
    "Boolean": "Boolean",
    "String": "String",
}
PY_TYPE = {"Real": float, "Integer": int, "Boolean": bool, "String": str}
DEFAULT_VALUE = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}


@dataclass(frozen=True)
class Experiment:
    """The FMU's DefaultExperiment: start/stop time and communication step size, in s."""

    start: float = 0.0
    stop: float | None = None
    step: float | None = None
    tolerance: float | None = None


@dataclass(frozen=True)
class Var:
    """One FMU variable (a connector or parameter), as the component's table lists it.

    Args:
        name: FMI variable name (also the instance attribute, unless ``attr`` is given).
        causality: "input", "output", "parameter", "calculatedParameter" or "local".
        variability: "fixed" (default for parameters) or "tunable" for a parameter a study
            changes between runs/steps; "continuous" (Real) / "discrete" (others) otherwise.
        start: start value; required for inputs and parameters.
        unit: unit of a Real, from ``ftv.core.fmi.units.UNITS`` (SI, "1" if dimensionless);
            required for every Real.
        description: what the variable is; required.
        type: float (Real, default), int (Integer), bool (Boolean) or str (String).
        display_unit: unit a tool shows the value in (default: deg for rad, ...).
        depends_on: outputs only, required: the inputs the output depends on directly
            (direct feed-through, within the same communication point); () if it depends
            on the state only.
        initial_depends_on: outputs only: the inputs and parameters the output's value at
            initialization depends on (ModelStructure/InitialUnknowns); None (default)
            declares a dependency on all of them.
        range: (min, max) of an input or parameter (None for an open side): a value
            outside fails the step with a message naming value and range. Of an output:
            the interval its every value lies in by the component's physics or limits
            (the modelDescription's min/max, a promise to the host; not checked at run
            time: say in the declaration why it holds).
        initial: FMI "initial" of an output/local ("calculated" by default).
        attr: instance attribute holding the value (default: ``name``).
        items: an Integer parameter or input with named values: an FMI Enumeration
            (``items[k]`` is the value k + 1; the attribute holds the integer). A host
            may set it by name (``--set nozzle.thrust_turned=net``).
    """

    name: str
    causality: str
    variability: str | None = None
    _: KW_ONLY
    start: Any = None
    unit: str | None = None
    description: str = ""
    type: Any = float
    display_unit: str | None = None
    depends_on: tuple[str, ...] | None = None
    initial_depends_on: tuple[str, ...] | None = None
    range: tuple[float | None, float | None] | None = None
    initial: str | None = None
    attr: str | None = None
    items: tuple[str, ...] | None = None


@dataclass(frozen=True)
class VarSpec:
    """A declared variable, checked and completed (defaults applied)."""

    vr: int
    name: str
    attr: str
    causality: str
    variability: str
    type: str
    start: Any
    initial: str | None
    unit: str | None
    display_unit: str | None
    description: str
    depends_on: tuple[str, ...]
    initial_depends_on: tuple[str, ...] | None
    lo: float | None
    hi: float | None
    items: tuple[str, ...] | None = None

    @property
    def computed(self) -> bool:
        return self.causality in ("output", "local", "calculatedParameter")

    def range_text(self) -> str:
        lo = "-inf" if self.lo is None else repr(self.lo)
        hi = "+inf" if self.hi is None else repr(self.hi)
        return f"[{lo}, {hi}]" + (f" {self.unit}" if self.unit else "")


def _declaration_error(cls: type, model: str, var: Var | None, msg: str) -> NoReturn:
    where = f"variable {var.name!r} of " if var is not None else ""
    raise FmuDeclarationError(f"{where}FMU class {cls.__qualname__} ({model}): {msg}")


def _check_name_and_type(v: Var, names: set[str], fail) -> str:
    """The FMI type name of ``v``, once its name, causality, type and description hold."""
    if not isinstance(v.name, str) or not v.name.strip():
        fail("the name must be a non-empty string")
    if v.name in names:
        fail("the name is declared twice")
    names.add(v.name)
    if v.causality not in _CAUSALITIES:
        fail(f"causality {v.causality!r} is not one of {', '.join(_CAUSALITIES)}")
    vtype = _TYPES.get(v.type)
    if vtype is None:
        fail(f"type {v.type!r} is not float, int, bool or str")
    if not isinstance(v.description, str) or not v.description.strip():
        fail("it has no description; say what it is (with its meaning and frame)")
    return vtype


def _check_attr(cls: type, v: Var, reserved: set[str], attrs: set[str], fail) -> str:
    """The instance attribute holding ``v``: an identifier no machinery or other uses."""
    attr = v.attr or v.name
    if not attr.isidentifier():
        fail(f"{attr!r} is not a Python identifier; give attr='...'")
    if attr in reserved or attr.startswith("_ftv") or hasattr(cls, attr):
        fail(f"attribute {attr!r} is reserved by the FMU machinery; give attr='...'")
    if attr in attrs:
        fail(f"attribute {attr!r} is used by two variables")
    attrs.add(attr)
    return attr


def _variability(v: Var, vtype: str, fail) -> str:
    variability = v.variability
    if v.causality in ("parameter", "calculatedParameter"):
        variability = variability or "fixed"
        if variability not in ("fixed", "tunable"):
            fail(f"a parameter is 'fixed' or 'tunable', not {variability!r}")
    else:
        variability = variability or ("continuous" if vtype == "Real" else "discrete")
        if variability not in ("continuous", "discrete"):
            fail(f"an {v.causality} is 'continuous' or 'discrete', not {variability!r}")
        if variability == "continuous" and vtype != "Real":
            fail(f"a {vtype} variable cannot be continuous; use 'discrete'")
    return variability


def _initial_and_start(v: Var, vtype: str, fail) -> tuple[str | None, Any]:
    """FMI ``initial`` and the start value converted to the variable's type."""
    start = v.start
    initial = v.initial
    if v.causality in ("input", "parameter"):
        if initial not in (None, "exact"):
            fail(f"an {v.causality} has initial 'exact', not {initial!r}")
        initial = None if v.causality == "input" else "exact"
        if start is None:
            fail(f"an {v.causality} needs a start value")
    else:
        initial = initial or "calculated"
        if initial not in ("calculated", "exact", "approx"):
            fail(f"initial must be 'calculated', 'exact' or 'approx', not {initial!r}")
        if v.causality == "calculatedParameter" and initial == "exact":
            fail("a calculatedParameter has initial 'calculated' or 'approx'")
        if initial == "calculated" and start is not None:
            fail("initial='calculated' takes no start value (give initial='exact')")
        if initial != "calculated" and start is None:
            fail(f"initial={initial!r} needs a start value")
    if start is not None:
        try:
            if vtype == "Boolean" and not isinstance(start, bool):
                raise TypeError("not a bool")
            if vtype == "Integer" and (isinstance(start, bool) or int(start) != start):
                raise TypeError("not an integer")
            start = PY_TYPE[vtype](start)
        except (TypeError, ValueError) as exc:
            fail(f"start {v.start!r} is not a {vtype} ({exc})")
        if vtype == "Real" and not math.isfinite(start):
            fail(f"start {start!r} is not finite")
    return initial, start


def _units(v: Var, vtype: str, model: str, fail) -> tuple[str | None, str | None]:
    """Unit and display unit of a Real (from the unit table); none for other types."""
    unit, display_unit = v.unit, v.display_unit
    if vtype == "Real":
        if unit is None:
            fail("a Real needs a unit (SI; '1' if dimensionless)")
        display_unit = display_unit or DEFAULT_DISPLAY_UNIT.get(unit)
        try:
            check_unit(unit, display_unit, what=f"variable {v.name!r} of {model}")
        except ValueError as exc:
            raise FmuDeclarationError(str(exc)) from None
    elif unit is not None or display_unit is not None:
        fail(f"only a Real has a unit (this is a {vtype})")
    return unit, display_unit


def _range_and_items(v: Var, vtype: str, start: Any, fail):
    """(min, max, items): the declared range, or an Enumeration's 1 .. len(items)."""
    lo = hi = None
    if v.range is not None:
        if v.causality not in _RANGED or vtype not in ("Real", "Integer"):
            fail("a range is declared on a Real or Integer input, parameter or output")
        try:
            lo, hi = v.range
            lo = None if lo is None else float(lo)
            hi = None if hi is None else float(hi)
        except (TypeError, ValueError):
            fail(f"range {v.range!r} is not (min, max) with None for an open side")
        if lo is not None and hi is not None and not lo <= hi:
            fail(f"range {v.range!r} has min > max")
        if start is not None and (
            (lo is not None and start < lo) or (hi is not None and start > hi)
        ):
            fail(f"start {start!r} is outside the range {v.range!r}")
    items = None
    if v.items is not None:
        items = tuple(v.items)
        if vtype != "Integer" or v.causality not in ("input", "parameter"):
            fail("items (an Enumeration) are declared on an Integer input or parameter")
        if not items or not all(isinstance(n, str) and n.isidentifier() for n in items):
            fail(f"items {v.items!r} must be identifiers")
        if len(set(items)) != len(items):
            fail(f"items {v.items!r} repeat")
        if v.range is not None:
            fail("an Enumeration's range is its items (1 .. len(items)); give no range")
        lo, hi = 1.0, float(len(items))
        if not 1 <= start <= len(items):
            fail(f"start {start!r} is not an item number 1 .. {len(items)}")
    return lo, hi, items


def _dependencies(v: Var, fail) -> tuple[tuple[str, ...], tuple[str, ...] | None]:
    """An output's declared dependencies (checked against the inputs by the caller)."""
    if v.causality == "output":
        if v.depends_on is None:
            fail(
                "an output declares depends_on=(...): the inputs it feeds through "
                "directly, or () if it depends on the state only"
            )
        init_deps = None if v.initial_depends_on is None else tuple(v.initial_depends_on)
        return tuple(v.depends_on), init_deps
    if v.depends_on is not None or v.initial_depends_on is not None:
        fail("only an output declares depends_on / initial_depends_on")
    return (), None


def _check_dependency_names(cls: type, model: str, specs: list[VarSpec]) -> None:
    by_name = {s.name: s for s in specs}
    for s in specs:
        for dep in s.depends_on:
            if dep not in by_name or by_name[dep].causality != "input":
                raise FmuDeclarationError(
                    f"variable {s.name!r} of FMU class {cls.__qualname__} ({model}): "
                    f"depends_on names {dep!r}, which is not an input of this FMU"
                )
        for dep in s.initial_depends_on or ():
            if dep not in by_name or by_name[dep].causality not in ("input", "parameter"):
                raise FmuDeclarationError(
                    f"variable {s.name!r} of FMU class {cls.__qualname__} ({model}): "
                    f"initial_depends_on names {dep!r}, which is not an input or parameter"
                )


def compile_table(cls: type, reserved: frozenset[str]) -> tuple[VarSpec, ...]:
    """Check a component's ``variables`` and complete them; raise FmuDeclarationError.

    ``reserved``: the attribute names no variable may use (the FMU machinery's: the
    adapter's ``_ftv_reserved``)."""
    model = cls.__dict__.get("model_name") or cls.__name__
    specs: list[VarSpec] = []
    names: set[str] = set()
    attrs: set[str] = set()
    reserved = set(reserved)
    for vr, v in enumerate(cls.variables):
        if not isinstance(v, Var):
            _declaration_error(cls, model, None, f"variables[{vr}] is {v!r}, not a Var(...)")
        fail = partial(_declaration_error, cls, model, v)
        vtype = _check_name_and_type(v, names, fail)
        attr = _check_attr(cls, v, reserved, attrs, fail)
        variability = _variability(v, vtype, fail)
        initial, start = _initial_and_start(v, vtype, fail)
        unit, display_unit = _units(v, vtype, model, fail)
        lo, hi, items = _range_and_items(v, vtype, start, fail)
        depends_on, init_deps = _dependencies(v, fail)
        specs.append(
            VarSpec(vr=vr, name=v.name, attr=attr, causality=v.causality, variability=variability,
                  type=vtype, start=start, initial=initial, unit=unit, display_unit=display_unit,
                  description=v.description.strip(), depends_on=depends_on,
                  initial_depends_on=init_deps, lo=lo, hi=hi, items=items)
        )  # fmt: skip
    _check_dependency_names(cls, model, specs)
    return tuple(specs)
