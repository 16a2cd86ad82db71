"""An FMU's model variables as the master reads them (fmpy's ScalarVariable, of an FMI 2.0
or an FMI 3.0 modelDescription)."""

from __future__ import annotations

from ..ssp.types import ssp_type as _ssp_type


def ssp_type(var) -> str:
    """The SSP 1.0 type of a model variable (:func:`ftv.ssp.types.ssp_type`: an FMI 3.0
    Float64 is a Real, an Int32 an Integer)."""
    return _ssp_type(var.type)


def unit_of(var) -> str | None:
    """A model variable's unit: its own, else its declared type's, else None."""
    if var.unit:
        return var.unit
    if var.declaredType is not None and getattr(var.declaredType, "unit", None):
        return var.declaredType.unit
    return None
