"""An FMU's model variables as the master reads them (fmpy's ScalarVariable, of an FMI 2.0
or an FMI 3.0 modelDescription)."""

from __future__ import annotations

#: the SSP 1.0 type (``ssc:Real``, ...; SSP 1.0 sec. 5.3.2) of a variable of each FMI 2.0
#: and FMI 3.0 type: what a connector, a connection and a parameter set call it. FMI 3.0's
#: Float32/Float64 are Reals, its sized integers Integers (FMI 3.0 sec. 2.4.7.5)
SSP_TYPES = {
    "Real": "Real", "Float64": "Real", "Float32": "Real",
    "Integer": "Integer", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
    "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer",
    "UInt64": "Integer",
    "Enumeration": "Enumeration", "Boolean": "Boolean", "String": "String",
}  # fmt: skip


def ssp_type(var) -> str:
    """The SSP 1.0 type of a model variable (:data:`SSP_TYPES`; a type SSP 1.0 has no
    name for, e.g. FMI 3.0's Binary or Clock, as the FMU names it)."""
    return SSP_TYPES.get(var.type, var.type)


def unit_of(var) -> str | None:
    """A model variable's unit: its own, else its declared type's, else None."""
    if var.unit:
        return var.unit
    if var.declaredType is not None and getattr(var.declaredType, "unit", None):
        return var.declaredType.unit
    return None
