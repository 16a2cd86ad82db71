"""What the FMI 2.0 and FMI 3.0 adapters share: an ftv component behind a pythonfmu slave.

:class:`FmiAdapter` is the part of an adapter that does not depend on the standard: the
instance's start (the contract's start values, the checks' bookkeeping), the log and the
error report, fmi*Get/fmi*Set over the variable table (a read of a stale output refreshes
the outputs first; each value-reference array's plan is worked out once), the life cycle
from initialization to a step, and the FMU state. Each adapter
(:class:`~.fmi2slave.FtvSlave` over ``pythonfmu.Fmi2Slave``,
:class:`~.fmi3slave.FtvSlave` over ``pythonfmu3.Fmi3Slave``) derives from it and its
standard's base class, and names what differs: the FMI function names its messages give
(``_ftv_fn``), the log statuses (``_ftv_status``: ok, warning, error) and the type
functions (get_real/get_float64 ...). What the adapters guarantee to a host: see
:mod:`.fmi2slave` (the same for both standards).

Imports neither pythonfmu nor pythonfmu3: an FMU carries only the one of its standard.
"""

from __future__ import annotations

import math
import os
import traceback
from operator import attrgetter, itemgetter, le
from typing import Any, ClassVar, NamedTuple

from .checks import bit_mask, check_tables
from .contract import (
    PHASE_INIT,
    PHASE_STEP,
    PHASE_TERMINATED,
    SET_FIXED,
    SET_TUNABLE,
    Component,
)
from .errors import FmuInputError, FmuUsageError, describe
from .state import FmuState, restore_state, save_state, state_from_bytes, state_to_bytes

__all__ = ["HOST_ATTRS", "FmiAdapter"]

#: the kinds of set (contract) that write a parameter
_SET_PARAMETER = frozenset((SET_FIXED, SET_TUNABLE))

#: attributes the pythonfmu and pythonfmu3 slave instances set, which a variable may not
#: use (the union of both: a component declared for one standard builds for the other)
HOST_ATTRS = frozenset(
    "vars instance_name resources visible log_queue guid modelName log_categories "
    "event_indicators type_definitions units author license version copyright "
    "description default_experiment".split()
)


