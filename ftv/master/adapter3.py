"""One FMI 3.0 co-simulation FMU instance as the master sees it: what
:class:`~.adapter.FMUComponent` is for an FMI 2.0 FMU, on fmpy's FMU3Slave.

The same buffers, checks, messages and provenance as an FMI 2.0 instance (the class is a
subclass: only the calls differ). What differs, by the standard:

* the binary is ``binaries/x86_64-linux/<modelIdentifier>.so`` (FMI 3.0 sec. 2.5.1.4),
  the token ``instantiationToken`` (fmpy's ``md.guid``), the logger callback
  ``fmi3LogMessageCallback`` (no instance argument);
* fmi3InstantiateCoSimulation with ``eventModeUsed = false`` (the master has no Event
  Mode: an FMU handles its events inside fmi3DoStep, FMI 3.0 sec. 4.1.3, and its
  ``eventHandlingNeeded`` is not asked for) and ``earlyReturnAllowed = false``;
* no fmi2SetupExperiment: its start and stop time go to fmi3EnterInitializationMode;
* the hot path (fmi3SetFloat64, fmi3GetFloat64, fmi3DoStep) calls the C entry points
  directly, as the FMI 2.0 one does (fmi3 Get/Set take the number of values as a fifth
  argument); the FMU state (fmi3GetFMUState, fmi3SetFMUState, fmi3FreeFMUState) too;
* fmi3DoStep's outputs: ``terminateSimulation = true`` (the FMU asks the run to end) and
  ``earlyReturn = true`` (it stopped before t + h, which it was not allowed to) are each
  a MasterError naming the FMU, the time and ``lastSuccessfulTime``: the master supports
  neither a run ended by an FMU nor a shortened step;
* the types: Float64 (and Float32) are its Reals, Int32 (and the other sized integers)
  its Integers, an Enumeration is an Int64 (FMI 3.0 sec. 2.4.7.5), Boolean a C bool.

Cost (bench/bench_fmi3_master.py: callgrind, a 120-step less a 20-step ``ftv simulate
--out`` process kicked in pitch rate, the estimate on; 24 Dec 2026, loadavg 6-11 on 2
cores, which does not move the counts): the FMI 2.0 system 685.5 / 696.6 M instructions
per simulated second with the master before this module, 686.0 / 692.5 M after (x1.0007
/ x0.9941, two runs: no change beyond the run-to-run spread; the FMI 2.0 hot path only
reads its call names from the class); the FMI 3.0 system (``ssp/CTAT-fmi3.ssp``, the
editions of the same physics) 800.2 / 798.4 M (x1.17 / x1.15 of FMI 2.0, FMUs included).
"""

from __future__ import annotations

import ctypes

from fmpy.fmi3 import FMU3Slave

from .. import interrupts
from ..messages import one_line
from .adapter import FMUComponent
from .binding import BindOnce
from .errors import MasterError, fmt_t

#: fmpy's FMU3Slave setters by FMI 3.0 variable type (an Enumeration is an Int64)
_SETTERS3 = {
    "Float64": "setFloat64", "Float32": "setFloat32", "Int8": "setInt8", "UInt8": "setUInt8",
    "Int16": "setInt16", "UInt16": "setUInt16", "Int32": "setInt32", "UInt32": "setUInt32",
    "Int64": "setInt64", "UInt64": "setUInt64", "Enumeration": "setInt64",
    "Boolean": "setBoolean", "String": "setString",
}  # fmt: skip
_GETTERS3 = {k: "get" + v[3:] for k, v in _SETTERS3.items()}


class FMU3SlaveBound(BindOnce, FMU3Slave):
    """fmpy's FMU3Slave, its C functions bound from a per-class table (:mod:`.binding`)."""


