"""The component contract: a class declares its variables and hooks, independent of FMI.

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

:class:`Component` is no FMU by itself: an FMI adapter derives from it and its standard's
base class (:class:`~.fmi2slave.FtvSlave`: FMI 2.0 over pythonfmu; an FMI 3.0 adapter would
be its sibling) and provides ``modelName``, ``instance_name``, the log and
``_ftv_report(where, exc)``; the contract holds the table, its lookups, the instance state
and its transitions (initialize, apply parameters, refresh the outputs).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, ClassVar

from .checks import check_inputs, check_parameters
from .errors import FmuDeclarationError, describe
from .variables import DEFAULT_VALUE, PY_TYPE, Experiment, Var, VarSpec, compile_table

#: the contract (its adapters also use the phases and the kinds of set below)
__all__ = ["CONTRACT_ATTRS", "Component"]

# how setting a variable affects the instance
SET_FIXED, SET_TUNABLE, SET_INPUT, SET_INPUT_FT = 0, 1, 2, 3

PHASE_INSTANTIATED = "instantiated"
PHASE_INIT = "initialization mode"
PHASE_STEP = "step mode"
PHASE_TERMINATED = "terminated"

#: attributes that a variable may not use: the contract's own (an adapter adds its FMI
#: base class's, and every name its class defines)
CONTRACT_ATTRS = frozenset(
    "author license version copyright description default_experiment time core_dir "
    "variables model_name state_exclude stateless init_inputs".split()
)


class Component:
    """A component: declare ``variables`` and the hooks; see the module doc."""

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
    #: True: the outputs are a function of the current inputs and parameters only (no
    #: state, no memory of earlier inputs or steps): a master may skip saving, restoring
    #: and re-stepping the FMU (FMI 2.0 has no such flag: written to the modelDescription
    #: as the vendor annotation of tool "ftv"; tests/test_stateless.py checks each claim)
    stateless: ClassVar[bool] = False
    #: the inputs (names) that ``initialize`` reads. In initialization mode a write of
    #: any other input makes the outputs stale but runs no ``initialize`` again (a trim
    #: writes every component's inputs at every evaluation); a parameter, or an input
    #: named here, initializes again. None (the default): not declared, every write
    #: initializes again. tests/test_init_inputs.py checks each claim by perturbation
    init_inputs: ClassVar[tuple[str, ...] | None] = None

    _ftv_table: ClassVar[tuple[VarSpec, ...]] = ()
    #: the attribute names no variable may use: the adapter sets its own, once defined
    _ftv_reserved: ClassVar[frozenset[str]] = CONTRACT_ATTRS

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
            cls._ftv_table = compile_table(cls, cls._ftv_reserved) if cls.variables else ()
        cls._ftv_index()

    @classmethod
    def _ftv_index(cls) -> None:
        """Lookup tables of the variable table, per type, for the FMI get/set calls."""
        table = cls._ftv_table
        cls._ftv_by_vr = {s.vr: s for s in table}
        cls._ftv_by_name = {s.name: s for s in table}
        feedthrough = {d for s in table for d in s.depends_on}
        get: dict[str, dict[int, str]] = {t: {} for t in PY_TYPE}
        put: dict[str, dict[int, tuple[str, int]]] = {t: {} for t in PY_TYPE}
        for s in table:
            get[s.type][s.vr] = s.attr
            if s.causality == "parameter":
                kind = SET_TUNABLE if s.variability == "tunable" else SET_FIXED
            elif s.causality == "input":
                kind = SET_INPUT_FT if s.name in feedthrough else SET_INPUT
            else:
                continue
            put[s.type][s.vr] = (s.attr, kind)
        cls._ftv_get = get
        cls._ftv_put = put
        #: per type, value-reference arrays -> what reading them needs (_ftv_read_plan)
        #: and what writing them does ((attributes, kinds) or False): a host reads and
        #: writes the same few arrays every step
        cls._ftv_read_plans = {t: {} for t in PY_TYPE}
        cls._ftv_write_plans = {t: {} for t in PY_TYPE}
        cls._ftv_computed = frozenset(s.vr for s in table if s.computed)
        inputs = {s.name for s in table if s.causality == "input"}
        outs = [s for s in table if s.causality == "output"]
        #: per phase, the outputs ``state_outputs`` computes (none without the hook)
        cls._ftv_state_only = {
            PHASE_STEP: frozenset(s.vr for s in outs if not s.depends_on),
            PHASE_INIT: frozenset(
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
        #: the value references of the inputs ``initialize`` reads (None: every input)
        cls._ftv_init_vrs = _init_vrs(cls, table)

    # ------------------------------------------------------------------ life cycle
    def _ftv_begin(self) -> None:
        """Once per instance, when the adapter's own attributes are set: the start values,
        the attributes that are not state (all there are by now, and ``state_exclude``),
        the state, then ``setup``."""
        cls = type(self)
        for s in cls._ftv_table:
            value = s.start if s.start is not None else DEFAULT_VALUE[s.type]
            setattr(self, s.attr, value)
        self._ftv_infra = frozenset(self.__dict__) - {s.attr for s in cls._ftv_table}
        self._ftv_infra |= {"_ftv_infra", *cls.state_exclude}
        # state (saved by fmi2GetFMUstate, with every attribute the component adds)
        self.time = 0.0
        self._ftv_t0 = 0.0
        self._ftv_stop: float | None = None
        self._ftv_phase = PHASE_INSTANTIATED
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
                f"{self.modelName} instance {self.instance_name!r}: setup failed: {describe(exc)}"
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

    #: the value checks (checks.py), as methods: NaN/inf and the declared ranges
    _ftv_check_parameters = check_parameters
    _ftv_check_inputs = check_inputs

    def _ftv_refresh(self, state_only: bool = False) -> None:
        """Bring the outputs up to date with the inputs/parameters set since (raises);
        ``state_only``: only those that depend on no input (``state_outputs``), the others
        stay stale."""
        if self._ftv_phase == PHASE_INIT:
            if self._ftv_need_init:
                self._ftv_initialize()
        elif self._ftv_params_changed:
            self._ftv_apply_parameters()
        if state_only:
            self.state_outputs(self.time)
        else:
            if self._ftv_pending_inputs or self._ftv_check_all:  # (else nothing to check)
                self._ftv_check_inputs()
            self.outputs(self.time)
            self._ftv_stale = False
        self._ftv_state_fresh = True

    def _ftv_written(self, kinds, phase: str, init: bool = True) -> None:
        """What a write of variables of ``kinds`` (SET_*) in ``phase`` makes stale;
        ``init``: it writes a parameter or an input ``initialize`` reads (``init_inputs``:
        before the step mode, else the outputs alone are stale)."""
        if phase != PHASE_STEP:
            if init:
                self._ftv_need_init = True
            self._ftv_stale = True
            self._ftv_state_fresh = False
        else:
            if SET_INPUT_FT in kinds:  # the state-only outputs stay up to date
                self._ftv_stale = True
            if SET_TUNABLE in kinds:
                self._ftv_params_changed = True
                self._ftv_stale = True
                self._ftv_state_fresh = False


def _init_vrs(cls, table) -> frozenset[int] | None:
    """The value references of ``cls.init_inputs`` (None if not declared); a name that
    is not an input of the table is refused (FmuDeclarationError)."""
    names = cls.init_inputs
    if names is None:
        return None
    inputs = {s.name: s.vr for s in table if s.causality == "input"}
    if isinstance(names, str) or any(n not in inputs for n in names):
        bad = names if isinstance(names, str) else [n for n in names if n not in inputs]
        raise FmuDeclarationError(
            f"FMU class {cls.__qualname__} ({cls._ftv_model_name}): init_inputs {bad!r} "
            "must be a tuple of the names of its inputs (the inputs initialize reads)"
        )
    return frozenset(inputs[n] for n in names)
