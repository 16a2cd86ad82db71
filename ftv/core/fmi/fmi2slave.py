"""The FMI 2.0 adapter: an ftv component as a pythonfmu ``Fmi2Slave``.

:class:`FtvSlave` runs the FMI 2.0 co-simulation calls over the component contract
(:mod:`.contract`: the declared ``Var`` table and the hooks): the life cycle
(fmi2SetupExperiment ... fmi2Terminate), fmi2Get*/fmi2Set* (a read of a stale output
refreshes the outputs first; each value-reference array's plan is worked out once), the
FMU state (:mod:`.state`) and the modelDescription (:mod:`.fmi2_description`).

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
  A value is checked at the first check point after it was written (:mod:`.checks`: a
  refused one stays refused at every later check point until it is written again);
  ``FTV_FMU_CHECK_ALL=1`` in the environment of the instantiating process checks every
  value at every check point instead (the reference path, same refusals, more work).
  A value within rounding of a bound (a few float64 ulps of the range's magnitude, or
  half a float32 ulp: :func:`~.checks.bound_tolerance`) is taken as the bound itself, so the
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
  initialization phase), deep-copied (plain values kept: :mod:`.state`), so a master can
  roll a step back any number of times. List large constant attributes in
  ``state_exclude`` to keep them out of the copy.
  States serialize with pickle (fmi2SerializeFMUstate).
"""

from __future__ import annotations

import math
import os
import traceback
from operator import attrgetter
from typing import Any
from xml.etree.ElementTree import Element

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

from .checks import check_tables
from .contract import (
    CONTRACT_ATTRS,
    PHASE_INIT,
    PHASE_STEP,
    PHASE_TERMINATED,
    SET_FIXED,
    SET_TUNABLE,
    Component,
)
from .errors import FmuInputError, FmuUsageError, describe
from .fmi2_description import model_description
from .state import FmuState, restore_state, save_state, state_from_bytes, state_to_bytes

__all__ = ["FtvSlave"]

#: the kinds of set (contract) that write a parameter
_SET_PARAMETER = frozenset((SET_FIXED, SET_TUNABLE))

#: attributes of pythonfmu's Fmi2Slave instance that a variable may not use
_PYTHONFMU_ATTRS = frozenset(
    "vars instance_name resources visible log_queue guid modelName log_categories".split()
)


