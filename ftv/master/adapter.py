"""One FMU instance as the master sees it: fmpy's FMU2Slave plus what the co-simulation
needs around it (connected-input and -output buffers, feed-through dependencies, the
FMU's logged messages, the worst status it returned).

fmpy's wrappers are used for everything but the hot path. The hot path (fmi2SetReal of
the connected inputs, fmi2GetReal of the connected outputs, fmi2DoStep) calls the C entry
points directly, on preallocated ctypes arrays: fmpy's wrappers add about 10 us a call
(argument conversion, logging hooks), several times what a Python-backed FMU's step costs
the master. The entry points come from the library fmpy loaded (``FMU2Slave.dll``, with
the argument types fmpy gave them), and every direct call is in this module
(:meth:`FMUComponent.write_reals`, :meth:`FMUComponent.read_reals`,
:meth:`FMUComponent.do_step` and the connected-value methods), so a change of fmpy's
binding shows here and nowhere else.

Before each FMI call a method writes the component and the function into the shared
:class:`~.watchdog.Calling` record, so the step timeout can say which call hung.
"""

from __future__ import annotations

import ctypes
import logging
import math
import sys
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    defaultCallbacks,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from .. import interrupts
from ..messages import clean_fmu_text, one_line
from ..ssp.archive import MAX_BYTES
from .annotations import is_stateless
from .binding import FMU2SlaveBound
from .errors import FMUStatusError, FMUValueError, MasterError, fmt_t
from .fmus import open_fmu, read_fmu_description
from .variables import unit_of
from .watchdog import Calling

_LOG = logging.getLogger("ftv.master")

#: fmpy's typed setters and getters by FMI variable type (an Enumeration is an Integer)
_SETTERS = {"Real": "setReal", "Integer": "setInteger", "Enumeration": "setInteger",
            "Boolean": "setBoolean", "String": "setString"}  # fmt: skip
_GETTERS = {k: "get" + v[3:] for k, v in _SETTERS.items()}


@dataclass
class Link:
    """Where a connected input takes its value: ``out_val[src_slot]`` of component
    ``src``, times ``factor`` plus ``offset`` (the unit conversion)."""

    src: int  # index of the source component
    src_slot: int  # index into the source's connected-output buffer
    factor: float
    offset: float


def _dependencies(md) -> dict[str, dict[str, set[str]]]:
    """Direct feed-through: output name -> names of the inputs it depends on, in step mode
    (ModelStructure/Outputs) and in initialization mode (InitialUnknowns)."""
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    by_mode: dict[str, dict[str, set[str]]] = {}
    for mode, unknowns in (("step", md.outputs), ("init", md.initialUnknowns)):
        deps_map: dict[str, set[str]] = {}
        for unk in unknowns:
            deps = unk.dependencies
            if deps is None:  # not declared: depends on every input (FMI default)
                deps_map[unk.variable.name] = set(inputs)
            else:
                deps_map[unk.variable.name] = {d.name for d in deps if d.name in inputs}
        by_mode[mode] = deps_map
    for oname, deps in by_mode["step"].items():  # outputs not listed initially
        by_mode["init"].setdefault(oname, deps)
    return by_mode


