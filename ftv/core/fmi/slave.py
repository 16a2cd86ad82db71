"""Base class of the ftv FMUs: a component declares its connectors, the class does the FMI.

A component FMU is a thin, declarative adapter over the physics core::

    from ftv.core.fmi.slave import Experiment, FtvSlave, Var
    from ftv.core.models.lag import LagCore            # the physics (plain Python)

    class Lag(FtvSlave):
        description = "First-order lag y' = (k u - y) / tau"
        default_experiment = Experiment(start=0.0, stop=2.0, step=0.01)
        variables = (
            Var("u", "input", start=0.0, unit="m/s", description="input", range=(-100, 100)),
            Var("k", "parameter", "tunable", start=1.0, unit="1", description="gain"),
            Var("tau", "parameter", start=0.5, unit="s", description="time constant",
                range=(1e-6, None)),
            Var("y", "output", unit="m/s", description="lag state", depends_on=()),
            Var("e", "output", unit="m/s", description="k u - y", depends_on=("u",)),
        )

        def initialize(self, t0):           # parameters are final: build the core/state
            self.core = LagCore(self.tau, y0=0.0)

        def outputs(self, t):               # outputs from state + inputs; no state change
            self.y = self.core.y
            self.e = self.k * self.u - self.core.y

        def step(self, t, dt):              # advance the state over [t, t + dt]
            self.core.advance(self.k * self.u, dt)

Every variable is an attribute of the instance (``self.u``). Hooks, all optional:

``setup()``
    once per instance, at instantiation (start values are set): load data, build tables.
``initialize(t0)``
    when initialization ends (and, lazily, when an output is read during initialization
    mode): set the internal state from the parameters (and inputs). Must be repeatable.
``outputs(t)``
    compute every output (and local) from state, inputs and parameters, without changing
    the state. Called when an output is first read after a step, or after an input that
    an output declares in ``depends_on`` (direct feed-through) or a tunable parameter was
    set (a Gauss-Seidel master sets new inputs after each step before it reads: computing
    the outputs in the step itself would be wasted). An exception there fails that read
    (fmi2Error), not the instance: the next read computes them again.
``state_outputs(t)``
    optional: compute only the outputs that depend on no input, to exactly the values
    ``outputs`` gives them; a read of only those then costs no more (the airframe's
    state and air data without its aerodynamics).
``step(t, dt)``
    advance the internal state from ``t`` to ``t + dt`` with the current inputs.
``parameters_changed()``
    a tunable parameter was set after initialization; called before the next step/outputs.

What the class guarantees to the host (see docs/FMU_HOSTS.md):

* No Python exception ever reaches pythonfmu's C wrapper (which would turn it into
  fmi2Fatal and leave a dangling instance that crashes the host on the next call). Every
  FMI entry point catches everything, logs a message naming the model, the instance, the
  FMI function, the time and the exception, and reports failure. With the ftv C shim that
  ``ftv.fmi.build`` puts in front of pythonfmu's binary, the call returns **fmi2Error**;
  with pythonfmu's binary alone, a failed fmi2DoStep returns fmi2Discard (other calls
  return fmi2OK) and the message is logged with status fmi2Error.
* Before each step (and before outputs are recomputed) every Real input is checked for
  NaN/inf and every input and tunable parameter with a declared ``range`` for its range:
  a bad value fails the call (fmi2Error) with a message naming the input, its value and
  the range; the state is left untouched, so the master may correct the input and retry.
  A value within rounding of a bound (a few float64 ulps of the range's magnitude, or
  half a float32 ulp: :func:`bound_tolerance`) is taken as the bound itself, so the
  declared ``min``/``max`` are exactly what the FMU accepts.
* An exception inside ``step``/``initialize`` leaves the instance failed: fmi2DoStep
  keeps failing until the master restores a saved state (fmi2SetFMUstate) or resets the
  instance, as FMI 2.0 prescribes after fmi2Error. An exception in ``outputs`` (computed
  by the first fmi2GetReal after a step or an input change) fails that call only:
  ``outputs`` changes no state, so the next fmi2GetReal computes again from the inputs
  then set. Outputs not computed from the current inputs are never returned (a
  failed instance's fmi2GetReal of them is fmi2Error).
* fmi2GetFMUstate/fmi2SetFMUstate save and restore ALL instance state: every attribute
  that is not FMU infrastructure (variables, core objects, counters, the time, the
  initialization phase), deep-copied, so a master can roll a step back any number of
  times. List large constant attributes in ``state_exclude`` to keep them out of the copy.
  States serialize with pickle (fmi2SerializeFMUstate).

This module is vendored inside each FMU as ``<unique package>.fmi.slave``; it imports
nothing from ftv except by relative import.
"""

from __future__ import annotations

import copy
import math
import pickle
import sys
import traceback
from dataclasses import KW_ONLY, dataclass
from functools import partial
from operator import attrgetter
from pathlib import Path
from typing import Any, ClassVar, NoReturn
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Slave
from pythonfmu import __version__ as PYTHONFMU_VERSION
from pythonfmu.enums import Fmi2Status

from .units import BASE_UNITS, DEFAULT_DISPLAY_UNIT, DISPLAY_UNITS, UNITS, check_unit, fmt

__all__ = [
    "Experiment",
    "FmuDeclarationError",
    "FmuInputError",
    "FmuState",
    "FtvSlave",
    "Var",
    "bound_tolerance",
    "probe_dependencies",
]