class FmiAdapter(Component):
    """The standard-independent part of an ftv FMU class (see the module doc)."""

    #: the FMI function names of the standard, by role, for the messages
    _ftv_fn: ClassVar[dict[str, str]] = {}
    #: the standard's log statuses: ok, warning, error
    _ftv_status: ClassVar[tuple[Any, Any, Any]] = (0, 1, 3)
    #: the binary tells the instance its start time before the first step
    _ftv_start_known: ClassVar[bool] = True

    # ------------------------------------------------------------------ start
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)  # the standard's base class (pythonfmu's)
        cls = type(self)
        self.modelName = cls._ftv_model_name
        self.description = cls.description
        self.default_experiment = cls.default_experiment
        #: the reference path: every input and parameter checked at every check point
        #: (:mod:`.checks`), not only those written since, and in initialization mode
        #: every write initializes again (not only those of ``init_inputs``) (not state:
        #: set before the contract takes the attributes there are now as infrastructure)
        self._ftv_check_all = os.environ.get("FTV_FMU_CHECK_ALL") == "1"
        self._ftv_begin()
        # what was written since it was last checked (state): at first, everything
        # (bit masks: :func:`~.checks.bit_mask`)
        self._ftv_pending_params = bit_mask(s.vr for s in cls._ftv_params)
        self._ftv_pending_inputs = bit_mask(range(len(cls._ftv_input_checks)))
        #: the FMU knows its time (state): the next step must start at ``time`` (FMI 2.0:
        #: from fmi2SetupExperiment on; FMI 3.0 over pythonfmu3: from the first step on)
        self._ftv_time_known = cls._ftv_start_known

    @classmethod
    def _ftv_index(cls) -> None:
        """The contract's lookup tables, and what the checks look at
        (:func:`~.checks.check_tables`): the parameter and input checks, and each input
        check's position, which a write of the input notes (``_ftv_pending_inputs``)."""
        super()._ftv_index()
        cls._ftv_param_checks, cls._ftv_input_checks, cls._ftv_input_rank = check_tables(
            cls._ftv_table
        )

    # helpers for components ----------------------------------------------------------
    def log_info(self, msg: str) -> None:
        """A debug-level log message (shown when the host enables debug logging)."""
        self.log(self._ftv_prefix("") + msg, self._ftv_status[0], "logAll")

    def log_warning(self, msg: str) -> None:
        """A warning (the call returns a warning status through the ftv shim)."""
        self.log(self._ftv_prefix("") + msg, self._ftv_status[1], "logStatusWarning")

    # ------------------------------------------------------------------ error reporting
    def _ftv_prefix(self, where: str) -> str:
        w = f", {where}" if where else ""
        return f"{self.modelName} instance {self.instance_name!r}{w} at t={self.time!r} s: "

    def _ftv_report(self, where: str, exc: BaseException | str) -> None:
        """Log an error (never raises): model, instance, FMI function, time, exception."""
        try:
            detail = exc if isinstance(exc, str) else describe(exc)
            self.log(self._ftv_prefix(where) + detail, self._ftv_status[2], "logStatusError")
            if isinstance(exc, BaseException) and not isinstance(
                exc, FmuInputError | FmuUsageError
            ):
                tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
                self.log(
                    self._ftv_prefix(where) + "traceback:\n" + tb, self._ftv_status[0], "logAll"
                )
        except BaseException:  # pragma: no cover - logging must never raise
            pass

    # ------------------------------------------------------------------ life cycle
    def setup_experiment(
        self, start_time: float, stop_time: float | None = None, tolerance: float | None = None
    ) -> None:
        """The start (and stop) time, in s (FMI 2.0: fmi2SetupExperiment)."""
        try:
            self.time = float(start_time)
            self._ftv_t0 = float(start_time)
            self._ftv_stop = None if stop_time is None else float(stop_time)
            self._ftv_time_known = True
        except BaseException as exc:
            self._ftv_report(self._ftv_fn["setup"], exc)

    def enter_initialization_mode(self) -> None:
        try:
            self._ftv_phase = PHASE_INIT
            self._ftv_need_init = True
            self._ftv_stale = True
            self._ftv_state_fresh = False
        except BaseException as exc:
            self._ftv_report(self._ftv_fn["enter_init"], exc)

    def exit_initialization_mode(self) -> None:
        where = self._ftv_fn["exit_init"]
        try:
            if self._ftv_phase != PHASE_INIT:
                raise FmuUsageError(f"called in {self._ftv_phase}")
            if self._ftv_need_init:
                self._ftv_initialize()
            self._ftv_check_inputs()
            self.outputs(self.time)
            self._ftv_stale = False
            self._ftv_state_fresh = True
            self._ftv_phase = PHASE_STEP
        except FmuUsageError as exc:
            self._ftv_report(where, exc)
        except BaseException as exc:
            self._ftv_phase = PHASE_STEP
            self._ftv_failed = f"{where} failed: {describe(exc)}"
            self._ftv_report(where, exc)

    def _ftv_do_step(self, current_time: float, step_size: float) -> bool:
        """A communication step from ``current_time`` (s) over ``step_size`` (s); False if
        it failed (logged). Refused: a failed instance (until a state is restored or it
        is reset), a call out of turn, a step size not > 0, a ``current_time`` that is not
        the instance's time (:meth:`_ftv_check_step_time`), an input or tunable parameter
        out of range."""
        fn = self._ftv_fn
        where = fn["do_step"]
        try:
            if self._ftv_failed:
                raise FmuUsageError(
                    f"the instance failed earlier ({self._ftv_failed}); restore a saved "
                    f"state ({fn['set_state']}) or reset the instance ({fn['reset']})"
                )
            if self._ftv_phase != PHASE_STEP:
                raise FmuUsageError(f"called in {self._ftv_phase}; call it after {fn['exit_init']}")
            if not step_size > 0.0 or not math.isfinite(step_size):
                raise FmuUsageError(f"communication step size {step_size!r} s is not > 0")
            t = float(current_time)
            if t != self.time:  # (the step from the FMU's time needs no check)
                self._ftv_check_step_time(t, float(step_size))
            if self._ftv_params_changed:
                self._ftv_apply_parameters()
            if self._ftv_pending_inputs or self._ftv_check_all:  # (else nothing to check)
                self._ftv_check_inputs()
        except BaseException as exc:
            if not isinstance(exc, FmuInputError | FmuUsageError):
                self._ftv_failed = f"{where} at t={current_time!r} s failed: {describe(exc)}"
            self._ftv_report(where, exc)
            return False
        try:
            self.time = t
            self.step(t, float(step_size))
            self.time = t + float(step_size)
            self._ftv_time_known = True
            # the outputs are computed when first read (at the new instant, from the
            # inputs the host sets then): a Gauss-Seidel master sets new inputs before it
            # reads the feed-through outputs, so computing them here would be wasted
            self._ftv_stale = True
            self._ftv_state_fresh = False
            return True
        except BaseException as exc:
            self._ftv_failed = f"{where} from t={current_time!r} s failed: {describe(exc)}"
            self._ftv_report(where, exc)
            return False

    def _ftv_check_step_time(self, t: float, h: float) -> None:
        """A step starts where the last one ended (FMI 2.0 4.2.4, FMI 3.0 4.2.1), or at the
        start time, or at a restored state's time. Refuse, naming both times, a
        currentCommunicationPoint ``t`` (s) that skips ahead of or behind the FMU's time by
        more than round-off: 16 ulps of the larger time, or 1e-9 of the step ``h`` (a host
        that computes its time as n h, or sums the steps, differs from ours in the last
        bits only). Not checked: the first step when the binary did not tell the start time
        (FMI 3.0 over pythonfmu3: ``_ftv_start_known``), and a declared-stateless FMU (no
        time-dependent state: a master may leave its steps out, ftv.master.stepping)."""
        if t == self.time:  # (a host summing its steps as the FMU does: no more work)
            return
        if not math.isfinite(t):
            raise FmuUsageError(f"currentCommunicationPoint {t!r} s is not finite")
        if self.stateless or not self._ftv_time_known:
            return
        tol = max(16.0 * math.ulp(max(abs(t), abs(self.time))), 1e-9 * h)
        if abs(t - self.time) > tol:
            raise FmuUsageError(
                f"currentCommunicationPoint {t!r} s is not the FMU's time {self.time!r} s (the "
                f"end of its last step; {'ahead' if t > self.time else 'behind'} by "
                f"{abs(t - self.time):.3g} s, beyond the round-off tolerance {tol:.3g} s): "
                f"step from the FMU's time, or restore a saved state "
                f"({self._ftv_fn['set_state']}) to go back"
            )

    def terminate(self) -> None:
        self._ftv_phase = PHASE_TERMINATED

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
        key = tuple(vrs)
        info = self._ftv_read_plans[type_name].get(key)  # (_ftv_read_plan's, kept)
        reads_computed, state_ok, plan = info or self._ftv_read_plan(type_name, key)
        fresh = True
        if reads_computed and self._ftv_stale and self._ftv_phase in (PHASE_INIT, PHASE_STEP):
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
        getters = self._ftv_get[type_name]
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
                        where, f"{s.name!r} holds {getattr(self, attr)!r}: {describe(exc)}"
                    )
                    out.append(bad)
        return out

    def _ftv_write(self, vrs, values, type_name: str, where: str, conv) -> None:
        """fmi2Set*/fmi3Set*: a value-reference array written before takes its prepared plan (its
        attributes, and what kinds of variable it sets: the flags are raised once); a new
        or refused one, or a value that does not convert, goes value by value
        (``_ftv_write_each``, which names what is wrong). The checked inputs and parameters
        it writes are noted for the next check point only if one of them fails the check's
        first test (:func:`~.checks.check_inputs`, :func:`~.checks.check_parameters`:
        inside its bounds, so finite), taken here: one that passes it would pass the
        check."""
        key = tuple(vrs)
        plan = self._ftv_write_plans[type_name].get(key)
        if plan is None:
            plan = self._ftv_write_plan(type_name, key)
        phase = self._ftv_phase
        if not plan or len(values) != len(key):
            return self._ftv_write_each(vrs, values, type_name, where, conv)
        kinds = plan.kinds
        if SET_FIXED in kinds and phase in (PHASE_STEP, PHASE_TERMINATED):
            return self._ftv_write_each(vrs, values, type_name, where, conv)
        try:
            converted = list(map(conv, values))
        except BaseException:
            return self._ftv_write_each(vrs, values, type_name, where, conv)
        # (setattr's stores: no class attribute shadows a variable's, compile_table checks)
        self.__dict__.update(zip(plan.attrs, converted))
        if plan.params and not _inside(plan.param_bounds, converted):
            self._ftv_pending_params |= plan.params
        if plan.inputs and not _inside(plan.input_bounds, converted):
            self._ftv_pending_inputs |= plan.inputs
        self._ftv_written(kinds, phase, plan.init or self._ftv_check_all)

    def _ftv_write_plan(self, type_name: str, key: tuple):
        """What a write of the value references ``key`` does, worked out once per array a
        host writes (a :class:`_WritePlan`), or False (a value reference that cannot be
        written)."""
        put = self._ftv_put[type_name]
        entries = [put.get(vr) for vr in key]
        plan = False
        if None not in entries:
            rank, checks = self._ftv_input_rank, self._ftv_input_checks
            at = [j for j, vr in enumerate(key) if vr in rank]  # the checked inputs
            pchecks = self._ftv_param_checks  # (a String parameter has no check)
            pat = [j for j, vr in enumerate(key) if vr in pchecks]  # the checked parameters
            plan = _WritePlan(
                tuple(a for a, _ in entries),
                frozenset(k for _, k in entries),
                # what the checks will look at: parameters, checked inputs (bit masks)
                bit_mask(key[j] for j in pat),
                bit_mask(rank[key[j]] for j in at),
                _bounds(at, len(key), [checks[rank[key[j]]][1:3] for j in at]),
                _bounds(pat, len(key), [pchecks[key[j]][1:3] for j in pat]),
                any(map(self._ftv_initializes, key, (k for _, k in entries))),
            )
        _keep_plan(self._ftv_write_plans[type_name], key, plan)
        return plan

    def _ftv_initializes(self, vr: int, kind: int) -> bool:
        """A write of variable ``vr`` (of kind SET_*) in initialization mode runs
        ``initialize`` again: a parameter, or an input it reads (``init_inputs``)."""
        init_vrs = self._ftv_init_vrs
        return kind in _SET_PARAMETER or init_vrs is None or vr in init_vrs

    def _ftv_write_each(self, vrs, values, type_name: str, where: str, conv) -> None:
        try:
            setters = self._ftv_put[type_name]
            phase = self._ftv_phase
            for vr, value in zip(vrs, values, strict=True):
                entry = setters.get(vr)
                if entry is None:
                    raise FmuUsageError(self._ftv_bad_vr(vr, type_name, True))
                attr, kind = entry
                if kind == SET_FIXED and phase in (PHASE_STEP, PHASE_TERMINATED):
                    name = self._ftv_by_vr[vr].name
                    raise FmuUsageError(
                        f"parameter {name!r} is fixed: set it before "
                        f"{self._ftv_fn['exit_init']} (the instance is in {phase})"
                    )
                setattr(self, attr, conv(value))
                if kind in _SET_PARAMETER:
                    self._ftv_pending_params |= 1 << vr
                elif vr in self._ftv_input_rank:
                    self._ftv_pending_inputs |= 1 << self._ftv_input_rank[vr]
                init = self._ftv_check_all or self._ftv_initializes(vr, kind)
                self._ftv_written((kind,), phase, init)
        except BaseException as exc:
            self._ftv_report(where, exc)

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> FmuState:
        try:
            return save_state(self)
        except BaseException as exc:
            self._ftv_report(self._ftv_fn["get_state"], exc)
            return FmuState(self.modelName, None, f"saving the state failed: {describe(exc)}")

    def _set_fmu_state(self, state: FmuState) -> None:
        try:
            restore_state(self, state)
        except BaseException as exc:
            self._ftv_report(self._ftv_fn["set_state"], exc)

    _fmu_state_to_bytes = staticmethod(state_to_bytes)
    _fmu_state_from_bytes = staticmethod(state_from_bytes)