class FMU3Component(FMUComponent):
    """One FMI 3.0 co-simulation FMU instance in the system (module docstring)."""

    PREFIX, GET_REAL, SET_REAL = "fmi3", "fmi3GetFloat64", "fmi3SetFloat64"
    SETTERS, GETTERS = _SETTERS3, _GETTERS3
    PLATFORM = "x86_64-linux"

    def instantiate(self) -> None:
        """Load the FMU's binary and call fmi3InstantiateCoSimulation (runs its code)."""
        name, md = self.name, self.md
        where = self.check_binary()
        self._experiment: dict = {}
        self.calling.component, self.calling.function = self, "fmi3InstantiateCoSimulation"
        try:
            fmu = FMU3SlaveBound(guid=md.guid, unzipDirectory=str(self.unzipdir),
                            modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName=name)  # fmt: skip
        except Exception as exc:  # noqa: BLE001 - OSError from dlopen, AttributeError, ...
            raise MasterError(
                f"component {name!r}: cannot load the binary of {self.path.name} "
                f"({where}): {one_line(exc)}"
            ) from None
        try:  # (fmpy keeps the callback alive on the instance)
            fmu.instantiate(loggingOn=False, eventModeUsed=False, earlyReturnAllowed=False,
                            logMessage=self._on_log3)  # fmt: skip
        except Exception:  # noqa: BLE001 - fmpy raises a bare Exception on NULL
            detail = self.pop_error()
            try:
                fmu.freeLibrary()
            except Exception:  # noqa: BLE001, S110
                pass
            raise MasterError(
                f"component {name!r} ({self.path.name}): fmi3InstantiateCoSimulation failed "
                f"for instantiationToken {md.guid} of its modelDescription.xml: "
                + (detail or "the FMU logged no reason (a token the binary does not accept?)")
            ) from None
        self.fmu = fmu
        dll = fmu.dll
        self._c = fmu.component
        get64, set64 = dll.fmi3GetFloat64, dll.fmi3SetFloat64
        self._get64, self._set64 = get64, set64
        # set_inputs calls _raw_set as FMI 2.0's (instance, vrs, n, values)
        self._raw_set = lambda c, vrs, n, vals: set64(c, vrs, n, vals, n)
        self._raw_step = dll.fmi3DoStep
        self._raw_get_state = dll.fmi3GetFMUState
        self._raw_set_state = dll.fmi3SetFMUState
        self._raw_free_state = dll.fmi3FreeFMUState
        # fmi3DoStep's outputs: eventHandlingNeeded, terminateSimulation, earlyReturn,
        # lastSuccessfulTime (one set per instance, reused every step)
        self._flags = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())
        self._flag_refs = tuple(ctypes.byref(f) for f in self._flags)

    @interrupts.callback  # a signal is never raised inside it (ctypes would drop it)
    def _on_log3(self, env, status, category, message) -> None:
        """fmi3LogMessageCallback: as FMI 2.0's logger (never raises)."""
        self._on_log(env, None, status, category, message)

    def call(self, method: str, *args, t: float | None = None, **kwargs):
        """As :meth:`FMUComponent.call`; ``setupExperiment`` (none in FMI 3.0) keeps its
        times for ``enterInitializationMode`` (fmi3EnterInitializationMode takes them)."""
        if method == "setupExperiment":
            self._experiment = {"startTime": kwargs.get("startTime", 0.0),
                                "stopTime": kwargs.get("stopTime"),
                                "tolerance": kwargs.get("tolerance")}  # fmt: skip
            return None
        if method == "enterInitializationMode":
            kwargs = {**self._experiment, **kwargs}
        return super().call(method, *args, t=t, **kwargs)

    def _state_call(self, method: str, fn, arg, t: float) -> None:
        """As FMI 2.0's, named as FMI 3.0 spells it (fmi3GetFMUState)."""
        super()._state_call(method.replace("FMUstate", "FMUState"), fn, arg, t)

    # ------------------------------------------------------------------ hot path
    def read_reals(self, vrs, vals) -> None:
        """fmi3GetFloat64 of the ctypes array ``vrs`` into the ctypes array ``vals``."""
        calling = self.calling
        calling.component, calling.function = self, "fmi3GetFloat64"
        n = len(vrs)
        status = self._get64(self._c, vrs, n, vals, n)
        if status > 1:
            raise self._fail("fmi3GetFloat64", status)

    def write_reals(self, vrs, vals) -> None:
        """fmi3SetFloat64 of the ctypes array ``vals`` to ``vrs`` (the instance is dirty)."""
        self.dirty = True
        calling = self.calling
        calling.component, calling.function = self, "fmi3SetFloat64"
        n = len(vrs)
        status = self._set64(self._c, vrs, n, vals, n)
        if status > 1:
            raise self._fail("fmi3SetFloat64", status)

    def do_step(self, t: float, h: float) -> None:
        """fmi3DoStep from t by h; a requested termination or an early return refused."""
        if self.step_dirties:
            self.dirty = True
        calling = self.calling
        calling.component, calling.function = self, "fmi3DoStep"
        ev, term, early, last = self._flag_refs
        status = self._raw_step(self._c, t, h, True, ev, term, early, last)
        if status > 1:
            raise self._fail("fmi3DoStep", status)
        if self._flags[1].value or self._flags[2].value:
            raise self._step_refused(t, h)

    def _step_refused(self, t: float, h: float) -> MasterError:
        """The error of a step the FMU ended early or ended the run with."""
        term, last = self._flags[1].value, self._flags[3].value
        what = (
            "asked to end the simulation (fmi3DoStep returned terminateSimulation = true)"
            if term
            else "returned early (earlyReturn = true, which it was not allowed)"
        )
        detail = self.pop_error()
        return MasterError(
            f"component {self.name!r} ({self.path.name}) {what} in the step from "
            f"t = {fmt_t(t)} s (h = {h:g} s), lastSuccessfulTime = {fmt_t(last)} s; this master "
            "runs every FMU to the stop time and supports neither"
            + (f": {detail}" if detail else "")
        )


def component_class(md) -> type[FMUComponent]:
    """The instance class of an FMU of the description ``md`` (read by
    :func:`~.fmus.read_fmu_description`: FMI 2.0 or 3.0)."""
    return FMU3Component if md.fmiVersion == "3.0" else FMUComponent