_CAUSALITIES = ("parameter", "calculatedParameter", "input", "output", "local")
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
_PY_TYPE = {"Real": float, "Integer": int, "Boolean": bool, "String": str}
_DEFAULT_VALUE = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}

# how setting a variable affects the instance
_SET_FIXED, _SET_TUNABLE, _SET_INPUT, _SET_INPUT_FT = 0, 1, 2, 3

_PHASE_INSTANTIATED = "instantiated"
_PHASE_INIT = "initialization mode"
_PHASE_STEP = "step mode"
_PHASE_TERMINATED = "terminated"

_STATE_MAGIC = b"FTVSTATE1\n"
_STATE_ERROR_MAGIC = b"FTVSTATE-ERROR\n"


class FmuDeclarationError(ValueError):
    """A component's variable table is malformed (raised when the class is defined)."""


class FmuInputError(ValueError):
    """An input or tunable parameter is NaN/inf or outside its declared range.

    The call fails (fmi2Error) but the instance stays usable: nothing was changed.
    """


class FmuUsageError(RuntimeError):
    """The host called a function the instance cannot honour now (the message says why)."""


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
            outside fails the step with a message naming value and range.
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
class _Spec:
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


@dataclass
class FmuState:
    """An FMU state: a deep copy of every non-infrastructure attribute of an instance."""

    model: str | None
    snapshot: dict[str, Any] | None
    error: str | None = None
    blob: bytes | None = None  # serialized form, computed once (size and bytes must agree)


# attributes that a variable may not use (they belong to the FMU machinery)
_RESERVED_ATTRS = frozenset(
    {
        "vars",
        "instance_name",
        "resources",
        "visible",
        "log_queue",
        "guid",
        "author",
        "license",
        "version",
        "copyright",
        "modelName",
        "description",
        "default_experiment",
        "time",
        "core_dir",
        "variables",
        "model_name",
        "state_exclude",
        "log_categories",
    }
)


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
            start = _PY_TYPE[vtype](start)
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
        if v.causality not in ("input", "parameter") or vtype not in ("Real", "Integer"):
            fail("a range is declared on a Real or Integer input or parameter")
        try:
            lo, hi = v.range
            lo = None if lo is None else float(lo)
            hi = None if hi is None else float(hi)
        except (TypeError, ValueError):
            fail(f"range {v.range!r} is not (min, max) with None for an open side")
        if lo is not None and hi is not None and not lo <= hi:
            fail(f"range {v.range!r} has min > max")
        if (lo is not None and start < lo) or (hi is not None and start > hi):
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


def _check_dependency_names(cls: type, model: str, specs: list[_Spec]) -> None:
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


def _compile_table(cls: type) -> tuple[_Spec, ...]:
    """Check a component's ``variables`` and complete them; raise FmuDeclarationError."""
    model = cls.__dict__.get("model_name") or cls.__name__
    specs: list[_Spec] = []
    names: set[str] = set()
    attrs: set[str] = set()
    reserved = set(_RESERVED_ATTRS) | {n for n in dir(FtvSlave) if not n.startswith("__")}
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
            _Spec(vr=vr, name=v.name, attr=attr, causality=v.causality, variability=variability,
                  type=vtype, start=start, initial=initial, unit=unit, display_unit=display_unit,
                  description=v.description.strip(), depends_on=depends_on,
                  initial_depends_on=init_deps, lo=lo, hi=hi, items=items)
        )  # fmt: skip
    _check_dependency_names(cls, model, specs)
    return tuple(specs)