class FMUComponent:
    """One FMU instance in the system, with preallocated ctypes buffers (an FMI 2.0 FMU's;
    :class:`~.adapter3.FMU3Component` is an FMI 3.0 FMU's: :func:`component_class`).

    The FMU is unpacked (safely) into ``workdir/<dirname>`` and its modelDescription.xml
    read and validated (:func:`~.fmus.open_fmu`; ``md`` and ``unzipdir``: done already,
    as by step 4 of :mod:`.load`); ``instantiate=False`` defers loading its binary (which
    runs the FMU's code) to :meth:`instantiate`. ``logger(message)`` receives the FMU's warnings;
    ``calling`` is the record of the call in progress (the system's, shared by its
    components; by default one of its own).
    """

    #: the standard's names of the calls the messages and the watchdog's record name
    PREFIX, GET_REAL, SET_REAL = "fmi2", "fmi2GetReal", "fmi2SetReal"
    #: fmpy's typed setters and getters by the FMI variable types of the standard
    SETTERS, GETTERS = _SETTERS, _GETTERS
    #: where the binary is (FMI 2.0 sec. 2.3: binaries/linux64/<modelIdentifier>.so)
    PLATFORM = "linux64"
    #: a declared-stateless FMU's step leaves its outputs as the master read them
    #: (``step_dirties``; issue 30)
    CLEAN_STATELESS_STEPS = True

    def __init__(
        self,
        name: str,
        fmu_path: Path,
        workdir: Path,
        logger: Callable[[str], None] | None = None,
        *,
        instantiate: bool = True,
        dirname: str | None = None,
        unzipdir: Path | None = None,
        max_bytes: int = MAX_BYTES,
        calling: Calling | None = None,
        md=None,
    ):
        fmu_path = Path(fmu_path)
        self.name = name
        self.path = fmu_path
        self.fmu: FMU2Slave | None = None
        self.failed = 0  # worst status an FMI call returned (3: error, 4: fatal)
        self.hung = False  # a call never returned: no call on this instance any more
        self.logger = logger
        self.calling = calling if calling is not None else Calling()
        self._errors: deque[str] = deque(maxlen=8)
        self._warnings = 0
        if md is None:
            unzipdir, md = open_fmu(
                name, fmu_path, workdir, dirname=dirname, unzipdir=unzipdir, max_bytes=max_bytes
            )
        self.unzipdir = Path(unzipdir)
        self.md = md
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.python_backed = (self.unzipdir / "resources" / "slavemodule.txt").is_file() or (
            "pythonfmu" in (self.md.generationTool or "").lower()
        )
        self.depends_by_mode = _dependencies(self.md)
        #: declared stateless (:func:`.annotations.declares_stateless`; False if not read so): the
        #: error estimate and the rollback need not save, restore or step it again
        self.stateless = is_stateless(self.md)
        #: a step may change its outputs (False: declared stateless, its outputs follow
        #: from its inputs and parameters, which a step does not change; the master reads
        #: them again only when it writes other inputs); ``CLEAN_STATELESS_STEPS`` False:
        #: every step does (the old path, the tests' reference)
        self.step_dirties = not (self.stateless and self.CLEAN_STATELESS_STEPS)
        self.depends = self.depends_by_mode["step"]
        self.in_names: list[str] = []
        self.in_links: list[Link] = []
        self.out_names: list[str] = []
        if instantiate:
            self.instantiate()

    # ------------------------------------------------------------------ life cycle
    def check_binary(self) -> str:
        """The FMU's binary for this platform, as a path inside the FMU (refused if absent)."""
        where = f"binaries/{self.PLATFORM}/{self.md.coSimulation.modelIdentifier}.so"
        if sys.platform.startswith("linux") and not (self.unzipdir / where).is_file():
            raise MasterError(
                f"component {self.name!r}: {self.path.name} has no binary for this platform "
                f"({where})"
            )
        return where

    def instantiate(self) -> None:
        """Load the FMU's binary and call fmi2Instantiate (this runs the FMU's code)."""
        name, md = self.name, self.md
        ident = md.coSimulation.modelIdentifier
        where = self.check_binary()
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._on_log)
        self._callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self._callbacks.freeMemory = defaultCallbacks.freeMemory
        self.calling.component, self.calling.function = self, "fmi2Instantiate"
        try:
            fmu = FMU2SlaveBound(  # fmpy's FMU2Slave, bound once per process (.binding)
                guid=md.guid,
                unzipDirectory=str(self.unzipdir),
                modelIdentifier=ident,
                instanceName=name,
            )
        except Exception as exc:  # noqa: BLE001 - OSError from dlopen, AttributeError, ...
            raise MasterError(
                f"component {name!r}: cannot load the binary of {self.path.name} "
                f"({where}): {one_line(exc)}"
            ) from None
        try:
            fmu.instantiate(callbacks=self._callbacks, loggingOn=False)
        except Exception:  # noqa: BLE001 - fmpy raises a bare Exception on NULL
            detail = self.pop_error()
            try:
                fmu.freeLibrary()
            except Exception:  # noqa: BLE001, S110
                pass
            raise MasterError(
                f"component {name!r} ({self.path.name}): fmi2Instantiate failed for GUID "
                f"{md.guid} of its modelDescription.xml: "
                + (detail or "the FMU logged no reason (a GUID the binary does not accept?)")
            ) from None
        self.fmu = fmu
        # the C entry points of the hot path (module docstring: why, and why only here)
        self._c = fmu.component
        self._raw_get = fmu.dll.fmi2GetReal
        self._raw_set = fmu.dll.fmi2SetReal
        self._raw_step = fmu.dll.fmi2DoStep
        self._raw_get_state = fmu.dll.fmi2GetFMUstate
        self._raw_set_state = fmu.dll.fmi2SetFMUstate
        self._raw_free_state = fmu.dll.fmi2FreeFMUstate

    @interrupts.callback  # a signal is never raised inside it (ctypes would drop it)
    def _on_log(self, env, instance, status, category, message) -> None:
        """fmi2CallbackLogger (a plain ctypes callback per instance; never raises)."""
        try:
            text = (message or b"").decode("utf-8", "replace").replace("%%", "%")
            _LOG.debug("component %r: %s", self.name, text)  # the full text (--log-file)
            text = clean_fmu_text(text)  # no terminal escapes, cut to a sane length
            if status >= 3:
                self._errors.append(text)
            elif status in (1, 2) and self.logger is not None:
                self._warnings += 1
                if self._warnings <= 20:
                    self.logger(f"warning: component {self.name!r}: {text}")
                elif self._warnings == 21:
                    self.logger(f"warning: component {self.name!r}: further warnings not shown")
        except BaseException:  # noqa: BLE001, S110 - a logger callback must never raise
            pass

    def pop_error(self) -> str | None:
        """The last error message the FMU logged (and forget it), or None."""
        if not self._errors:
            return None
        msg = self._errors[-1]
        self._errors.clear()
        return msg

    def _fail(self, function: str, status: int) -> FMUStatusError:
        if status > self.failed:
            self.failed = status
        return FMUStatusError(self, function, status)

    def call(self, method: str, *args, t: float | None = None, **kwargs):
        """fmpy's wrapper ``method`` (``"setupExperiment"``, ``"reset"``, ...); a failure
        as one MasterError naming the component, the function and the time ``t``."""
        if self.fmu is None:
            raise MasterError(f"component {self.name!r} is not instantiated (system closed?)")
        self.calling.component = self
        self.calling.function = self.PREFIX + method[:1].upper() + method[1:]
        try:
            return getattr(self.fmu, method)(*args, **kwargs)
        except Exception as exc:  # fmpy raises FMICallException on fmi2Error/fmi2Fatal
            raise self._call_error(method, exc, t) from None

    def _call_error(self, method: str, exc: Exception, t: float | None) -> MasterError:
        self._note_failure(exc)
        return MasterError(
            f"component {self.name!r} ({self.path.name}) failed in {method} at "
            f"t = {fmt_t(t)} s: {self.pop_error() or one_line(exc)}"
        )

    # FMU state: the C entry points, as fmpy's getFMUstate/setFMUstate/freeFMUstate call
    # them (the error estimate saves and restores every step: fmpy's wrappers' own cost)
    def save_state(self, t: float) -> ctypes.c_void_p:
        """fmi2GetFMUstate: a new state of the instance (free it with :meth:`free_state`)."""
        state = ctypes.c_void_p()
        self._state_call("getFMUstate", self._raw_get_state, ctypes.byref(state), t)
        return state

    def restore_state(self, state: ctypes.c_void_p, t: float) -> None:
        """fmi2SetFMUstate of a state :meth:`save_state` gave."""
        self._state_call("setFMUstate", self._raw_set_state, state, t)

    def free_state(self, state: ctypes.c_void_p, t: float) -> None:
        """fmi2FreeFMUstate."""
        self._state_call("freeFMUstate", self._raw_free_state, ctypes.byref(state), t)

    def _state_call(self, method: str, fn, arg, t: float) -> None:
        """One FMU-state call; a failure as :meth:`call`'s MasterError (same words)."""
        if self.fmu is None:
            raise MasterError(f"component {self.name!r} is not instantiated (system closed?)")
        name = self.PREFIX + method[:1].upper() + method[1:]
        self.calling.component, self.calling.function = self, name
        status = fn(self._c, arg)
        if status > 1:
            raise self._call_error(method, FMICallException(name, status), t)

    def _note_failure(self, exc: Exception) -> None:
        status = getattr(exc, "status", 3)
        self.failed = max(self.failed, status if isinstance(status, int) else 3)

    def forget_inputs(self) -> None:
        """The inputs the FMU holds are no longer known (a reset, a restored state, another
        point's trial): the next propagation writes every input again."""
        self._last_in = None

    def set_value(self, var, value, origin: str) -> None:
        """Write one (already converted) value with fmpy's typed setter; a refusal as one
        MasterError naming ``origin``, the variable and the FMU's message."""
        setter = self.SETTERS.get(var.type)
        if setter is None:
            raise MasterError(f"{origin}: {self.name}.{var.name} is a {var.type}; cannot set it")
        self.dirty = True
        self._last_in = None  # an input set by hand: the next propagation writes all again
        self.calling.component, self.calling.function = self, self.PREFIX + "S" + setter[1:]
        try:
            getattr(self.fmu, setter)([var.valueReference], [value])
        except Exception as exc:  # noqa: BLE001 - fmpy's FMICallException
            self._note_failure(exc)
            detail = self.pop_error() or one_line(exc)
            raise MasterError(
                f"{origin}: component {self.name!r} ({self.path.name}) refused "
                f"{var.name} = {value!r}: {detail}"
            ) from None

    def get_values(self, vtype: str, vrs: list[int]) -> list | None:
        """fmpy's typed getter of ``vtype`` for ``vrs`` (None: a type FMI cannot get);
        exceptions are fmpy's."""
        getter = self.GETTERS.get(vtype)
        if getter is None:
            return None
        self.calling.component, self.calling.function = self, self.PREFIX + "G" + getter[1:]
        return getattr(self.fmu, getter)(vrs)

    def finalize_buffers(self) -> None:
        n_in, n_out = len(self.in_names), len(self.out_names)
        self._in_vr = (ctypes.c_uint * n_in)(*[self.vr[n] for n in self.in_names])
        self._in_val = (ctypes.c_double * n_in)()
        self._last_in: list[float] | None = None
        self._sources = None  # (source's out_val, slot, factor, offset) per input: set_inputs
        self._subsets: dict[tuple[int, ...], tuple] = {}  # late inputs -> their buffers
        self.dirty = True
        self.out_val = [0.0] * n_out
        #: ``out_val`` holds feed-through outputs read from the FMU in the current mode (not
        #: the zeros they start as): an algebraic loop may start from them
        self.held = False
        self._plans = {mode: self._split(deps) for mode, deps in self.depends_by_mode.items()}
        #: recorded outputs that are not connected, read in step mode with the connected
        #: ones of their kind (:meth:`carry`); their values, as the last reads gave them
        self.carried_names: tuple[str, ...] = ()
        self.carried: list[float] = []
        self.use("step")

    def _split(self, deps: dict[str, set[str]], st_more=(), ft_more=()):
        """Connected outputs split into state-only (no input dependency) and feed-through;
        per kind (its slots, the value references read and their value buffer, the
        position in ``carried`` of the outputs ``st_more``/``ft_more`` read after them)."""
        st = [i for i, n in enumerate(self.out_names) if not deps.get(n)]
        ft = [i for i, n in enumerate(self.out_names) if deps.get(n)]

        def arrays(idx, more, at):
            names = [self.out_names[i] for i in idx] + list(more)
            vr = (ctypes.c_uint * len(names))(*[self.vr[n] for n in names])
            return idx, vr, (ctypes.c_double * len(names))(), (at if more else None)

        return arrays(st, st_more, 0), arrays(ft, ft_more, len(st_more))

    def use(self, mode: str) -> None:
        """Select the dependencies of 'init' (initialization mode) or 'step' mode."""
        (self._st_idx, self._st_vr, self._st_val, self._st_at), (
            self._ft_idx, self._ft_vr, self._ft_val, self._ft_at,
        ) = self._plans[mode]  # fmt: skip
        self.depends = self.depends_by_mode[mode]
        self.feedthrough = bool(self._ft_idx)
        self._mode = mode

    def carry(self, st_names: list[str], ft_names: list[str]) -> None:
        """In step mode, read the outputs ``st_names`` (depending on no input) with the
        connected state outputs and ``ft_names`` with the connected feed-through ones, in
        the same fmi2GetReal, into ``carried`` (``st_names`` first; read once now: the
        values the FMU holds). For a recorder (:func:`.recorder.row_getter`): an output
        nobody is connected to then costs no fmi2GetReal of its own (issue 30); the
        caller chooses only outputs whose inputs no later write of the propagation
        changes (none for ``st_names``)."""
        names = tuple(st_names) + tuple(ft_names)
        if names == self.carried_names:
            return
        self.carried_names = names
        self._plans["step"] = self._split(self.depends_by_mode["step"], st_names, ft_names)
        self.use(self._mode)
        self.carried = [0.0] * len(names)
        if names:
            vrs = (ctypes.c_uint * len(names))(*[self.vr[n] for n in names])
            vals = (ctypes.c_double * len(names))()
            self.read_reals(vrs, vals)
            self.carried[:] = vals

    # ------------------------------------------------------------------ hot path
    #: the instance changed behind the connections (a step, a parameter or state written,
    #: a reset): its outputs must be read again even if its inputs are the same
    dirty = True

    def set_inputs(self, comps: list[FMUComponent], late: tuple[int, ...] | None = None) -> bool:
        """Write the connected inputs; False (and no FMI call) if they are the values the
        FMU already holds, so a component whose inputs did not change is not recomputed.
        ``late``: the indices of the only inputs that may have changed since the last
        write (:class:`~.graph.WriteOnly`): when the others hold, only those are written
        (an FMU whose outputs do not depend on them then computes nothing again)."""
        if not self.in_names:
            return False
        sources = self._sources
        if sources is None:  # once per connection (every out_val is made by _connect)
            sources = self._sources = tuple(
                (comps[k.src].out_val, k.src_slot, k.factor, k.offset) for k in self.in_links
            )
        new = [ov[slot] * factor + offset for ov, slot, factor, offset in sources]
        last = self._last_in
        if new == last:
            return False
        vrs, v = self._in_vr, self._in_val
        if late is not None and last is not None:
            held, vrs, v = self._subsets.get(late) or self._subset(late)
            if all(new[i] == last[i] for i in held):
                v[:] = [new[i] for i in late]
            else:
                vrs, v = self._in_vr, self._in_val
                v[:] = new
        else:
            v[:] = new
        self._last_in = None  # unknown until the FMU accepted them
        calling = self.calling
        calling.component, calling.function = self, self.SET_REAL
        status = self._raw_set(self._c, vrs, len(v), v)
        if status > 1:
            raise self._fail(self.SET_REAL, status)
        self._last_in = new
        return True

    def _subset(self, late: tuple[int, ...]):
        """(the other inputs' indices, value references and a value buffer of ``late``)."""
        held = tuple(i for i in range(len(self.in_names)) if i not in late)
        vr = (ctypes.c_uint * len(late))(*[self._in_vr[i] for i in late])
        self._subsets[late] = got = (held, vr, (ctypes.c_double * len(late))())
        return got

    def get_state_outputs(self) -> None:
        """Read the connected outputs that depend on no input (valid in any order), and
        the carried ones of that kind (:meth:`carry`)."""
        if self._st_vr:
            self._read(self._st_idx, self._st_vr, self._st_val, self._st_at)

    def get_outputs(self) -> None:
        """Read the connected feed-through outputs (after the inputs were set), and the
        carried ones of that kind (:meth:`carry`)."""
        if self._ft_vr:
            self._read(self._ft_idx, self._ft_vr, self._ft_val, self._ft_at)
        self.held = True

    def _read(self, idx, vrs, vals, at=None) -> None:
        """fmi2GetReal of ``vrs`` into the connected-output slots ``idx`` and the values
        after them into ``carried`` from ``at``; a connected NaN/inf fails (a carried one
        is the recorder's to refuse, as any recorded value)."""
        self.read_reals(vrs, vals)
        ov = self.out_val
        acc = 0.0
        for k, i in enumerate(idx):
            ov[i] = x = vals[k]
            acc += x
        if at is not None:
            n = len(idx)
            self.carried[at : at + len(vals) - n] = vals[n:]
        if acc - acc != 0.0:  # a NaN or inf among them (or an overflow of the sum)
            self._check_finite(idx)

    def read_reals(self, vrs, vals) -> None:
        """fmi2GetReal of the ctypes array ``vrs`` into the ctypes array ``vals``."""
        calling = self.calling
        calling.component, calling.function = self, "fmi2GetReal"
        status = self._raw_get(self._c, vrs, len(vrs), vals)
        if status > 1:
            raise self._fail("fmi2GetReal", status)

    def write_reals(self, vrs, vals) -> None:
        """fmi2SetReal of the ctypes array ``vals`` to ``vrs`` (the instance is dirty)."""
        self.dirty = True
        calling = self.calling
        calling.component, calling.function = self, "fmi2SetReal"
        status = self._raw_set(self._c, vrs, len(vrs), vals)
        if status > 1:
            raise self._fail("fmi2SetReal", status)

    def _check_finite(self, idx) -> None:
        for i in idx:
            v = self.out_val[i]
            if not math.isfinite(v):
                raise FMUValueError(self, self.out_names[i], v)

    def do_step(self, t: float, h: float) -> None:
        if self.step_dirties:
            self.dirty = True
        calling = self.calling
        calling.component, calling.function = self, "fmi2DoStep"
        status = self._raw_step(self._c, t, h, 1)
        if status > 1:
            raise self._fail("fmi2DoStep", status)

    def terminate(self) -> None:
        """fmi2Terminate and fmi2FreeInstance, as far as FMI allows after a failure: after
        fmi2Error only fmi2FreeInstance, after fmi2Fatal or a hang nothing (pythonfmu
        would crash the process on a call to an instance it already freed)."""
        fmu, self.fmu = self.fmu, None
        if fmu is None or self.hung or self.failed >= 4:
            return
        self.calling.component, self.calling.function = self, self.PREFIX + "Terminate"
        if self.failed < 3:
            try:
                fmu.terminate()
            except Exception:  # noqa: BLE001, S110 - best effort on the way out
                pass
        try:
            fmu.freeInstance()
        except Exception:  # noqa: BLE001, S110
            pass


__all__ = ["FMUComponent", "Link", "read_fmu_description", "unit_of"]
