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
  value at every check point instead, and in initialization mode initializes again at
  every write, not only at one of a parameter or of an input ``initialize`` reads
  (``init_inputs``): the reference path, same refusals and numbers, more work.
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
from xml.etree.ElementTree import Element

from pythonfmu.enums import Fmi2Status
from pythonfmu.fmi2slave import Fmi2Slave  # (the submodule: not pythonfmu's __init__)

from .adapter import HOST_ATTRS, FmiAdapter
from .contract import CONTRACT_ATTRS
from .fmi2_description import model_description

__all__ = ["FtvSlave"]


class FtvSlave(FmiAdapter, Fmi2Slave):
    """Base of every ftv FMU class: declare ``variables`` and the hooks (see
    :mod:`ftv.core.fmi.contract`); this class does the FMI 2.0 (what does not depend on
    the standard: :mod:`.adapter`)."""

    #: the FMI 2.0 function names the messages give, by role (:mod:`.adapter`)
    _ftv_fn = {
        "setup": "fmi2SetupExperiment",
        "enter_init": "fmi2EnterInitializationMode",
        "exit_init": "fmi2ExitInitializationMode",
        "do_step": "fmi2DoStep",
        "get_state": "fmi2GetFMUstate",
        "set_state": "fmi2SetFMUstate",
        "reset": "fmi2Reset",
    }
    _ftv_status = (Fmi2Status.ok, Fmi2Status.warning, Fmi2Status.error)

    # ------------------------------------------------------------------ FMI entry points
    def do_step(self, current_time: float, step_size: float) -> bool:
        return self._ftv_do_step(current_time, step_size)  # (:mod:`.adapter`)

    # ------------------------------------------------------------------ get / set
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

    # ------------------------------------------------------------------ model description
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """The modelDescription.xml tree (ftv.fmi.build post-processes it)."""
        return model_description(type(self), model_options or {})


#: the attribute names no variable may use: the contract's, pythonfmu's and pythonfmu3's,
#: and every name the adapter's classes define (a component's own are checked by ``hasattr``)
FtvSlave._ftv_reserved = (
    CONTRACT_ATTRS | HOST_ATTRS | {n for n in dir(FtvSlave) if not n.startswith("__")}
)