class _WritePlan(NamedTuple):
    """What a write of one value-reference array does (:meth:`FmiAdapter._ftv_write_plan`)."""

    #: the attributes written, and the kinds of set (SET_*) among them
    attrs: tuple[str, ...]
    kinds: frozenset[int]
    #: the parameters (value references) and input checks (positions) a check point
    #: looks at (bit masks), noted only if a value fails the check's first test
    params: int
    inputs: int
    #: (picker of the checked values or None for all of them, lower bounds, upper bounds)
    input_bounds: tuple
    param_bounds: tuple
    #: a write of it in initialization mode initializes again (:meth:`_ftv_initializes`)
    init: bool


def _bounds(at: list[int], n: int, bounds: list) -> tuple:
    """(a picker of the values at positions ``at`` of n, None: all of them), their lower
    and upper bounds (``bounds``: (lo, hi) each)."""
    pick = None if len(at) in (0, n) else _picker(at)
    return pick, tuple(b[0] for b in bounds), tuple(b[1] for b in bounds)


def _inside(bounds: tuple, values: list) -> bool:
    """Every checked value of ``values`` passes the check's first test: inside its bounds
    (:func:`~.checks.check_tables`; so finite). (pick, lo, hi): :func:`_bounds`."""
    pick, lo, hi = bounds
    checked = values if pick is None else pick(values)
    return all(map(le, lo, checked)) and all(map(le, checked, hi))


def _keep_plan(plans: dict, key: tuple, plan) -> None:
    """Keep a read/write plan of a value-reference array, for the first 256 arrays (a host
    uses a few, every step; one that sends ever new ones has them worked out each time)."""
    if len(plans) < 256:
        plans[key] = plan


def _picker(at: list[int]):
    """f(values) -> the values at the positions ``at``, as a sequence."""
    if len(at) == 1:
        j = at[0]
        return lambda values: (values[j],)
    return itemgetter(*at)


def _read_plan(attrs: list[str | None]):
    """A getter of the attributes ``attrs`` as a tuple, or False if there are none or one
    is None (no such variable of the type read: the per-variable path reports it)."""
    if not attrs or None in attrs:
        return False
    if len(attrs) == 1:  # (attrgetter of one name gives the value, not a tuple)
        get = attrgetter(attrs[0])
        return lambda inst: (get(inst),)
    return attrgetter(*attrs)
