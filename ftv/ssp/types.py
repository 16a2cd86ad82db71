"""The SSP 1.0 type of an FMU variable: what a connector, a connection and a parameter set
call it (``ssc:Real``, ``ssc:Integer``, ...; SSP 1.0 sec. 5.3.2), for the variable types
of FMI 2.0 and of FMI 3.0. FMI 3.0's Float32/Float64 are Reals and its sized integers
Integers (FMI 3.0 sec. 2.4.7.5); the writer (:mod:`.write`), the validator
(:mod:`.validate`) and the master (:mod:`ftv.master.variables`) read it here."""

from __future__ import annotations

#: FMI variable type (2.0 or 3.0) -> SSP 1.0 type
SSP_TYPES = {
    "Real": "Real", "Float64": "Real", "Float32": "Real",
    "Integer": "Integer", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
    "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer",
    "UInt64": "Integer",
    "Enumeration": "Enumeration", "Boolean": "Boolean", "String": "String",
    "Binary": "Binary",
}  # fmt: skip


def ssp_type(fmi_type: str) -> str:
    """The SSP 1.0 type of an FMI variable type (:data:`SSP_TYPES`; one SSP 1.0 has no
    name for, e.g. FMI 3.0's Clock, as the FMU names it)."""
    return SSP_TYPES.get(fmi_type, fmi_type)