class FtvSlave(Component, Fmi2Slave):
    """Base of every ftv FMU class: declare ``variables`` and the hooks (see
    :mod:`ftv.core.fmi.contract`); this class does the FMI 2.0."""

    # ------------------------------------------------------------------ life cycle
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        cls = type(self)
        self.modelName = cls._ftv_model_name
        self.description = cls.description
        self.default_experiment = cls.default_experiment
        #: the reference path: every input and parameter checked at every check point
        #: (:mod:`.checks`), not only those written since (not state: set before the
        #: contract takes the attributes there are now as infrastructure)
        self._ftv_check_all = os.environ.get("FTV_FMU_CHECK_ALL") == "1"
        self._ftv_begin()
        # what was written since it was last checked (state): at first, everything
        self._ftv_pending_params = {s.vr for s in cls._ftv_params}
        self._ftv_pending_inputs = set(range(len(cls._ftv_input_checks)))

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
            detail = exc if isinstance(exc, str) else describe(exc)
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
            self._ftv_phase = PHASE_INIT
            self._ftv_need_init = True
            self._ftv_stale = True
            self._ftv_state_fresh = False
        except BaseException as exc:
            self._ftv_report("fmi2EnterInitializationMode", exc)

    def exit_initialization_mode(self) -> None:
        where = "fmi2ExitInitializationMode"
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

    def do_step(self, current_time: float, step_size: float) -> bool:
        where = "fmi2DoStep"
        try:
            if self._ftv_failed:
                raise FmuUsageError(
                    f"the instance failed earlier ({self._ftv_failed}); restore a saved "
                    "state (fmi2SetFMUstate) or reset the instance (fmi2Reset)"
                )
            if self._ftv_phase != PHASE_STEP:
                raise FmuUsageError(
                    f"called in {self._ftv_phase}; call it after fmi2ExitInitializationMode"
                )
            if not step_size > 0.0 or not math.isfinite(step_size):
                raise FmuUsageError(f"communication step size {step_size!r} s is not > 0")
            self._ftv_check_step_time(float(current_time), float(step_size))
            if self._ftv_params_changed:
                self._ftv_apply_parameters()
            self._ftv_check_inputs()
        except BaseException as exc:
            if not isinstance(exc, FmuInputError | FmuUsageError):
                self._ftv_failed = f"{where} at t={current_time!r} s failed: {describe(exc)}"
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
            self._ftv_failed = f"{where} from t={current_time!r} s failed: {describe(exc)}"
            self._ftv_report(where, exc)
            return False

    def _ftv_check_step_time(self, t: float, h: float) -> None:
        """FMI 2.0 (4.2.4): a step starts where the last one ended (or at the start time,
        or at a restored state's time). Refuse, naming both times, a
        currentCommunicationPoint that skips ahead of or behind the FMU's time by more than
        round-off: 16 ulps of the larger time, or 1e-9 of the step (a host that computes
        its time as n h, or sums the steps, differs from ours in the last bits only). A
        declared-stateless FMU has no time-dependent state: a master may leave its step out
        (ftv.master.stepping, issue 30), so its time is not checked."""
        if t == self.time:  # (a host summing its steps as the FMU does: no more work)
            return
        if not math.isfinite(t):
            raise FmuUsageError(f"currentCommunicationPoint {t!r} s is not finite")
        if self.stateless:
            return
        tol = max(16.0 * math.ulp(max(abs(t), abs(self.time))), 1e-9 * h)
        if abs(t - self.time) > tol:
            raise FmuUsageError(
                f"currentCommunicationPoint {t!r} s is not the FMU's time {self.time!r} s (the "
                f"end of its last step; {'ahead' if t > self.time else 'behind'} by "
                f"{abs(t - self.time):.3g} s, beyond the round-off tolerance {tol:.3g} s): "
                "step from the FMU's time, or restore a saved state (fmi2SetFMUstate) "
                "to go back"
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
        getters = self._ftv_get[type_name]
        reads_computed, state_ok, plan = self._ftv_read_plan(type_name, tuple(vrs))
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
                rank = self._ftv_input_rank
                plan = (
                    tuple(a for a, _ in entries),
                    frozenset(k for _, k in entries),
                    # what the checks will look at: parameters, checked inputs
                    frozenset(vr for vr, (_, k) in zip(key, entries) if k in _SET_PARAMETER),
                    frozenset(rank[vr] for vr in key if vr in rank),
                )
            _keep_plan(self._ftv_write_plans[type_name], key, plan)
        phase = self._ftv_phase
        if not plan or len(values) != len(key):
            return self._ftv_write_each(vrs, values, type_name, where, conv)
        attrs, kinds, params, inputs = plan
        if SET_FIXED in kinds and phase in (PHASE_STEP, PHASE_TERMINATED):
            return self._ftv_write_each(vrs, values, type_name, where, conv)
        try:
            converted = [conv(v) for v in values]
        except BaseException:
            return self._ftv_write_each(vrs, values, type_name, where, conv)
        for attr, value in zip(attrs, converted):
            setattr(self, attr, value)
        if params:
            self._ftv_pending_params |= params
        if inputs:
            self._ftv_pending_inputs |= inputs
        self._ftv_written(kinds, phase)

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
                        f"fmi2ExitInitializationMode (the instance is in {phase})"
                    )
                setattr(self, attr, conv(value))
                if kind in _SET_PARAMETER:
                    self._ftv_pending_params.add(vr)
                elif vr in self._ftv_input_rank:
                    self._ftv_pending_inputs.add(self._ftv_input_rank[vr])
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
            return save_state(self)
        except BaseException as exc:
            self._ftv_report("fmi2GetFMUstate", exc)
            return FmuState(self.modelName, None, f"saving the state failed: {describe(exc)}")

    def _set_fmu_state(self, state: FmuState) -> None:
        try:
            restore_state(self, state)
        except BaseException as exc:
            self._ftv_report("fmi2SetFMUstate", exc)

    _fmu_state_to_bytes = staticmethod(state_to_bytes)
    _fmu_state_from_bytes = staticmethod(state_from_bytes)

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


#: the attribute names no variable may use: the contract's, pythonfmu's and every name the
#: adapter's classes define (a component's own are checked by ``hasattr``)
FtvSlave._ftv_reserved = (
    CONTRACT_ATTRS | _PYTHONFMU_ATTRS | {n for n in dir(FtvSlave) if not n.startswith("__")}
)
