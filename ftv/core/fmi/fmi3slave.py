"""The FMI 3.0 adapter: an ftv component as a pythonfmu3 ``Fmi3Slave``.

The same component class, the same guarantees to the host as the FMI 2.0 adapter
(:mod:`.fmi2slave`; what both share: :mod:`.adapter`): no Python exception reaches
pythonfmu3's C++ wrapper (which would make it fmi3Fatal); inputs and parameters checked
for NaN/inf and their ranges before each step and each computation of the outputs; a
failed instance fails every fmi3DoStep until a state is restored or it is reset; outputs
not computed from the current inputs are never returned; fmi3GetFMUState/SetFMUState
save and restore the whole instance state, which serializes (:mod:`.state`); an instance
initialises with nothing set (the start values).

In FMI 3.0 terms: a Real is a Float64 (fmi3GetFloat64/SetFloat64), an Integer an Int32,
an Integer with ``items`` an Enumeration (fmi3GetInt64/SetInt64: the item number), a
Boolean a Boolean, a String a String; a call for another type, or a value reference of
no variable of that type, is logged as an error naming the variable and its type. A
failed fmi3DoStep returns fmi3Error (pythonfmu3 returns the status the step gives); other
calls log the error (fmi3Error status) and return fmi3OK unless the ftv C shim is in front
of pythonfmu3's binary. fmi3DoStep refuses a communication point that is not the end of
the last step (see :meth:`~.adapter.FmiAdapter._ftv_do_step`).

pythonfmu3 0.3.4 does not pass fmi3EnterInitializationMode's startTime to Python: the
instance's time is 0 s until its first fmi3DoStep (whose communication point it takes);
``setup_experiment`` (:mod:`.adapter`) is there for a binary that passes it.
"""

from __future__ import annotations

import ctypes
import math
from xml.etree.ElementTree import Element

from pythonfmu3 import Fmi3Slave
from pythonfmu3.enums import Fmi3Status
from pythonfmu3.fmi3slave import Fmi3StepResult

from .adapter import HOST_ATTRS, FmiAdapter
from .contract import CONTRACT_ATTRS
from .fmi3_description import model_description, time_variable, type_of

__all__ = ["FtvSlave"]

#: the variable table's type (and "Enumeration") -> the FMI 3.0 type, for the messages
_FMI3_NAME = {"Real": "Float64", "Integer": "Int32", "Enumeration": "Enumeration"}


class FtvSlave(FmiAdapter, Fmi3Slave):
    """Base of every ftv FMU class in an FMI 3.0 FMU: declare ``variables`` and the hooks
    (see :mod:`ftv.core.fmi.contract`); this class does the FMI 3.0."""

    #: the FMI 3.0 function names the messages give, by role (:mod:`.adapter`)
    _ftv_fn = {
        "setup": "fmi3EnterInitializationMode",  # (its startTime, if the binary passes it)
        "enter_init": "fmi3EnterInitializationMode",
        "exit_init": "fmi3ExitInitializationMode",
        "do_step": "fmi3DoStep",
        "get_state": "fmi3GetFMUState",
        "set_state": "fmi3SetFMUState",
        "reset": "fmi3Reset",
    }
    _ftv_status = (Fmi3Status.ok, Fmi3Status.warning, Fmi3Status.error)
    _ftv_start_known = False  # pythonfmu3 0.3.4 does not pass the start time to Python

    @classmethod
    def _ftv_index(cls) -> None:
        """The contract's lookup tables, with the Enumerations apart from the Int32s (FMI
        3.0 reads and writes them as Int64), no UInt64 variable, and the independent
        variable ``time`` (read only: :func:`~.fmi3_description.time_variable`)."""
        super()._ftv_index()
        cls._ftv_get["Real"][time_variable(cls._ftv_table).vr] = "time"
        enums = {s.vr for s in cls._ftv_table if s.items}
        for table in (cls._ftv_get, cls._ftv_put):
            ints = table["Integer"]
            table["Enumeration"] = {vr: v for vr, v in ints.items() if vr in enums}
            table["Integer"] = {vr: v for vr, v in ints.items() if vr not in enums}
            table["UInt64"] = {}
        for plans in (cls._ftv_read_plans, cls._ftv_write_plans):
            plans["Enumeration"], plans["UInt64"] = {}, {}

    def do_step(self, current_time: float, step_size: float) -> Fmi3StepResult:
        ok = self._ftv_do_step(current_time, step_size)
        return Fmi3StepResult(status=Fmi3Status.ok if ok else Fmi3Status.error)

    # ------------------------------------------------------------------ get / set
    def _ftv_bad_vr(self, vr: int, type_name: str, setting: bool) -> str:
        s = self._ftv_by_vr.get(vr)
        if s is not None:
            have, want = type_of(s), _FMI3_NAME.get(type_name, type_name)
            if have != want:
                return f"valueReference {vr} is {have} variable {s.name!r}, not a {want}"
        return super()._ftv_bad_vr(vr, type_name, setting)

    def get_float64(self, vrs):
        return self._ftv_read(vrs, "Real", "fmi3GetFloat64", float, math.nan)

    def get_int32(self, vrs):
        return self._ftv_read(vrs, "Integer", "fmi3GetInt32", int, 0)

    def get_int64(self, vrs):
        return self._ftv_read(vrs, "Enumeration", "fmi3GetInt64", int, 0)

    def get_uint64(self, vrs):
        values = self._ftv_read(vrs, "UInt64", "fmi3GetUInt64", int, 0)
        return [ctypes.c_uint64(v) for v in values]  # (pythonfmu3 reads .value)

    def get_boolean(self, vrs):
        return self._ftv_read(vrs, "Boolean", "fmi3GetBoolean", bool, False)

    def get_string(self, vrs):
        return self._ftv_read(vrs, "String", "fmi3GetString", str, "")

    def set_float64(self, vrs, values):
        self._ftv_write(vrs, values, "Real", "fmi3SetFloat64", float)

    def set_int32(self, vrs, values):
        self._ftv_write(vrs, values, "Integer", "fmi3SetInt32", int)

    def set_int64(self, vrs, values):
        self._ftv_write(vrs, values, "Enumeration", "fmi3SetInt64", int)

    def set_uint64(self, vrs, values):
        self._ftv_write(vrs, values, "UInt64", "fmi3SetUInt64", int)

    def set_boolean(self, vrs, values):
        self._ftv_write(vrs, values, "Boolean", "fmi3SetBoolean", bool)

    def set_string(self, vrs, values):
        self._ftv_write(vrs, values, "String", "fmi3SetString", str)

    # ------------------------------------------------------------------ model description
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """The modelDescription.xml tree (ftv.fmi.build post-processes it)."""
        return model_description(type(self), model_options or {})


#: the attribute names no variable may use: the contract's, pythonfmu's and pythonfmu3's,
#: and every name the adapter's classes define (a component's own are checked by ``hasattr``)
FtvSlave._ftv_reserved = (
    CONTRACT_ATTRS | HOST_ATTRS | {n for n in dir(FtvSlave) if not n.startswith("__")}
)