class FtvSlave(Fmi2Slave):
    """Base of every ftv FMU class: declare ``variables`` and the hooks; see module doc."""

    #: the FMU's variables (connectors and parameters), in value-reference order
    variables: ClassVar[tuple[Var, ...]] = ()
    #: FMU modelName and modelIdentifier (default: the class name); a C identifier
    model_name: ClassVar[str | None] = None
    #: FMU description (the modelDescription's description attribute)
    description: ClassVar[str | None] = None
    author: ClassVar[str | None] = None
    version: ClassVar[str | None] = None
    license: ClassVar[str | None] = None
    copyright: ClassVar[str | None] = None
    #: DefaultExperiment of the FMU
    default_experiment: ClassVar[Experiment | None] = None
    #: attributes kept out of the FMU state (large and constant after setup/initialize)
    state_exclude: ClassVar[tuple[str, ...]] = ()

    _ftv_table: ClassVar[tuple[_Spec, ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        name = cls.__dict__.get("model_name") or cls.__name__
        if not name.isidentifier() or not name.isascii():
            raise FmuDeclarationError(
                f"FMU class {cls.__qualname__}: model name {name!r} must be a C identifier "
                "(letters, digits, _), since it is the FMU's modelIdentifier"
            )
        cls._ftv_model_name = name
        base = cls.__mro__[1]
        if "variables" not in cls.__dict__ and base.__dict__.get("_ftv_table"):
            # a subclass that declares no variables of its own (the FMU's entry class, made
            # again at every instantiation by pythonfmu): the base's checked table, once
            # its own attributes are known not to shadow a variable's
            clash = sorted({s.attr for s in base._ftv_table} & set(cls.__dict__))
            if clash:
                raise FmuDeclarationError(
                    f"FMU class {cls.__qualname__} ({name}): attribute(s) {clash} of the class "
                    "shadow variables of its base class's table"
                )
            cls._ftv_table = base._ftv_table
        else:
            cls._ftv_table = _compile_table(cls) if cls.variables else ()
        cls._ftv_index()

    @classmethod
    def _ftv_index(cls) -> None:
        """Lookup tables of the variable table, per type, for the FMI get/set calls."""
        table = cls._ftv_table
        cls._ftv_by_vr = {s.vr: s for s in table}
        cls._ftv_by_name = {s.name: s for s in table}
        feedthrough = {d for s in table for d in s.depends_on}
        get: dict[str, dict[int, str]] = {t: {} for t in _PY_TYPE}
        put: dict[str, dict[int, tuple[str, int]]] = {t: {} for t in _PY_TYPE}
        for s in table:
            get[s.type][s.vr] = s.attr
            if s.causality == "parameter":
                kind = _SET_TUNABLE if s.variability == "tunable" else _SET_FIXED
            elif s.causality == "input":
                kind = _SET_INPUT_FT if s.name in feedthrough else _SET_INPUT
            else:
                continue
            put[s.type][s.vr] = (s.attr, kind)
        cls._ftv_get = get
        cls._ftv_put = put
        #: per type, value-reference arrays -> what reading them needs (_ftv_read_plan)
        #: and what writing them does ((attributes, kinds) or False): a host reads and
        #: writes the same few arrays every step
        cls._ftv_read_plans = {t: {} for t in _PY_TYPE}
        cls._ftv_write_plans = {t: {} for t in _PY_TYPE}
        cls._ftv_computed = frozenset(s.vr for s in table if s.computed)
        inputs = {s.name for s in table if s.causality == "input"}
        outs = [s for s in table if s.causality == "output"]
        #: per phase, the outputs ``state_outputs`` computes (none without the hook)
        cls._ftv_state_only = {
            _PHASE_STEP: frozenset(s.vr for s in outs if not s.depends_on),
            _PHASE_INIT: frozenset(
                s.vr
                for s in outs
                if s.initial_depends_on is not None and inputs.isdisjoint(s.initial_depends_on)
            ),
        } if cls.state_outputs is not None else {}  # fmt: skip
        cls._ftv_real_inputs = tuple(
            (s.attr, s.name, s.lo, s.hi, s)
            for s in table
            if s.causality == "input" and s.type == "Real"
        )
        cls._ftv_ranged_inputs = tuple(
            (s.attr, s.lo, s.hi, s)
            for s in table
            if s.causality == "input" and s.type == "Integer" and (s.lo, s.hi) != (None, None)
        )
        cls._ftv_params = tuple(s for s in table if s.causality == "parameter")

    # ------------------------------------------------------------------ life cycle
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        cls = type(self)
        self.modelName = cls._ftv_model_name
        self.description = cls.description
        self.default_experiment = cls.default_experiment
        for s in cls._ftv_table:
            value = s.start if s.start is not None else _DEFAULT_VALUE[s.type]
            setattr(self, s.attr, value)
        self._ftv_infra = frozenset(self.__dict__) - {s.attr for s in cls._ftv_table}
        self._ftv_infra |= {"_ftv_infra", *cls.state_exclude}
        # state (saved by fmi2GetFMUstate, with every attribute the component adds)
        self.time = 0.0
        self._ftv_t0 = 0.0
        self._ftv_stop: float | None = None
        self._ftv_phase = _PHASE_INSTANTIATED
        self._ftv_failed: str | None = None
        self._ftv_stale = True
        #: the outputs that depend on no input are up to date (``state_outputs``)
        self._ftv_state_fresh = False
        self._ftv_need_init = True
        self._ftv_params_changed = False
        try:
            self.setup()
        except BaseException as exc:
            raise RuntimeError(
                f"{self.modelName} instance {self.instance_name!r}: setup failed: {_describe(exc)}"
            ) from exc

    # hooks -------------------------------------------------------------------------
    def setup(self) -> None:
        """Once per instance at instantiation: load data, build constant objects."""

    def initialize(self, t0: float) -> None:
        """Set the internal state from the parameters (and inputs) at time ``t0``."""

    def outputs(self, t: float) -> None:
        """Compute the outputs (and locals) at ``t`` from state, inputs, parameters."""

    #: optional hook ``state_outputs(self, t)``: compute only the outputs that depend on no
    #: input (``depends_on=()``; at initialization, an ``initial_depends_on`` naming no
    #: input), to exactly the values ``outputs`` gives them. A host that reads only those
    #: (a Gauss-Seidel master reads them before it sets the inputs) is then not charged
    #: the whole ``outputs``; without it ``outputs`` serves every read
    state_outputs = None

    def step(self, t: float, dt: float) -> None:
        """Advance the internal state from ``t`` to ``t + dt``."""

    def parameters_changed(self) -> None:
        """A tunable parameter was set after initialization (called before next use)."""

    # helpers for components ----------------------------------------------------------
    @property
    def core_dir(self) -> Path:
        """Directory of the physics-core package this class runs from (data live there)."""
        root = __package__.split(".")[0] if __package__ else __name__.split(".")[0]
        return Path(sys.modules[root].__file__).resolve().parent

    def log_info(self, msg: str) -> None:
        """A debug-level log message (shown when the host enables debug logging)."""
        self.log(self._ftv_prefix("") + msg, Fmi2Status.ok, "logAll")

    def log_warning(self, msg: str) -> None:
        """A warning (the call returns fmi2Warning through the ftv shim)."""
        self.log(self._ftv_prefix("") + msg, Fmi2Status.warning, "logStatusWarning")

    # ------------------------------------------------------------------ error reporting
    def _ftv_prefix(self, where: str) -> str:
        w = f", {where}" if where else ""
        return f"{self.modelName} instance {self.instance_name!r}{w} at t={self.time!r} s: "

    def _ftv_report(self, where: str, exc: BaseException | str) -> None:
        """Log an error (never raises): model, instance, FMI function, time, exception."""
        try:
            detail = exc if isinstance(exc, str) else _describe(exc)
            self.log(self._ftv_prefix(where) + detail, Fmi2Status.error, "logStatusError")
            if isinstance(exc, BaseException) and not isinstance(
                exc, FmuInputError | FmuUsageError
            ):
                tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
                self.log(self._ftv_prefix(where) + "traceback:\n" + tb, Fmi2Status.ok, "logAll")
        except BaseException:  # pragma: no cover - logging must never raise
            pass

    # ------------------------------------------------------------------ FMI entry points
    def setup_experiment(
        self, start_time: float, stop_time: float | None = None, tolerance: float | None = None
    ) -> None:
        try:
            self.time = float(start_time)
            self._ftv_t0 = float(start_time)
            self._ftv_stop = None if stop_time is None else float(stop_time)
        except BaseException as exc:
            self._ftv_report("fmi2SetupExperiment", exc)

    def enter_initialization_mode(self) -> None:
        try:
            self._ftv_phase = _PHASE_INIT
            self._ftv_need_init = True
            self._ftv_stale = True
            self._ftv_state_fresh = False
        except BaseException as exc:
            self._ftv_report("fmi2EnterInitializationMode", exc)

    def exit_initialization_mode(self) -> None:
        where = "fmi2ExitInitializationMode"
        try:
            if self._ftv_phase != _PHASE_INIT:
                raise FmuUsageError(f"called in {self._ftv_phase}")
            if self._ftv_need_init:
                self._ftv_initialize()
            self._ftv_check_inputs()
            self.outputs(self.time)
            self._ftv_stale = False
            self._ftv_state_fresh = True
            self._ftv_phase = _PHASE_STEP
        except FmuUsageError as exc:
            self._ftv_report(where, exc)
        except BaseException as exc:
            self._ftv_phase = _PHASE_STEP
            self._ftv_failed = f"{where} failed: {_describe(exc)}"
            self._ftv_report(where, exc)

    def do_step(self, current_time: float, step_size: float) -> bool:
        where = "fmi2DoStep"
        try:
            if self._ftv_failed:
                raise FmuUsageError(
                    f"the instance failed earlier ({self._ftv_failed}); restore a saved "
                    "state (fmi2SetFMUstate) or reset the instance (fmi2Reset)"
                )
            if self._ftv_phase != _PHASE_STEP:
                raise FmuUsageError(
                    f"called in {self._ftv_phase}; call it after fmi2ExitInitializationMode"
                )
            if not step_size > 0.0 or not math.isfinite(step_size):
                raise FmuUsageError(f"communication step size {step_size!r} s is not > 0")
            if self._ftv_params_changed:
                self._ftv_apply_parameters()
            self._ftv_check_inputs()
        except BaseException as exc:
            if not isinstance(exc, FmuInputError | FmuUsageError):
                self._ftv_failed = f"{where} at t={current_time!r} s failed: {_describe(exc)}"
            self._ftv_report(where, exc)
            return False
        try:
            self.time = float(current_time)
            self.step(self.time, float(step_size))
            self.time = float(current_time) + float(step_size)
            # the outputs are computed when first read (at the new instant, from the
            # inputs the host sets then): a Gauss-Seidel master sets new inputs before it
            # reads the feed-through outputs, so computing them here would be wasted
            self._ftv_stale = True
            self._ftv_state_fresh = False
            return True
        except BaseException as exc:
            self._ftv_failed = f"{where} from t={current_time!r} s failed: {_describe(exc)}"
            self._ftv_report(where, exc)
            return False

    def terminate(self) -> None:
        self._ftv_phase = _PHASE_TERMINATED

    # --------------------------------------------------------------- internal transitions
    def _ftv_initialize(self) -> None:
        """Check parameters and inputs, then run ``initialize`` (raises)."""
        self._ftv_check_parameters(self._ftv_params)
        self._ftv_check_inputs()
        self.initialize(self.time)
        self._ftv_need_init = False
        self._ftv_params_changed = False
        self._ftv_stale = True
        self._ftv_state_fresh = False

    def _ftv_apply_parameters(self) -> None:
        self._ftv_check_parameters([s for s in self._ftv_params if s.variability == "tunable"])
        self._ftv_params_changed = False
        self.parameters_changed()

    def _ftv_check_parameters(self, specs) -> None:
        for s in specs:
            v = getattr(self, s.attr)
            if s.type == "Real" and not math.isfinite(v):
                raise FmuInputError(
                    f"parameter {s.name!r} is {v!r}; it must be a finite number in {s.unit}"
                )
            if (s.lo is not None and v < s.lo) or (s.hi is not None and v > s.hi):
                bound = _snap_to_bound(v, s.lo, s.hi) if s.type == "Real" else None
                if bound is None:
                    raise FmuInputError(
                        f"parameter {s.name!r} = {v!r}"
                        + (f" {s.unit}" if s.unit else "")
                        + f" is outside its range {s.range_text()}"
                    )
                setattr(self, s.attr, bound)

    def _ftv_check_inputs(self) -> None:
        isfinite = math.isfinite
        for attr, name, lo, hi, s in self._ftv_real_inputs:
            v = getattr(self, attr)
            if not isfinite(v):
                raise FmuInputError(
                    f"input {name!r} is {v!r}; every input must be a finite number "
                    f"(in {s.unit}); check the connection that feeds it"
                )
            if (lo is not None and v < lo) or (hi is not None and v > hi):
                bound = _snap_to_bound(v, lo, hi)
                if bound is None:
                    raise FmuInputError(
                        f"input {name!r} = {v!r} {s.unit} is outside its range {s.range_text()}"
                    )
                setattr(self, attr, bound)  # a rounding of the bound is the bound
        for attr, lo, hi, s in self._ftv_ranged_inputs:
            v = getattr(self, attr)
            if (lo is not None and v < lo) or (hi is not None and v > hi):
                raise FmuInputError(
                    f"input {s.name!r} = {v!r} is outside its range {s.range_text()}"
                )

    def _ftv_refresh(self, state_only: bool = False) -> None:
        """Bring the outputs up to date with the inputs/parameters set since (raises);
        ``state_only``: only those that depend on no input (``state_outputs``), the others
        stay stale."""
        if self._ftv_phase == _PHASE_INIT:
            if self._ftv_need_init:
                self._ftv_initialize()
        elif self._ftv_params_changed:
            self._ftv_apply_parameters()
        if state_only:
            self.state_outputs(self.time)
        else:
            self._ftv_check_inputs()
            self.outputs(self.time)
            self._ftv_stale = False
        self._ftv_state_fresh = True

    # ------------------------------------------------------------------ get / set
    def _ftv_bad_vr(self, vr: int, type_name: str, setting: bool) -> str:
        s = self._ftv_by_vr.get(vr)
        if s is None:
            return f"there is no variable with valueReference {vr}"
        if s.type != type_name:
            return f"valueReference {vr} is {s.type} variable {s.name!r}, not a {type_name}"
        if setting:
            return f"variable {s.name!r} is an {s.causality}; it cannot be set"
        return f"valueReference {vr} cannot be read"  # pragma: no cover

    def _ftv_read_plan(self, type_name: str, key: tuple):
        """What a read of the value references ``key`` needs, worked out once per array
        a host reads (it reads the same few every step): (does it read a computed output,
        the phases in which ``state_outputs`` alone computes every one it reads, a getter
        of all of them or False)."""
        info = self._ftv_read_plans[type_name].get(key)
        if info is None:
            computed = self._ftv_computed.intersection(key)
            state_ok = frozenset(
                phase for phase, state in self._ftv_state_only.items()
                if state and state.issuperset(computed)
            )  # fmt: skip
            getters = self._ftv_get[type_name]
            info = (bool(computed), state_ok, _read_plan([getters.get(vr) for vr in key]))
            _keep_plan(self._ftv_read_plans[type_name], key, info)
        return info

    def _ftv_read(self, vrs, type_name: str, where: str, conv, bad):
        getters = self._ftv_get[type_name]
        reads_computed, state_ok, plan = self._ftv_read_plan(type_name, tuple(vrs))
        fresh = True
        if reads_computed and self._ftv_stale and self._ftv_phase in (_PHASE_INIT, _PHASE_STEP):
            # never hand out outputs that were not computed from the current inputs:
            # a failed instance, or a failed computation, gives an error (and NaN).
            # ``outputs`` changes no state, so a failure there does not fail the
            # instance: the outputs stay stale and the next read computes them again
            # (a trim may step back to inputs the component accepts)
            if self._ftv_failed:
                fresh = False
                self._ftv_report(
                    where,
                    f"the instance failed earlier ({self._ftv_failed}); its outputs are "
                    "not up to date",
                )
            else:
                try:
                    if self._ftv_phase in state_ok:
                        if not self._ftv_state_fresh:
                            self._ftv_refresh(state_only=True)
                    else:
                        self._ftv_refresh()
                except BaseException as exc:
                    fresh = False
                    self._ftv_report(where, exc)
        if fresh and plan:
            try:
                return list(map(conv, plan(self)))
            except BaseException:  # noqa: S110 - the loop below names the bad value
                pass
        out = []
        for vr in vrs:
            attr = getters.get(vr)
            if attr is None:
                self._ftv_report(where, self._ftv_bad_vr(vr, type_name, False))
                out.append(bad)
            elif not fresh and vr in self._ftv_computed:
                out.append(bad)
            else:
                try:
                    out.append(conv(getattr(self, attr)))
                except BaseException as exc:
                    s = self._ftv_by_vr[vr]
                    self._ftv_report(
                        where, f"{s.name!r} holds {getattr(self, attr)!r}: {_describe(exc)}"
                    )
                    out.append(bad)
        return out

    def _ftv_write(self, vrs, values, type_name: str, where: str, conv) -> None:
        """fmi2Set*: a value-reference array written before takes its prepared plan (its
        attributes, and what kinds of variable it sets: the flags are raised once); a new
        or refused one, or a value that does not convert, goes value by value
        (``_ftv_write_each``, which names what is wrong)."""
        key = tuple(vrs)
        plan = self._ftv_write_plans[type_name].get(key)
        if plan is None:
            put = self._ftv_put[type_name]
            entries = [put.get(vr) for vr in key]
            plan = False
            if None not in entries:
                plan = (tuple(a for a, _ in entries), frozenset(k for _, k in entries))
            _keep_plan(self._ftv_write_plans[type_name], key, plan)
        phase = self._ftv_phase
        if not plan or len(values) != len(key):
            return self._ftv_write_each(vrs, values, type_name, where, conv)
        attrs, kinds = plan
        if _SET_FIXED in kinds and phase in (_PHASE_STEP, _PHASE_TERMINATED):
            return self._ftv_write_each(vrs, values, type_name, where, conv)
        try:
            converted = [conv(v) for v in values]
        except BaseException:
            return self._ftv_write_each(vrs, values, type_name, where, conv)
        for attr, value in zip(attrs, converted):
            setattr(self, attr, value)
        self._ftv_written(kinds, phase)

    def _ftv_written(self, kinds, phase: str) -> None:
        """What a write of variables of ``kinds`` (_SET_*) in ``phase`` makes stale."""
        if phase != _PHASE_STEP:
            self._ftv_need_init = True
            self._ftv_stale = True
            self._ftv_state_fresh = False
        else:
            if _SET_INPUT_FT in kinds:  # the state-only outputs stay up to date
                self._ftv_stale = True
            if _SET_TUNABLE in kinds:
                self._ftv_params_changed = True
                self._ftv_stale = True
                self._ftv_state_fresh = False

    def _ftv_write_each(self, vrs, values, type_name: str, where: str, conv) -> None:
        try:
            setters = self._ftv_put[type_name]
            phase = self._ftv_phase
            for vr, value in zip(vrs, values, strict=True):
                entry = setters.get(vr)
                if entry is None:
                    raise FmuUsageError(self._ftv_bad_vr(vr, type_name, True))
                attr, kind = entry
                if kind == _SET_FIXED and phase in (_PHASE_STEP, _PHASE_TERMINATED):
                    name = self._ftv_by_vr[vr].name
                    raise FmuUsageError(
                        f"parameter {name!r} is fixed: set it before "
                        f"fmi2ExitInitializationMode (the instance is in {phase})"
                    )
                setattr(self, attr, conv(value))
                self._ftv_written((kind,), phase)
        except BaseException as exc:
            self._ftv_report(where, exc)

    def get_real(self, vrs):
        return self._ftv_read(vrs, "Real", "fmi2GetReal", float, math.nan)

    def get_integer(self, vrs):
        return self._ftv_read(vrs, "Integer", "fmi2GetInteger", int, 0)

    def get_boolean(self, vrs):
        return self._ftv_read(vrs, "Boolean", "fmi2GetBoolean", bool, False)

    def get_string(self, vrs):
        return self._ftv_read(vrs, "String", "fmi2GetString", str, "")

    def set_real(self, vrs, values):
        self._ftv_write(vrs, values, "Real", "fmi2SetReal", float)

    def set_integer(self, vrs, values):
        self._ftv_write(vrs, values, "Integer", "fmi2SetInteger", int)

    def set_boolean(self, vrs, values):
        self._ftv_write(vrs, values, "Boolean", "fmi2SetBoolean", bool)

    def set_string(self, vrs, values):
        self._ftv_write(vrs, values, "String", "fmi2SetString", str)

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> FmuState:
        try:
            infra = self._ftv_infra
            snap = {k: v for k, v in self.__dict__.items() if k not in infra}
            return FmuState(self.modelName, copy.deepcopy(snap, {id(self): self}))
        except BaseException as exc:
            self._ftv_report("fmi2GetFMUstate", exc)
            return FmuState(self.modelName, None, f"saving the state failed: {_describe(exc)}")

    def _set_fmu_state(self, state: FmuState) -> None:
        try:
            if not isinstance(state, FmuState):
                raise FmuUsageError(f"{type(state).__name__} is not an FMU state of this FMU")
            if state.error is not None or state.snapshot is None:
                raise FmuUsageError(f"the FMU state is unusable: {state.error}")
            if state.model != self.modelName:
                raise FmuUsageError(f"the FMU state belongs to FMU {state.model!r}")
            new = copy.deepcopy(state.snapshot, {id(self): self})
            infra = self._ftv_infra
            for k in [k for k in self.__dict__ if k not in infra and k not in new]:
                del self.__dict__[k]
            self.__dict__.update(new)
        except BaseException as exc:
            self._ftv_report("fmi2SetFMUstate", exc)

    @staticmethod
    def _fmu_state_to_bytes(state: FmuState) -> bytes:
        try:
            if state.blob is None:
                if state.error is not None or state.snapshot is None:
                    state.blob = _STATE_ERROR_MAGIC + str(state.error).encode()
                else:
                    payload = (state.model, state.snapshot)
                    state.blob = _STATE_MAGIC + pickle.dumps(payload, pickle.HIGHEST_PROTOCOL)
            return state.blob
        except BaseException as exc:
            return _STATE_ERROR_MAGIC + f"serializing failed: {_describe(exc)}".encode()

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> FmuState:
        try:
            data = bytes(data)
            if data.startswith(_STATE_ERROR_MAGIC):
                return FmuState(None, None, data[len(_STATE_ERROR_MAGIC) :].decode())
            if not data.startswith(_STATE_MAGIC):
                return FmuState(None, None, "the bytes are not a serialized ftv FMU state")
            model, snapshot = pickle.loads(data[len(_STATE_MAGIC) :])
            return FmuState(model, snapshot)
        except BaseException as exc:
            return FmuState(None, None, f"de-serializing failed: {_describe(exc)}")

    # ------------------------------------------------------------------ model description
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """The modelDescription.xml tree (ftv.fmi.build post-processes it)."""
        return model_description(type(self), model_options or {})


def _keep_plan(plans: dict, key: tuple, plan) -> None:
    """Keep a read/write plan of a value-reference array, for the first 256 arrays (a host
    uses a few, every step; one that sends ever new ones has them worked out each time)."""
    if len(plans) < 256:
        plans[key] = plan


def _read_plan(attrs: list[str | None]):
    """A getter of two or more attributes ``attrs`` as a tuple, or False if one is None
    (no such variable of the type read: the per-variable path reports it)."""
    if len(attrs) < 2 or None in attrs:
        return False
    return attrgetter(*attrs)


def bound_tolerance(bound: float, scale: float = 0.0) -> float:
    """How far outside a declared bound a Real is still taken as the bound itself.

    The larger of 4 float64 ulps (a master's coupling or fixed-point iteration) and half a
    float32 ulp of the bound (a value that went through single precision, e.g.
    ``float32(1.0)`` read back as 1.0000000149011612 in a master that stores its
    connectors as float32). The ulps are those of the larger of the bound and ``scale``,
    the magnitude of the values near it (:func:`_snap_to_bound`: the range's larger
    bound, 1 for a range that only has a bound of 0): a value near a bound of 0 is the
    difference of values of that magnitude, so a fixed point converging on ``ms_total =
    0`` of a range [0, 0.29] lands at -1.8e-17, 4 ulps of 0 (2e-323) would refuse it.
    Symmetric on both sides of the bound.
    """
    b = abs(float(bound))
    _, e = math.frexp(b)  # b = m 2**e, 0.5 <= m < 1
    half_ulp32 = 2.0 ** (max(e, -125) - 25) if b > 0.0 else 2.0**-150
    return max(4.0 * math.ulp(max(b, abs(float(scale)))), half_ulp32)


def _snap_to_bound(v: float, lo: float | None, hi: float | None) -> float | None:
    """The bound ``v`` rounds to (see :func:`bound_tolerance`), or None if it is outside."""
    scale = max(abs(lo or 0.0), abs(hi or 0.0)) or 1.0
    if lo is not None and v < lo and lo - v <= bound_tolerance(lo, scale):
        return lo
    if hi is not None and v > hi and v - hi <= bound_tolerance(hi, scale):
        return hi
    return None


def _describe(exc: BaseException) -> str:
    """``Type: message (file:line in function)`` of an exception's innermost frame."""
    text = f"{type(exc).__name__}: {exc}"
    if isinstance(exc, FmuInputError | FmuUsageError):
        return str(exc)
    tb = traceback.extract_tb(exc.__traceback__) if exc.__traceback__ else None
    if tb:
        frame = tb[-1]
        text += f" (at {Path(frame.filename).name}:{frame.lineno} in {frame.name})"
    return text


def _md_root(cls: type[FtvSlave], model_options: dict[str, str]) -> Element:
    """The fmiModelDescription element with its attributes and the CoSimulation element."""
    from pythonfmu.fmi2slave import FMI2_MODEL_OPTIONS

    name = cls._ftv_model_name
    attrib = {
        "fmiVersion": "2.0",
        "modelName": name,
        "guid": "{00000000-0000-0000-0000-000000000000}",
        "generationTool": f"ftv.fmi (PythonFMU {PYTHONFMU_VERSION})",
        "variableNamingConvention": "structured",
    }
    for key in ("description", "author", "version", "license", "copyright"):
        value = getattr(cls, key, None)
        if value:
            attrib[key] = str(value)
    root = Element("fmiModelDescription", attrib)

    options = {o.name: str(model_options.get(o.name, o.value)).lower() for o in FMI2_MODEL_OPTIONS}
    options.update(
        needsExecutionTool="false",
        canGetAndSetFMUstate="true",
        canSerializeFMUstate="true",
        modelIdentifier=name,
        canNotUseMemoryManagementFunctions="true",
    )
    SubElement(root, "CoSimulation", options)
    return root


def _md_unit_definitions(root: Element, table) -> None:
    """UnitDefinitions: every unit the variables use, with its SI base and display units."""
    used = sorted({s.unit for s in table if s.unit is not None})
    if not used:
        return
    defs = SubElement(root, "UnitDefinitions")
    for unit in used:
        exps, factor, offset = UNITS[unit]
        u = SubElement(defs, "Unit", {"name": unit})
        base = {k: str(exps[k]) for k in BASE_UNITS if exps.get(k)}
        if factor != 1.0:
            base["factor"] = fmt(factor)
        if offset != 0.0:
            base["offset"] = fmt(offset)
        SubElement(u, "BaseUnit", base)
        for dname, (dfactor, doffset) in DISPLAY_UNITS.get(unit, {}).items():
            d = {"name": dname, "factor": fmt(dfactor)}
            if doffset != 0.0:
                d["offset"] = fmt(doffset)
            SubElement(u, "DisplayUnit", d)


def _md_type_definitions(root: Element, table, name: str) -> None:
    """TypeDefinitions: one Enumeration per variable with items."""
    enums = [s for s in table if s.items]
    if not enums:
        return
    types = SubElement(root, "TypeDefinitions")
    for s in enums:
        st = SubElement(types, "SimpleType", {"name": f"{name}.{s.name}"})
        en = SubElement(st, "Enumeration")
        for k, item in enumerate(s.items, start=1):
            SubElement(en, "Item", {"name": item, "value": str(k)})


def _md_experiment(root: Element, cls: type[FtvSlave]) -> None:
    """LogCategories and the DefaultExperiment."""
    cats = SubElement(root, "LogCategories")
    for cat, text in cls.log_categories.items():
        SubElement(cats, "Category", {"name": cat, "description": text})
    de = cls.default_experiment
    if de is not None:
        d = {"startTime": fmt(de.start)}
        if de.stop is not None:
            d["stopTime"] = fmt(de.stop)
        if de.tolerance is not None:
            d["tolerance"] = fmt(de.tolerance)
        if de.step is not None:
            d["stepSize"] = fmt(de.step)
        SubElement(root, "DefaultExperiment", d)


def _md_type_attributes(s: _Spec) -> dict[str, str]:
    """The attributes of a ScalarVariable's type element: unit, min, max, start."""
    t: dict[str, str] = {}
    if s.type == "Real":
        t["unit"] = s.unit
        if s.display_unit:
            t["displayUnit"] = s.display_unit
    if s.lo is not None:
        t["min"] = fmt(s.lo) if s.type == "Real" else str(int(s.lo))
    if s.hi is not None:
        t["max"] = fmt(s.hi) if s.type == "Real" else str(int(s.hi))
    if s.start is not None:
        if s.type == "Real":
            t["start"] = fmt(s.start)
        elif s.type == "Boolean":
            t["start"] = "true" if s.start else "false"
        else:
            t["start"] = str(s.start)
    return t


def _md_model_variables(root: Element, table, name: str) -> None:
    mv = SubElement(root, "ModelVariables")
    for s in table:
        sv = {
            "name": s.name,
            "valueReference": str(s.vr),
            "description": s.description,
            "causality": s.causality,
            "variability": s.variability,
        }
        if s.initial is not None:
            sv["initial"] = s.initial
        node = SubElement(mv, "ScalarVariable", sv)
        t = _md_type_attributes(s)
        if s.items:
            SubElement(node, "Enumeration", {"declaredType": f"{name}.{s.name}", **t})
        else:
            SubElement(node, s.type, t)


def _md_model_structure(root: Element, table) -> None:
    """ModelStructure: the outputs' direct feed-through and the initial unknowns."""
    structure = SubElement(root, "ModelStructure")
    index = {s.name: s.vr + 1 for s in table}
    outputs = [s for s in table if s.causality == "output"]
    if outputs:
        node = SubElement(structure, "Outputs")
        for s in outputs:
            deps = " ".join(str(i) for i in sorted(index[d] for d in s.depends_on))
            SubElement(node, "Unknown", {"index": str(index[s.name]), "dependencies": deps})
    initial = [
        s
        for s in table
        if (s.causality == "output" and s.initial in ("calculated", "approx"))
        or s.causality == "calculatedParameter"
    ]
    if initial:
        node = SubElement(structure, "InitialUnknowns")
        for s in initial:
            u = {"index": str(index[s.name])}
            if s.initial_depends_on is not None:
                deps = set(s.initial_depends_on) | set(s.depends_on)
                u["dependencies"] = " ".join(str(i) for i in sorted(index[d] for d in deps))
            SubElement(node, "Unknown", u)


def model_description(cls: type[FtvSlave], model_options: dict[str, str]) -> Element:
    """Build the FMI 2.0 modelDescription tree of an FtvSlave class (its elements in the
    order the standard's schema requires)."""
    table, name = cls._ftv_table, cls._ftv_model_name
    root = _md_root(cls, model_options)
    _md_unit_definitions(root, table)
    _md_type_definitions(root, table, name)
    _md_experiment(root, cls)
    _md_model_variables(root, table, name)
    _md_model_structure(root, table)
    return root


def probe_dependencies(cls: type[FtvSlave], resources: str | None = None) -> list[str]:
    """Problems with ``cls``'s declared direct feed-through, found by perturbing inputs.

    Instantiates the class outside any FMU, initializes it with the start values, then
    perturbs each input in turn and recomputes the outputs without stepping: an output
    that changes must list that input in ``depends_on``. Returns the problems (empty if
    none); an input that does not move a declared output is not a problem (a dead zone
    may hide it at the start values).
    """
    problems: list[str] = []
    model = cls._ftv_model_name
    inst = cls(instance_name="dependency-probe", resources=resources or ".")
    inst.setup_experiment(0.0 if cls.default_experiment is None else cls.default_experiment.start)
    inst.enter_initialization_mode()
    inst.exit_initialization_mode()
    errors = [m.msg for m in inst.log_queue if m.status >= Fmi2Status.error]
    if errors or inst._ftv_failed:
        return [f"{model}: initialization with the start values fails: {'; '.join(errors)}"]
    outs = [s for s in cls._ftv_table if s.causality == "output"]

    def values() -> list[Any]:
        return [getattr(inst, s.attr) for s in outs]

    try:
        inst.outputs(inst.time)
        base = values()
    except BaseException as exc:
        return [f"{model}: outputs() fails at the start values: {_describe(exc)}"]
    saved = inst._get_fmu_state()
    for s in cls._ftv_table:
        if s.causality != "input" or s.type == "String":
            continue
        v = getattr(inst, s.attr)
        if s.type == "Boolean":
            new = not v
        else:
            delta = 1e-3 * max(1.0, abs(float(v))) if s.type == "Real" else 1
            new = v + delta
            if s.hi is not None and new > s.hi:
                new = v - delta
            if s.lo is not None and new < s.lo:
                continue
        setattr(inst, s.attr, new)
        try:
            inst.outputs(inst.time)
            moved = values()
        except BaseException as exc:
            problems.append(
                f"{model}: outputs() fails with input {s.name!r} = {new!r}: {_describe(exc)}"
            )
            inst._set_fmu_state(saved)
            continue
        for o, a, b in zip(outs, base, moved, strict=True):
            same = a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))
            if not same and s.name not in o.depends_on:
                problems.append(
                    f"{model}: output {o.name!r} changes when input {s.name!r} changes "
                    f"(without a step) but does not declare it in depends_on"
                )
        inst._set_fmu_state(saved)
    return problems
