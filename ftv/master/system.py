"""The co-simulation master: an SSP system of FMI 2.0 co-simulation FMUs run with fmpy.

Algorithm (fixed communication step h):

1. At each communication point the connected values are propagated through the
   direct feed-through graph (from the FMUs' ModelStructure dependencies): components
   whose connected outputs depend on no input go first, the rest in topological order,
   so a chain like controls -> coflow_map -> engine -> nozzle -> airframe is consistent at
   one instant (Gauss-Seidel over the graph). A cycle of feed-through is an algebraic
   loop: it is iterated to a relative tolerance and reported if it does not converge.
2. Every FMU then steps from t to t + h with its inputs held (zero-order hold); so the
   coupling error is first order in h.

Connections convert between compatible units (``ftv.units``) and refuse incompatible
ones. Results are recorded at every communication point.

Robustness (the files and FMUs come from other teams and tools):

* Archives (.ssp, .fmu) are unpacked with :func:`ftv.ssp.archive.extract_ssp` into one
  temporary work directory per system (entries escaping it, symbolic links, more than
  ``MAX_FILES`` entries or ``MAX_BYTES`` unpacked are refused; the whole work directory
  has the same byte budget); the directory is removed by :meth:`CoSimSystem.close`, on
  every failure while loading, and at garbage collection or interpreter exit otherwise.
  A component's FMU and parameter files must lie inside the SSP.
* Before any FMU code runs (loading its binary runs code), the master names every FMU
  it will load: component, model name, GUID, generation tool, file (``log``).
* Bad input gives one-line errors (:class:`MasterError`, :class:`~.ssd.SSDError`,
  :class:`~ftv.ssp.archive.SSPArchiveError`) that name the file and the element.
* An FMU returning fmi2Discard/fmi2Error/fmi2Fatal, or a NaN/inf in a connected or
  recorded output, stops the run with a message naming the component, the FMI function,
  the time and what it returned (with the FMU's own logged message); ``simulate`` keeps
  the rows up to that point (``NAME.partial``).
* ``step_timeout``: a watchdog thread bounds the wall-clock time of each communication
  step (and of each propagation / initialization). A call that overruns gets an
  exception raised asynchronously in the calling thread
  (``PyThreadState_SetAsyncExc``); a Python-backed FMU (FtvSlave) turns it into
  fmi2Error, and the master reports the hang. Limits: the exception is delivered only
  when Python bytecode runs, so an FMU blocked in native code (a C FMU, ``time.sleep``,
  a blocking read) or one that swallows the exception cannot be interrupted; then,
  ``step_timeout`` (at least 1 s) later, the master writes what it has (partial
  results, error file) and ends the process with exit status 124 (``exit_on_hang``;
  False waits forever). A native loop that never releases the GIL cannot even be
  detected: run FMUs you do not trust in a separate process with an OS time limit.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import logging
import math
import os
import re
import shutil
import sys
import tempfile
import threading
import time
import urllib.parse
import weakref
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    defaultCallbacks,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from .. import __version__ as FTV_VERSION
from ..fmi.provenance import code_digest
from ..messages import clean_fmu_text
from ..messages import one_line as _one_line
from ..ssp.archive import MAX_BYTES, SSPArchiveError, check_ssp_folder, extract_ssp
from ..ssp.xmlsafe import DTDError, XMLSyntaxError, parse_without_dtd
from ..units import UnitError, canonical, compatible, convert
from .results import ResultWriter
from .ssd import SSDError, SystemStructure, read_ssd, read_ssv

_LOG = logging.getLogger("ftv.master")

#: refuse a run of more communication steps than this (a typo in --step, not a study)
MAX_STEPS = 100_000_000
#: exit status of the process when an FMU hangs beyond interruption (as GNU timeout)
HANG_EXIT_STATUS = 124


class MasterError(RuntimeError):
    """A co-simulation that cannot be set up or cannot go on (message names the part)."""


class AlgebraicLoopError(MasterError):
    pass


class StepTimeoutError(MasterError):
    """An FMU call did not return within ``step_timeout`` (it was interrupted)."""


class StepTimeout(BaseException):  # noqa: N818 - raised inside the FMU, named for its log
    """Raised asynchronously in the thread that overran ``step_timeout``. A BaseException,
    so that no ``except Exception`` on the way swallows it; FtvSlave turns it into
    fmi2Error, the master into :class:`StepTimeoutError`."""


_STATUS = {
    0: "fmi2OK",
    1: "fmi2Warning",
    2: "fmi2Discard",
    3: "fmi2Error",
    4: "fmi2Fatal",
    5: "fmi2Pending",
}


def _fmt_t(t: float | None) -> str:
    return "?" if t is None else f"{t:.10g}"


class FMUStatusError(MasterError):
    """An FMU returned fmi2Discard, fmi2Error or fmi2Fatal.

    ``component``, ``function``, ``status``, ``time`` (s, None if unknown) and ``detail``
    (the FMU's logged message) say what happened."""

    def __init__(
        self,
        comp,
        function: str,
        status: int,
        *,
        t: float | None = None,
        h: float | None = None,
        detail: str | None = None,
    ):
        self.component, self.function, self.status = comp.name, function, status
        self.time, self.detail, self._comp = t, detail, comp
        msg = (
            f"component {comp.name!r} ({comp.path.name}) returned "
            f"{_STATUS.get(status, status)} from {function}"
        )
        if t is not None:
            msg += f" at t = {_fmt_t(t)} s" + (f" (h = {h:g} s)" if h is not None else "")
        if detail:
            msg += f": {detail}"
        elif t is not None and status == 2:
            msg += ": the FMU did not complete the step and logged no reason"
        super().__init__(msg)

    def located(self, t: float, h: float | None = None) -> FMUStatusError:
        """The same error, with the time and the FMU's last logged error message."""
        comp = self._comp
        return FMUStatusError(
            comp, self.function, self.status, t=t, h=h, detail=self.detail or comp.pop_error()
        )


class FMUValueError(MasterError):
    """An FMU returned a NaN or an infinite value for a connected or recorded output."""

    def __init__(self, comp, variable: str, value: float, *, t: float | None = None):
        self.component, self.variable, self.value, self.time = comp.name, variable, value, t
        self._comp = comp
        at = f" at t = {_fmt_t(t)} s" if t is not None else ""
        super().__init__(
            f"component {comp.name!r} ({comp.path.name}) returned {variable} = {value!r} from "
            f"fmi2GetReal{at}; every exchanged value must be a finite number"
        )

    def located(self, t: float, h: float | None = None) -> FMUValueError:
        return FMUValueError(self._comp, self.variable, self.value, t=t)


_CAUSALITY_KIND = {
    "input": "input",
    "output": "output",
    "parameter": "parameter",
    "calculatedParameter": "calculatedParameter",
}
_SETTABLE = ("parameter", "input")
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_BOOL_TEXT = {"true": True, "1": True, "yes": True, "on": True,
              "false": False, "0": False, "no": False, "off": False}  # fmt: skip


def _parse_setting(text: str, target_unit: str) -> float:
    """A value from the command line: ``"50"`` (in the variable's unit) or ``"50 kg"``."""
    from ..units import UNITS, parse_quantity

    if re.search(r"[A-Za-z%°]", text.replace("e", "").replace("E", "")):
        si_unit = UNITS[canonical(target_unit)][0]
        return convert(parse_quantity(text, expect=si_unit), si_unit, target_unit)
    return float(text)


def _unit_of(var) -> str | None:
    if var.unit:
        return var.unit
    if var.declaredType is not None and getattr(var.declaredType, "unit", None):
        return var.declaredType.unit
    return None


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        while chunk := fh.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()


def _tree_size(root: Path) -> int:
    total = 0
    for dirpath, _dirs, files in os.walk(root):
        for f in files:
            try:
                total += os.lstat(os.path.join(dirpath, f)).st_size
            except OSError:
                pass
    return total


def _inside(path: Path, root: Path) -> bool:
    """``path`` lexically inside ``root`` (no '..' escape; symlinks are the caller's)."""
    p = Path(os.path.abspath(path))
    r = Path(os.path.abspath(root))
    return p == r or r in p.parents


def _rel(path: Path, root: Path) -> str:
    return Path(os.path.relpath(os.path.abspath(path), os.path.abspath(root))).as_posix()


@dataclass
class _Link:
    src: int  # index of the source component
    src_slot: int  # index into the source's connected-output buffer
    factor: float
    offset: float


_SetAsyncExc = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_ulong, ctypes.c_void_p)(
    ("PyThreadState_SetAsyncExc", ctypes.pythonapi)
)


class _Watchdog:
    """Bounds the wall-clock time of the master's calls into the FMUs (see module doc).

    ``arm``/``disarm`` around a call cost a lock and a clock read, nothing else; the
    thread polls every ``min(0.1, timeout / 20)`` s."""

    def __init__(self, system: CoSimSystem, timeout: float, exit_on_hang: bool):
        self.timeout = float(timeout)
        self.grace = max(1.0, self.timeout)
        self.exit_on_hang = exit_on_hang
        self._system = weakref.ref(system)
        self._lock = threading.Lock()
        self._armed = False
        self._deadline = 0.0
        self._fired_at = 0.0
        self._tid = 0
        self.fired: dict | None = None  # what was interrupted, once it was
        self.abandon: list[Callable[[str], None]] = []  # called before the process ends
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ftv-master-watchdog", daemon=True)
        self._thread.start()

    def arm(self) -> None:
        with self._lock:
            self._tid = threading.get_ident()
            self._deadline = time.monotonic() + self.timeout
            self.fired = None
            self._armed = True

    def disarm(self) -> None:
        """End the guarded call; after it returns no StepTimeout is pending any more."""
        with self._lock:
            if self._armed:
                self._armed = False
                if self.fired is not None:
                    _SetAsyncExc(self._tid, None)  # clear it, if not delivered yet

    def close(self) -> None:
        self._stop.set()

    def _run(self) -> None:
        poll = min(0.1, max(0.002, self.timeout / 20))
        while not self._stop.wait(poll):
            give_up = False
            with self._lock:
                if not self._armed:
                    continue
                now = time.monotonic()
                if self.fired is None:
                    if now >= self._deadline:
                        self.fired = self._what()
                        self._fired_at = now
                        _SetAsyncExc(self._tid, id(StepTimeout))
                elif now >= self._fired_at + self.grace:
                    give_up = True
            if give_up:
                self._give_up()
                return

    def _what(self) -> dict:
        """Which component and FMI function the stuck thread is in, and where."""
        info = {"component": None, "function": "an FMU call", "where": "", "t": None}
        system = self._system()
        if system is not None:
            info["t"] = system.time
            info["function"] = system._activity
        frame = sys._current_frames().get(self._tid)
        innermost = frame
        here = __file__
        while frame is not None:
            code = frame.f_code
            if code.co_filename == here:
                loc = frame.f_locals
                comp = loc.get("self") if code.co_name in _COMPONENT_CALLS else loc.get("comp")
                if isinstance(comp, FMUComponent):
                    info["component"] = comp
                    info["function"] = _COMPONENT_CALLS.get(code.co_name) or info["function"]
                    method = str(loc.get("method", "")) if code.co_name == "_call" else ""
                    if method:
                        info["function"] = "fmi2" + method[:1].upper() + method[1:]
                    break
            frame = frame.f_back
        if innermost is not None:
            if innermost.f_code.co_filename == here:
                info["where"] = "in the FMU's native code"
            else:
                info["where"] = (
                    f"in {Path(innermost.f_code.co_filename).name}:{innermost.f_lineno} "
                    f"({innermost.f_code.co_name})"
                )
        return info

    def describe(self) -> str:
        info = self.fired or {}
        comp = info.get("component")
        who = f"component {comp.name!r} ({comp.path.name})" if comp is not None else "an FMU"
        where = f", {info['where']}" if info.get("where") else ""
        return (
            f"{who} did not return from {info.get('function')} at t = {_fmt_t(info.get('t'))} s "
            f"within the step timeout of {self.timeout:g} s{where}"
        )

    def _give_up(self) -> None:
        msg = (
            f"{self.describe()}; interrupting it did not free it (blocked in native code, "
            f"or it ignores the interruption) for another {self.grace:g} s"
        )
        comp = (self.fired or {}).get("component")
        if comp is not None:
            comp.hung = True
        for cb in list(self.abandon):
            try:
                cb(msg)
            except BaseException:  # noqa: BLE001, S110 - the process ends anyway
                pass
        if not self.exit_on_hang:
            _LOG.error("%s; waiting for it (exit_on_hang=False)", msg)
            return
        system = self._system()
        try:
            if system is not None:
                system._finalizer()  # os._exit skips the interpreter's clean-up
        except BaseException:  # noqa: BLE001, S110
            pass
        try:
            sys.stderr.write(
                f"ftv: error: {msg}; ending the process (exit status {HANG_EXIT_STATUS})\n"
            )
            sys.stderr.flush()
        finally:
            # Not a shutdown work-around: the main thread is stuck inside an FMU's native
            # call and cannot be interrupted, so no orderly exit (sys.exit ends only this
            # watchdog thread) can happen. The results so far were written above; the
            # process ends with the documented hang status 124 (README, `ftv --help`).
            os._exit(HANG_EXIT_STATUS)


class FMUComponent:
    """One FMU instance in the system, with preallocated ctypes buffers.

    The FMU is unpacked (safely) into ``workdir/<dirname>`` and its modelDescription.xml
    read and validated; ``instantiate=False`` defers loading its binary (which runs the
    FMU's code) to :meth:`instantiate`. ``logger(message)`` receives the FMU's warnings.
    """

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
    ):
        fmu_path = Path(fmu_path)
        self.name = name
        self.path = fmu_path
        self.fmu: FMU2Slave | None = None
        self.failed = 0  # worst status an FMI call returned (3: error, 4: fatal)
        self.hung = False  # a call never returned: no call on this instance any more
        self.logger = logger
        self._errors: deque[str] = deque(maxlen=8)
        self._warnings = 0
        if not fmu_path.is_file():
            raise MasterError(
                f"component {name!r}: FMU {fmu_path} not found; run 'python build_fmus.py' "
                "or correct the component's source"
            )
        if unzipdir is None:
            safe = re.sub(r"[^A-Za-z0-9_.-]", "_", name)[:40]
            unzipdir = Path(workdir) / (dirname or f"fmu_{safe}")
            try:
                extract_ssp(fmu_path, unzipdir, max_bytes=max_bytes, require_ssd=False)
            except SSPArchiveError as exc:
                raise MasterError(f"component {name!r}: {exc}") from None
        self.unzipdir = Path(unzipdir)
        self.md = _read_model_description(name, fmu_path, self.unzipdir)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.python_backed = (self.unzipdir / "resources" / "slavemodule.txt").is_file() or (
            "pythonfmu" in (self.md.generationTool or "").lower()
        )
        # direct feed-through: output name -> names of inputs it depends on, in step mode
        # (ModelStructure/Outputs) and in initialization mode (InitialUnknowns)
        inputs = {v.name for v in self.md.modelVariables if v.causality == "input"}
        self.depends_by_mode: dict[str, dict[str, set[str]]] = {}
        for mode, unknowns in (("step", self.md.outputs), ("init", self.md.initialUnknowns)):
            deps_map: dict[str, set[str]] = {}
            for unk in unknowns:
                deps = unk.dependencies
                if deps is None:  # not declared: depends on every input (FMI default)
                    deps_map[unk.variable.name] = set(inputs)
                else:
                    deps_map[unk.variable.name] = {d.name for d in deps if d.name in inputs}
            self.depends_by_mode[mode] = deps_map
        for oname, deps in self.depends_by_mode["step"].items():  # outputs not listed initially
            self.depends_by_mode["init"].setdefault(oname, deps)
        self.depends = self.depends_by_mode["step"]
        self.in_names: list[str] = []
        self.in_links: list[_Link] = []
        self.out_names: list[str] = []
        if instantiate:
            self.instantiate()

    # ------------------------------------------------------------------ life cycle
    def instantiate(self) -> None:
        """Load the FMU's binary and call fmi2Instantiate (this runs the FMU's code)."""
        name, md = self.name, self.md
        ident = md.coSimulation.modelIdentifier
        lib = self.unzipdir / "binaries" / "linux64" / f"{ident}.so"
        if sys.platform.startswith("linux") and not lib.is_file():
            raise MasterError(
                f"component {name!r}: {self.path.name} has no binary for this platform "
                f"(binaries/linux64/{ident}.so)"
            )
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._on_log)
        self._callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self._callbacks.freeMemory = defaultCallbacks.freeMemory
        try:
            fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=str(self.unzipdir),
                modelIdentifier=ident,
                instanceName=name,
            )
        except Exception as exc:  # noqa: BLE001 - OSError from dlopen, AttributeError, ...
            raise MasterError(
                f"component {name!r}: cannot load the binary of {self.path.name} "
                f"(binaries/linux64/{ident}.so): {_one_line(exc)}"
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
        # the C entry points for the hot path, from the library fmpy loaded (its public
        # ``dll``; fmpy gave them their argument types): fmpy's wrappers add ~10 us a call
        self._c = fmu.component
        self._raw_get = fmu.dll.fmi2GetReal
        self._raw_set = fmu.dll.fmi2SetReal
        self._raw_step = fmu.dll.fmi2DoStep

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

    def finalize_buffers(self) -> None:
        n_in, n_out = len(self.in_names), len(self.out_names)
        self._in_vr = (ctypes.c_uint * n_in)(*[self.vr[n] for n in self.in_names])
        self._in_val = (ctypes.c_double * n_in)()
        self._last_in: list[float] | None = None
        self.dirty = True
        self.out_val = [0.0] * n_out
        self._plans = {mode: self._split(deps) for mode, deps in self.depends_by_mode.items()}
        self.use("step")

    def _split(self, deps: dict[str, set[str]]):
        """Connected outputs split into state-only (no input dependency) and feed-through."""
        st = [i for i, n in enumerate(self.out_names) if not deps.get(n)]
        ft = [i for i, n in enumerate(self.out_names) if deps.get(n)]

        def arrays(idx):
            vr = (ctypes.c_uint * len(idx))(*[self.vr[self.out_names[i]] for i in idx])
            return idx, vr, (ctypes.c_double * len(idx))()

        return arrays(st), arrays(ft)

    def use(self, mode: str) -> None:
        """Select the dependencies of 'init' (initialization mode) or 'step' mode."""
        (self._st_idx, self._st_vr, self._st_val), (self._ft_idx, self._ft_vr, self._ft_val) = (
            self._plans[mode]
        )
        self.depends = self.depends_by_mode[mode]
        self.feedthrough = bool(self._ft_idx)

    # ------------------------------------------------------------------ hot path
    #: the instance changed behind the connections (a step, a parameter or state written,
    #: a reset): its outputs must be read again even if its inputs are the same
    dirty = True

    def set_inputs(self, comps: list[FMUComponent]) -> bool:
        """Write the connected inputs; False (and no FMI call) if they are the values the
        FMU already holds, so a component whose inputs did not change is not recomputed."""
        if not self.in_names:
            return False
        new = [
            comps[link.src].out_val[link.src_slot] * link.factor + link.offset
            for link in self.in_links
        ]
        if new == self._last_in:
            return False
        v = self._in_val
        for i, x in enumerate(new):
            v[i] = x
        self._last_in = None  # unknown until the FMU accepted them
        status = self._raw_set(self._c, self._in_vr, len(v), v)
        if status > 1:
            raise self._fail("fmi2SetReal", status)
        self._last_in = new
        return True

    def get_state_outputs(self) -> None:
        """Read the connected outputs that depend on no input (valid in any order)."""
        if self._st_idx:
            self._read(self._st_idx, self._st_vr, self._st_val)

    def get_outputs(self) -> None:
        """Read the connected feed-through outputs (after the inputs were set)."""
        if self._ft_idx:
            self._read(self._ft_idx, self._ft_vr, self._ft_val)

    def _read(self, idx, vrs, vals) -> None:
        """fmi2GetReal of ``vrs`` into the connected-output slots ``idx``; NaN/inf fail."""
        status = self._raw_get(self._c, vrs, len(idx), vals)
        if status > 1:
            raise self._fail("fmi2GetReal", status)
        ov = self.out_val
        acc = 0.0
        for k, i in enumerate(idx):
            ov[i] = x = vals[k]
            acc += x
        if acc - acc != 0.0:  # a NaN or inf among them (or an overflow of the sum)
            self._check_finite(idx)

    def _check_finite(self, idx) -> None:
        for i in idx:
            v = self.out_val[i]
            if not math.isfinite(v):
                raise FMUValueError(self, self.out_names[i], v)

    def do_step(self, t: float, h: float) -> None:
        self.dirty = True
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
        if self.failed < 3:
            try:
                fmu.terminate()
            except Exception:  # noqa: BLE001, S110 - best effort on the way out
                pass
        try:
            fmu.freeInstance()
        except Exception:  # noqa: BLE001, S110
            pass


# the FMUComponent methods that call an FMI function (for the watchdog's report)
_COMPONENT_CALLS = {
    "do_step": "fmi2DoStep",
    "set_inputs": "fmi2SetReal",
    "get_outputs": "fmi2GetReal",
    "get_state_outputs": "fmi2GetReal",
    "terminate": "fmi2Terminate",
    "instantiate": "fmi2Instantiate",
}


# what a guarded call is doing, when no FMU call shows on the stuck thread's stack
_ACTIVITY = {
    "_initialize": "the initialization",
    "_exit_initialization": "fmi2ExitInitializationMode",
    "_propagate": "the propagation",
    "_step": "the communication step",
}


def _read_model_description(name: str, fmu_path: Path, unzipdir: Path):
    """The unpacked FMU's modelDescription.xml, validated (FMI 2.0 schema and fmpy's
    checks); one-line MasterError naming the file and the problem."""
    label = f"component {name!r}: {fmu_path.name}: modelDescription.xml"
    md_file = unzipdir / "modelDescription.xml"
    if not md_file.is_file():
        raise MasterError(f"{label} is missing; not an FMU")
    try:  # a DTD anywhere in the file (not only in its first bytes) is refused
        parse_without_dtd(md_file)
    except OSError as exc:
        raise MasterError(f"{label}: cannot read: {exc.strerror or exc}") from None
    except XMLSyntaxError as exc:
        raise MasterError(f"{label}: not well-formed XML: {_one_line(exc.msg)}") from None
    except DTDError as exc:
        raise MasterError(
            f"{label}: declares a DTD ({exc.dtd}), which FMI does not use; refusing to read it"
        ) from None
    try:
        md = read_model_description(str(md_file), validate=True)
    except Exception as exc:  # noqa: BLE001 - fmpy raises ValidationError, lxml errors, ...
        problems = getattr(exc, "problems", None)
        if problems:
            more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
            raise MasterError(
                f"{label} does not validate (FMI 2.0): {_one_line(problems[0])}{more}"
            ) from None
        raise MasterError(f"{label} cannot be read: {_one_line(exc)}") from None
    if md.fmiVersion != "2.0":
        raise MasterError(f"{label}: fmiVersion {md.fmiVersion!r}; the master runs FMI 2.0 FMUs")
    if md.coSimulation is None:
        raise MasterError(
            f"{label}: no <CoSimulation> element; {fmu_path.name} is not a co-simulation FMU"
        )
    ident = md.coSimulation.modelIdentifier or ""
    if not _IDENT.match(ident):
        raise MasterError(
            f"{label}: <CoSimulation modelIdentifier={ident!r}> is not a C identifier "
            "(it names the binary file; refusing a path)"
        )
    if not md.guid:
        raise MasterError(f"{label}: <fmiModelDescription> has no guid")
    return md


def _drop_unused_parameters(structure, comp_decl, md) -> None:
    """A swapped-in FMU need not have the parameters of the FMU it replaces (a slot's
    contract is its connected variables, ftv.core.slots): drop the parameter connectors it
    lacks that no connection uses."""
    names = {v.name for v in md.modelVariables}
    used = {(c.start_element, c.start_connector) for c in structure.connections} | {
        (c.end_element, c.end_connector) for c in structure.connections
    }
    for con in list(comp_decl.connectors.values()):
        if (
            con.kind in ("parameter", "calculatedParameter")
            and con.name not in names
            and (comp_decl.name, con.name) not in used
        ):
            del comp_decl.connectors[con.name]


def _check_swap(comp_decl, md, fmu_path: Path) -> None:
    """A swapped-in FMU must have every connector of the component, same causality, unit."""
    byname = {v.name: v for v in md.modelVariables}
    for con in comp_decl.connectors.values():
        var = byname.get(con.name)
        if var is None:
            raise MasterError(
                f"swap {comp_decl.name}={fmu_path}: the FMU has no variable {con.name!r} "
                f"(connector {con.kind}) that the system connects"
            )
        if var.causality != con.kind:
            raise MasterError(
                f"swap {comp_decl.name}={fmu_path}: {con.name!r} is {var.causality} in the FMU "
                f"but {con.kind} in the system"
            )
        u1, u2 = _unit_of(var) or "1", con.unit or "1"
        try:
            ok = compatible(u1, u2)
        except UnitError:
            ok = u1 == u2
        if not ok:
            raise MasterError(
                f"swap {comp_decl.name}={fmu_path}: {con.name!r} has unit {u1!r} in the FMU but "
                f"{u2!r} in the system"
            )


def _check_variant_name(variant: str) -> None:
    if (
        not isinstance(variant, str)
        or "/" in variant
        or "\\" in variant
        or "\0" in variant
        or variant.startswith(".")
    ):
        raise MasterError(
            f"variant {variant!r}: a variant is the name of an .ssd in the SSP (no path)"
        )


def resolve_ssd(ssp: str | Path, variant: str | None, workdir: Path) -> tuple[Path, Path]:
    """(ssd file, archive root) for an .ssp archive or an unpacked directory."""
    ssp = Path(ssp)
    if variant not in (None, "", "default"):
        _check_variant_name(variant)
    if ssp.is_file():
        root = Path(workdir) / "ssp"
        extract_ssp(ssp, root)
    elif ssp.is_dir():
        root = ssp
        check_ssp_folder(root)  # no symbolic link that leads out of the folder
    else:
        raise MasterError(f"SSP {ssp} not found (give an .ssp archive or an SSP directory)")
    if variant in (None, "", "default"):
        cands = [root / "SystemStructure.ssd"]
    else:
        cands = [root / f"{variant}.ssd", root / "variants" / f"{variant}.ssd"]
    for c in cands:
        if c.is_file():
            return c, root
    found = sorted(
        "default" if p.stem == "SystemStructure" else p.stem for p in root.glob("*.ssd")
    ) + sorted(p.stem for p in root.glob("variants/*.ssd"))
    raise MasterError(f"variant {variant or 'default'!r} not in {ssp}; variants there: {found}")


def _component_source(structure: SystemStructure, decl, ssd_path: Path, root: Path) -> Path:
    """The FMU file of a component: a relative reference inside the SSP."""
    where = f"{structure.path}:{decl.line}: <ssd:Component name={decl.name!r}>"
    src = decl.source
    parsed = urllib.parse.urlparse(src)
    if parsed.scheme not in ("", "file") or parsed.netloc or "\\" in src or "\0" in src:
        raise SSDError(
            f"{where}: source {src!r} is not a relative reference; the master loads FMUs "
            "carried inside the SSP (resources/...)"
        )
    rel = urllib.parse.unquote(parsed.path)
    if parsed.scheme == "file" or rel.startswith("/") or not rel:
        raise SSDError(
            f"{where}: source {src!r} is an absolute path; give a path relative to the .ssd, "
            "inside the SSP (resources/...)"
        )
    cands = [ssd_path.parent / rel, root / rel]
    inside = [c for c in cands if _inside(c, root)]
    if not inside:
        raise SSDError(
            f"{where}: source {src!r} points outside the SSP ({root}); an SSP carries its "
            "FMUs (resources/...)"
        )
    for c in inside:
        if c.is_file():
            return Path(os.path.normpath(c))
    return Path(os.path.normpath(inside[0]))


class CoSimSystem:
    """A loaded SSP system: FMUs instantiated, parameters applied, connections resolved.

    ``parameters``: overrides ``{"component.variable": value}`` (value in the variable's
    unit, or a string with a unit such as ``"50 kg"``); ``swaps``: ``{"component": fmu}``;
    ``algorithm``: "gauss-seidel" (default: chains resolved at each communication point
    in feed-through order) or "jacobi" (outputs of the previous point only, as libcosim).
    ``log``: called with one line per FMU before it is loaded (component, model, GUID,
    generation tool, file) and with the FMUs' warnings; default: the ``ftv.master``
    logger (INFO for the FMUs, WARNING for warnings). ``step_timeout`` (s, None: no
    limit) and ``exit_on_hang``: see the module docstring.
    """

    def __init__(
        self,
        ssp: str | Path,
        variant: str | None = None,
        parameters: dict[str, object] | None = None,
        swaps: dict[str, str | Path] | None = None,
        loop_tol: float = 1e-12,
        loop_max_iter: int = 100,
        algorithm: str = "gauss-seidel",
        *,
        log: Callable[[str], None] | None = None,
        step_timeout: float | None = None,
        exit_on_hang: bool = True,
    ):
        if algorithm not in ("gauss-seidel", "jacobi"):
            raise MasterError(f"algorithm {algorithm!r}: choose 'gauss-seidel' or 'jacobi'")
        if not (isinstance(loop_max_iter, int) and loop_max_iter >= 1):
            raise MasterError(f"loop_max_iter {loop_max_iter!r}: must be an integer >= 1")
        if not (isinstance(loop_tol, int | float) and loop_tol >= 0 and math.isfinite(loop_tol)):
            raise MasterError(f"loop_tol {loop_tol!r}: must be a finite number >= 0")
        self.algorithm = algorithm
        self.ssp, self.variant = ssp, variant
        self._log = log
        self.components: list[FMUComponent] = []
        self.loaded: list[dict] = []  # provenance of every FMU (see ``provenance``)
        self._watchdog: _Watchdog | None = None
        self._activity = "an FMU call"
        self.time = 0.0
        self.mode = "loading"
        # the pid in the name: ftv.runctl removes the folders of dead processes
        self._tmp = Path(tempfile.mkdtemp(prefix=f"ftv_master_{os.getpid()}_"))
        # removes the work directory even if close() is never called (GC, interpreter exit)
        self._finalizer = weakref.finalize(self, shutil.rmtree, str(self._tmp), True)
        self.exit_on_hang = exit_on_hang
        try:
            self.set_step_timeout(step_timeout)
            self._load(ssp, variant, parameters or {}, swaps or {}, loop_tol, loop_max_iter)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ setup
    def _say(self, msg: str, warning: bool = False) -> None:
        if self._log is not None:
            self._log(msg)
        elif warning:
            _LOG.warning("%s", msg)
        else:
            _LOG.info("%s", msg)

    def set_step_timeout(self, step_timeout: float | None) -> None:
        """Set (or, with None, remove) the wall-clock limit of one communication step."""
        if step_timeout is not None:
            ok = isinstance(step_timeout, int | float) and not isinstance(step_timeout, bool)
            if not (ok and step_timeout > 0 and math.isfinite(step_timeout)):
                raise MasterError(
                    f"step timeout {step_timeout!r}: give a positive number of seconds"
                )
        if self._watchdog is not None:
            self._watchdog.close()
            self._watchdog = None
        self.step_timeout = step_timeout
        if step_timeout is not None:
            self._watchdog = _Watchdog(self, step_timeout, self.exit_on_hang)

    def _load(self, ssp, variant, parameters, swaps, loop_tol, loop_max_iter):
        self._swapped = set(swaps)
        ssd_path, root = resolve_ssd(ssp, variant, self._tmp)
        self.root = root
        self.structure: SystemStructure = read_ssd(ssd_path, root)
        self.loop_tol, self.loop_max_iter = loop_tol, loop_max_iter
        for name in swaps:
            if name not in self.structure.components:
                raise MasterError(
                    f"--swap {name}=...: the system has no component {name!r} "
                    f"(components: {sorted(self.structure.components)})"
                )
        budget = MAX_BYTES - _tree_size(self._tmp)
        unpacked: dict[Path, Path] = {}  # FMU file -> where it is unpacked (shared)
        self.index: dict[str, int] = {}
        for k, (name, decl) in enumerate(self.structure.components.items()):
            if name in swaps:
                path = Path(swaps[name]).resolve()
                if not path.is_file():
                    raise MasterError(f"--swap {name}={path}: file not found")
                source = str(path)
            else:
                path = _component_source(self.structure, decl, ssd_path, root)
                source = decl.source
            key = path.resolve() if path.exists() else path
            unzipdir = unpacked.get(key)
            if unzipdir is None and path.is_file():
                unzipdir = self._tmp / f"fmu_{k:03d}"
                try:
                    extract_ssp(path, unzipdir, max_bytes=max(budget, 0), require_ssd=False)
                except SSPArchiveError as exc:
                    raise MasterError(f"component {name!r}: {exc}") from None
                budget -= _tree_size(unzipdir)
                unpacked[key] = unzipdir
            comp = FMUComponent(
                name,
                path,
                self._tmp,
                self._fmu_warning,
                instantiate=False,
                unzipdir=unzipdir,
            )
            if name in swaps:
                _drop_unused_parameters(self.structure, decl, comp.md)
                _check_swap(decl, comp.md, path)
            self._check_connectors(decl, comp)
            self.index[name] = len(self.components)
            self.components.append(comp)
            # an FMU unpacked from an .ssp archive is recorded as archive:member, so that
            # the record does not depend on the (random) work directory
            shown = f"{ssp}:{_rel(path, root)}" if _inside(path, self._tmp) else str(path)
            self.loaded.append(self._describe_fmu(comp, source, path, shown, swapped=name in swaps))
        self._connect()
        self._orders = {}
        for mode in ("init", "step"):
            for comp in self.components:
                comp.use(mode)
            self._order()
            self._orders[mode] = (self.groups, self.loops)
        self._use("step")
        self._parameter_sets = {
            name: [p for ssv in self._bound_sets(decl, root) for p in self._read_ssv(ssv)]
            for name, decl in self.structure.components.items()
        }
        self._overrides = dict(parameters)
        for key in self._overrides:
            cname, _ = self._split(key)
            if cname not in self.index:
                raise MasterError(
                    f"--set {key}: no component {cname!r} (components: {sorted(self.index)})"
                )
        # every check passed: name the FMUs, then load their code
        for info in self.loaded:
            self._say(
                f"loading FMU for component {info['component']!r}: {info['model_name']} "
                f"{info['guid']}, generated by {info['generation_tool'] or '(unnamed tool)'}, "
                f"from {info['source']}"
                + (
                    "; Python-backed: its code runs in this process"
                    if info["python_backed"]
                    else ""
                )
            )
        for comp in self.components:
            comp.instantiate()
        self.time = self.structure.start_time
        self.mode = "instantiated"

    def _fmu_warning(self, msg: str) -> None:
        self._say(msg, warning=True)

    @staticmethod
    def _describe_fmu(
        comp: FMUComponent, source: str, path: Path, shown: str, swapped: bool
    ) -> dict:
        md = comp.md
        return {
            "component": comp.name,
            "model_name": md.modelName,
            "guid": md.guid,
            "generation_tool": md.generationTool,
            "generation_date": md.generationDateAndTime,
            "fmi_version": md.fmiVersion,
            "source": source,
            "file": shown,
            "sha256": _sha256(path),
            "code_sha256": code_digest(path),  # the Python code the FMU verified and ran
            "python_backed": comp.python_backed,
            "swapped": swapped,
        }

    def _bound_sets(self, decl, root: Path) -> list[Path]:
        out = []
        for i, ssv in enumerate(decl.parameter_sets):
            line = decl.binding_lines[i] if i < len(decl.binding_lines) else decl.line
            if not _inside(ssv, root):
                raise SSDError(
                    f"{self.structure.path}:{line}: <ssd:ParameterBinding> of component "
                    f"{decl.name!r}: {ssv} is outside the SSP ({root})"
                )
            out.append(ssv)
        return out

    def _read_ssv(self, path: Path):
        if not path.is_file():
            raise MasterError(
                f"parameter set {path} not found (referenced by {self.structure.path})"
            )
        return read_ssv(path)

    def _check_connectors(self, decl, comp: FMUComponent) -> None:
        where = f"{self.structure.path}"
        for con in decl.connectors.values():
            at = f"{where}:{con.line or decl.line}"
            var = comp.vars.get(con.name)
            if var is None:
                raise SSDError(
                    f"{at}: connector {decl.name}.{con.name} has no variable in {comp.path.name}"
                )
            if _CAUSALITY_KIND.get(var.causality) != con.kind:
                raise SSDError(
                    f"{at}: connector {decl.name}.{con.name} is {con.kind} but "
                    f"the FMU variable is {var.causality}"
                )
            if (
                con.typed
                and con.type != var.type
                and not (con.type == "Integer" and var.type == "Enumeration")
            ):
                raise SSDError(
                    f"{at}: connector {decl.name}.{con.name} is {con.type} but the FMU "
                    f"variable is {var.type} in {comp.path.name}"
                )
            if con.unit and var.type == "Real":
                fu = _unit_of(var) or "1"
                try:
                    ok = con.unit == fu or compatible(con.unit, fu)
                except UnitError:
                    ok = False
                if not ok:
                    raise SSDError(
                        f"{at}: connector {decl.name}.{con.name} has unit {con.unit!r} but the "
                        f"FMU variable has {fu!r} in {comp.path.name}"
                    )

    def _connect(self) -> None:
        for comp in self.components:
            comp.in_names, comp.in_links, comp.out_names = [], [], []
        slots: dict[tuple[int, str], int] = {}
        pending = []
        for conn in self.structure.connections:
            s = self.index[conn.start_element]
            e = self.index[conn.end_element]
            src, dst = self.components[s], self.components[e]
            sv, dv = src.vars[conn.start_connector], dst.vars[conn.end_connector]
            if sv.causality not in ("output", "calculatedParameter") or dv.causality != "input":
                raise SSDError(
                    f"{self.structure.path}:{conn.line}: connection {conn.start_element}."
                    f"{conn.start_connector} -> {conn.end_element}.{conn.end_connector} must go "
                    f"from an output to an input (got {sv.causality} -> {dv.causality})"
                )
            if sv.type != "Real" or dv.type != "Real":
                raise SSDError(f"{self.structure.path}:{conn.line}: only Real connections")
            su, du = _unit_of(sv) or "1", _unit_of(dv) or "1"
            factor, offset = 1.0, 0.0
            if su != du:
                try:
                    if not compatible(su, du):
                        raise UnitError("")
                    factor = convert(1.0, su, du) - convert(0.0, su, du)
                    offset = convert(0.0, su, du)
                except UnitError:
                    raise SSDError(
                        f"{self.structure.path}:{conn.line}: unit mismatch: {conn.start_element}."
                        f"{conn.start_connector} [{su}] cannot connect to {conn.end_element}."
                        f"{conn.end_connector} [{du}]"
                    ) from None
            key = (s, conn.start_connector)
            if key not in slots:
                slots[key] = len(src.out_names)
                src.out_names.append(conn.start_connector)
            if conn.end_connector in dst.in_names or any(
                d is dst and n == conn.end_connector for d, n, _ in pending
            ):
                raise SSDError(
                    f"{self.structure.path}:{conn.line}: input {conn.end_element}."
                    f"{conn.end_connector} is connected twice"
                )
            pending.append((dst, conn.end_connector, _Link(s, slots[key], factor, offset)))
        for dst, name, link in pending:
            dst.in_names.append(name)
            dst.in_links.append(link)
        for comp in self.components:
            comp.finalize_buffers()

    def _order(self) -> None:
        """Topological order of the feed-through graph; SCCs (algebraic loops) grouped."""
        n = len(self.components)
        succ: list[set[int]] = [set() for _ in range(n)]
        for e, comp in enumerate(self.components):
            for link in comp.in_links:
                src = self.components[link.src]
                if src.depends.get(src.out_names[link.src_slot]):  # changes with its inputs
                    succ[link.src].add(e)
        # Tarjan's SCC (iterative: a long chain must not hit the recursion limit), then
        # order the SCCs topologically
        index: dict[int, int] = {}
        low: dict[int, int] = {}
        on: set[int] = set()
        stack: list[int] = []
        sccs: list[list[int]] = []
        counter = 0
        for root in range(n):
            if root in index:
                continue
            work = [(root, iter(sorted(succ[root])))]
            index[root] = low[root] = counter
            counter += 1
            stack.append(root)
            on.add(root)
            while work:
                v, it = work[-1]
                advanced = False
                for w in it:
                    if w not in index:
                        index[w] = low[w] = counter
                        counter += 1
                        stack.append(w)
                        on.add(w)
                        work.append((w, iter(sorted(succ[w]))))
                        advanced = True
                        break
                    if w in on:
                        low[v] = min(low[v], index[w])
                if advanced:
                    continue
                work.pop()
                if work:
                    u = work[-1][0]
                    low[u] = min(low[u], low[v])
                if low[v] == index[v]:
                    grp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        grp.append(w)
                        if w == v:
                            break
                    sccs.append(sorted(grp))
        sccs.reverse()  # Tarjan yields reverse topological order
        self.groups = sccs
        self.loops = [g for g in sccs if len(g) > 1 or g[0] in succ[g[0]]]

    def _use(self, mode: str) -> None:
        for comp in self.components:
            comp.use(mode)
            comp.dirty = True  # a mode change (or a reset) may change any output
        self.groups, self.loops = self._orders[mode]

    @staticmethod
    def _split(key: str) -> tuple[str, str]:
        if not isinstance(key, str) or "." not in key:
            raise MasterError(f"parameter {key!r} must be written component.variable")
        return tuple(key.split(".", 1))  # type: ignore[return-value]

    # ------------------------------------------------------------------ values
    def _component(self, key: str) -> tuple[FMUComponent, str]:
        cname, vname = self._split(key)
        if cname not in self.index:
            raise MasterError(f"no component {cname!r} (components: {sorted(self.index)})")
        return self.components[self.index[cname]], vname

    def _fmi_set(self, comp: FMUComponent, var, value, origin: str) -> None:
        setter = {
            "Real": comp.fmu.setReal,
            "Integer": comp.fmu.setInteger,
            "Enumeration": comp.fmu.setInteger,
            "Boolean": comp.fmu.setBoolean,
            "String": comp.fmu.setString,
        }.get(var.type)
        if setter is None:
            raise MasterError(f"{origin}: {comp.name}.{var.name} is a {var.type}; cannot set it")
        comp.dirty = True
        comp._last_in = None  # an input set by hand: the next propagation writes all again
        try:
            setter([var.valueReference], [value])
        except Exception as exc:  # noqa: BLE001 - fmpy's FMICallException
            status = getattr(exc, "status", 3)
            comp.failed = max(comp.failed, status if isinstance(status, int) else 3)
            detail = comp.pop_error() or _one_line(exc)
            raise MasterError(
                f"{origin}: component {comp.name!r} ({comp.path.name}) refused "
                f"{var.name} = {value!r}: {detail}"
            ) from None

    def _set_value(
        self,
        comp: FMUComponent,
        name: str,
        value,
        unit: str | None,
        origin: str,
        declared_type: str | None = None,
    ):
        var = comp.vars.get(name)
        if var is None:
            raise MasterError(
                f"{origin}: component {comp.name!r} has no variable {name!r} "
                f"(variables: {', '.join(sorted(comp.vars))})"
            )
        if var.causality not in _SETTABLE:
            article = "an" if var.causality[:1] in "aeiou" else "a"
            raise MasterError(
                f"{origin}: {comp.name}.{name} is {article} {var.causality} of "
                f"{comp.path.name}; only parameters and inputs can be set"
            )
        fmu_type = "Integer" if var.type == "Enumeration" else var.type
        if declared_type is not None:
            dt = "Integer" if declared_type == "Enumeration" else declared_type
            if dt != fmu_type and not (dt == "Integer" and fmu_type == "Real"):
                raise MasterError(
                    f"{origin}: {comp.name}.{name} is of type {var.type} in {comp.path.name} "
                    f"but the parameter set gives a {declared_type}"
                )
        what = f"{origin}: {comp.name}.{name} = {value!r}"
        if isinstance(value, str):
            value = value.strip()
        if fmu_type == "Real":
            fu = _unit_of(var) or "1"
            try:
                if isinstance(value, bool):
                    raise ValueError("a Boolean is not a Real")
                if isinstance(value, str):
                    value = _parse_setting(value, fu)
                elif unit and fu != unit:
                    value = convert(float(value), unit, fu)
                value = float(value)
            except (UnitError, ValueError, TypeError, OverflowError) as exc:
                raise MasterError(f"{what}: {_one_line(exc)}") from None
            if not math.isfinite(value):
                raise MasterError(f"{what}: not a finite number")
            lo, hi = _bound(var.min), _bound(var.max)
            if (lo is not None and value < lo) or (hi is not None and value > hi):
                u = "" if fu == "1" else f" {fu}"
                raise MasterError(
                    f"{what}: {value!r}{u} is outside the range "
                    f"[{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]{u} "
                    f"that {comp.path.name} declares"
                )
        elif fmu_type == "Integer":
            if var.type == "Enumeration" and isinstance(value, str) and value:
                names = {it.name: int(it.value) for it in getattr(var.declaredType, "items", [])}
                if value in names:  # an Enumeration is set by its item's name
                    value = names[value]
                elif not value.lstrip("+-").isdigit():
                    raise MasterError(f"{what}: not one of {', '.join(names)} (or their number)")
            try:
                if isinstance(value, bool):
                    raise ValueError("a Boolean is not an Integer")
                if isinstance(value, float):
                    if not value.is_integer():
                        raise ValueError("not an integer")
                    value = int(value)
                elif isinstance(value, str):
                    value = int(value)
                elif not isinstance(value, int):
                    raise ValueError(f"a {type(value).__name__} is not an Integer")
            except (ValueError, TypeError, OverflowError) as exc:
                raise MasterError(f"{what}: {_one_line(exc)}") from None
            if not -(2**31) <= value < 2**31:
                raise MasterError(f"{what}: outside the 32-bit range of an FMI Integer")
            lo, hi = _bound(var.min), _bound(var.max)
            if (lo is not None and value < lo) or (hi is not None and value > hi):
                lo_t = "-inf" if lo is None else f"{lo:.0f}"
                hi_t = "inf" if hi is None else f"{hi:.0f}"
                raise MasterError(
                    f"{what}: outside the range [{lo_t}, {hi_t}] that {comp.path.name} declares"
                )
        elif fmu_type == "Boolean":
            if isinstance(value, str):
                parsed = _BOOL_TEXT.get(value.lower())
                if parsed is None:
                    raise MasterError(f"{what}: not a Boolean (true/false, 1/0, yes/no, on/off)")
                value = parsed
            elif isinstance(value, bool | int) and value in (0, 1):
                value = bool(value)
            else:
                raise MasterError(f"{what}: not a Boolean")
        else:
            value = str(value)
            if "\0" in value:
                raise MasterError(f"{what}: a String may not hold NUL")
        self._fmi_set(comp, var, value, origin)

    def set(self, key: str, value, unit: str | None = None) -> None:
        comp, vname = self._component(key)
        self._set_value(comp, vname, value, unit, "set")

    def get(self, key: str) -> float:
        comp, vname = self._component(key)
        var = comp.vars.get(vname)
        if var is None:
            raise MasterError(f"component {comp.name!r} has no variable {vname!r}")
        try:
            if var.type == "Real":
                return comp.fmu.getReal([var.valueReference])[0]
            if var.type == "Boolean":
                return float(comp.fmu.getBoolean([var.valueReference])[0])
            return float(comp.fmu.getInteger([var.valueReference])[0])
        except Exception as exc:  # noqa: BLE001 - fmpy's FMICallException
            raise MasterError(
                f"component {comp.name!r} ({comp.path.name}): reading {vname} failed at "
                f"t = {_fmt_t(self.time)} s: {comp.pop_error() or _one_line(exc)}"
            ) from None

    def _plan(self, keys: list[str]):
        """Group keys by component: [(component, vr array, value array, key indices)]."""
        by_comp: dict[int, list[tuple[int, int]]] = {}
        for i, key in enumerate(keys):
            cname, vname = self._split(key)
            if cname not in self.index or vname not in self.components[self.index[cname]].vr:
                raise MasterError(f"the system has no variable {key!r}")
            c = self.index[cname]
            if self.components[c].vars[vname].type != "Real":
                raise MasterError(f"{key!r} is not a Real variable")
            by_comp.setdefault(c, []).append((i, self.components[c].vr[vname]))
        plan = []
        for c, items in by_comp.items():
            vrs = (ctypes.c_uint * len(items))(*[vr for _, vr in items])
            vals = (ctypes.c_double * len(items))()
            plan.append((self.components[c], vrs, vals, [i for i, _ in items]))
        return plan

    def vr_setter(self, keys: list[str]):
        """A fast setter for many Real variables: returns f(values)."""
        plan = self._plan(keys)

        def setter(values):
            for comp, vrs, vals, idx in plan:
                for k, i in enumerate(idx):
                    vals[k] = values[i]
                comp.dirty = True
                status = comp._raw_set(comp._c, vrs, len(idx), vals)
                if status > 1:
                    raise comp._fail("fmi2SetReal", status).located(self.time)

        return setter

    def vr_getter(self, keys: list[str]):
        """A fast getter for many Real variables: returns f() -> list of values."""
        plan = self._plan(keys)
        n = len(keys)

        def getter():
            out = [0.0] * n
            for comp, vrs, vals, idx in plan:
                status = comp._raw_get(comp._c, vrs, len(idx), vals)
                if status > 1:
                    raise comp._fail("fmi2GetReal", status).located(self.time)
                for k, i in enumerate(idx):
                    out[i] = vals[k]
            return out

        return getter

    def recorder(self, keys: list[str]):
        """A getter for recording ``keys`` at each communication point: the connected
        outputs are the values the propagation just read from the FMUs (the FMUs' current
        values, bit for bit: nothing was set after they were read), the others come with
        one fmi2GetReal per FMU. Falls back to ``vr_getter`` while a component is dirty
        (written since it was read) and under Jacobi coupling (inputs set after reads)."""
        direct = self.vr_getter(keys)
        if self.algorithm == "jacobi":
            return direct
        slots = {}
        for comp in self.components:
            for slot, n in enumerate(comp.out_names):
                slots[f"{comp.name}.{n}"] = (comp, slot)
        reused = [(i, *slots[k]) for i, k in enumerate(keys) if k in slots]
        rest = [i for i, k in enumerate(keys) if k not in slots]
        read_rest = self.vr_getter([keys[i] for i in rest]) if rest else None
        comps = self.components
        n = len(keys)

        def getter():
            for comp in comps:
                if comp.dirty:
                    return direct()
            out = [0.0] * n
            for i, comp, slot in reused:
                out[i] = comp.out_val[slot]
            if read_rest is not None:
                for i, x in zip(rest, read_rest(), strict=True):
                    out[i] = x
            return out

        return getter

    # ------------------------------------------------------------------ guarded calls
    def _guarded(self, fn, *args):
        """Run ``fn`` under the step timeout (if any); a hang becomes StepTimeoutError."""
        wd = self._watchdog
        if wd is None:
            return fn(*args)
        self._activity = _ACTIVITY.get(fn.__name__, "an FMU call")
        wd.arm()
        try:
            try:
                return fn(*args)
            finally:
                wd.disarm()
        except BaseException as exc:
            try:
                wd.disarm()
            except StepTimeout:  # delivered just now: it cannot come a second time
                wd.disarm()
            if wd.fired is None or isinstance(exc, KeyboardInterrupt | SystemExit):
                raise
            info = wd.fired
            comp = info.get("component")
            if comp is not None:
                comp.failed = max(comp.failed, 3)
                comp.pop_error()
            raise StepTimeoutError(
                f"{wd.describe()}; it was interrupted and the system stopped (the FMU is "
                "left failed; close the system)"
            ) from None

    # ------------------------------------------------------------------ running
    def initialize(self, start_time: float | None = None, stop_time: float | None = None):
        """Apply parameter sets and overrides, enter initialization mode, propagate.

        The system stays in initialization mode (where a trim may set states and
        inputs and read derivatives) until ``exit_initialization``.
        """
        self._guarded(self._initialize, start_time, stop_time)

    def _initialize(self, start_time, stop_time):
        t0 = self.structure.start_time if start_time is None else float(start_time)
        if not math.isfinite(t0):
            raise MasterError(f"start time {start_time!r} is not finite")
        self.time = t0
        for comp in self.components:
            self._call(comp, "setupExperiment", startTime=t0, stopTime=stop_time)
            swapped = getattr(self, "_swapped", set())
            for p in self._parameter_sets[comp.name]:
                if comp.name in swapped and p.name not in comp.vars:
                    # a swapped-in FMU need not have the replaced FMU's parameters (the
                    # slot's contract is its connectors, ftv.core.slots): its own value stands
                    _LOG.info(
                        "%s: parameter %r not set: the swapped-in %s has no such variable",
                        p.origin,
                        p.name,
                        comp.name,
                    )
                    continue
                self._set_value(
                    comp, p.name, p.value, p.unit, f"{p.origin}: parameter {p.name!r}", p.type
                )
        for key, value in self._overrides.items():
            comp, vname = self._component(key)
            self._set_value(comp, vname, value, None, f"--set {key}")
        for comp in self.components:
            self._call(comp, "enterInitializationMode")
        self.mode = "initialization"
        self._use("init")
        self._propagate()

    def reset(self) -> None:
        """fmi2Reset every FMU and initialize again (parameter sets and overrides applied):
        the system is back in initialization mode at the start time."""
        for comp in self.components:
            self._call(comp, "reset")
            comp._last_in = None  # fmi2Reset restores the start values of the inputs
            comp.dirty = True
            comp.failed = 0
        self.initialize()

    def exit_initialization(self) -> None:
        self._guarded(self._exit_initialization)

    def _exit_initialization(self) -> None:
        for comp in self.components:
            self._call(comp, "exitInitializationMode")
        self.mode = "stepping"
        self._use("step")
        self._propagate()

    def _call(self, comp: FMUComponent, method: str, *args, **kwargs):
        if comp.fmu is None:
            raise MasterError(f"component {comp.name!r} is not instantiated (system closed?)")
        try:
            return getattr(comp.fmu, method)(*args, **kwargs)
        except Exception as exc:  # fmpy raises FMICallException on fmi2Error/fmi2Fatal
            status = getattr(exc, "status", 3)
            comp.failed = max(comp.failed, status if isinstance(status, int) else 3)
            raise MasterError(
                f"component {comp.name!r} ({comp.path.name}) failed in {method} at "
                f"t = {_fmt_t(self.time)} s: {comp.pop_error() or _one_line(exc)}"
            ) from None

    def propagate(self) -> None:
        """Make every connected input consistent with the outputs at the current instant."""
        if self._watchdog is None:
            self._propagate()
        else:
            self._guarded(self._propagate)

    @contextlib.contextmanager
    def _propagation_errors(self):
        """An FMU's failure during a propagation, located at the current time; anything
        else unexpected as one MasterError line."""
        try:
            yield
        except (FMUStatusError, FMUValueError) as exc:
            raise exc.located(self.time) from None
        except MasterError:
            raise
        except Exception as exc:
            raise MasterError(
                f"propagation at t = {_fmt_t(self.time)} s failed: {_one_line(exc)}"
            ) from None

    def _propagate(self) -> None:
        comps = self.components
        with self._propagation_errors():
            for comp in comps:
                if comp.dirty:
                    comp.get_state_outputs()
            for grp in self.groups:
                if grp in self.loops:
                    self._solve_loop(grp)
                else:
                    comp = comps[grp[0]]
                    if comp.set_inputs(comps) or comp.dirty:
                        comp.get_outputs()
            for comp in comps:
                comp.dirty = False

    def _solve_loop(self, grp: list[int]) -> None:
        comps = self.components
        prev = None
        for c in grp:  # start the iteration from the values the FMUs hold now
            if comps[c].dirty:
                comps[c].get_outputs()
        for _ in range(self.loop_max_iter):
            changed = False
            for c in grp:
                if comps[c].set_inputs(comps):
                    changed = True
                    comps[c].get_outputs()
            if not changed:  # every input already holds its value: an exact fixed point
                return
            cur = [v for c in grp for v in comps[c].out_val]  # copies of the values
            if prev is not None:
                err = max(
                    (abs(a - b) / max(1.0, abs(b)) for a, b in zip(cur, prev, strict=True)),
                    default=0.0,
                )
                if err <= self.loop_tol:
                    return
            prev = cur
        names = [comps[c].name for c in grp]
        members = set(grp)
        lines = sorted(
            {
                f"{conn.start_element}.{conn.start_connector} -> "
                f"{conn.end_element}.{conn.end_connector} (line {conn.line})"
                for conn in self.structure.connections
                if self.index[conn.start_element] in members
                and self.index[conn.end_element] in members
            }
        )
        raise AlgebraicLoopError(
            f"{self.structure.path}: algebraic loop through {names} (connections "
            f"{'; '.join(lines)}) did not converge to {self.loop_tol:g} in "
            f"{self.loop_max_iter} iterations at t = {_fmt_t(self.time)} s; break the loop "
            "with a component state, or change loop_tol/loop_max_iter"
        )

    def propagate_jacobi(self) -> None:
        """Jacobi coupling (as libcosim's fixed-step algorithm): every connected output as
        the FMUs hold it now, then every input; no chain is resolved at the instant."""
        comps = self.components
        with self._propagation_errors():
            for comp in comps:
                comp.get_state_outputs()
                comp.get_outputs()
            for comp in comps:
                comp.set_inputs(comps)

    def step(self, h: float) -> None:
        """Advance every FMU by h (inputs held), then propagate at the new instant."""
        if self._watchdog is None:
            self._step(h)
        else:
            self._guarded(self._step, h)

    def _step(self, h: float) -> None:
        t = self.time
        try:
            for comp in self.components:
                comp.do_step(t, h)
        except FMUStatusError as exc:
            raise exc.located(t, h) from None
        self.time = t + h
        if self.algorithm == "jacobi":
            self.propagate_jacobi()
        else:
            self._propagate()

    def output_names(self) -> list[tuple[str, str]]:
        """Every output connector of every component: (component.name, unit)."""
        out = []
        for comp in self.components:
            for v in comp.md.modelVariables:
                if v.causality == "output" and v.type == "Real":
                    out.append((f"{comp.name}.{v.name}", _unit_of(v) or "1"))
        return out

    # ------------------------------------------------------------------ provenance
    def parameter_values(self) -> dict[str, object]:
        """Every parameter of every FMU as the FMU holds it now: {"comp.var": value}."""
        out: dict[str, object] = {}
        for comp in self.components:
            if comp.fmu is None:
                continue
            by_type: dict[str, list] = {}
            for v in comp.md.modelVariables:
                if v.causality == "parameter":
                    by_type.setdefault(v.type, []).append(v)
            for vtype, vs in by_type.items():
                getter = {
                    "Real": comp.fmu.getReal,
                    "Integer": comp.fmu.getInteger,
                    "Enumeration": comp.fmu.getInteger,
                    "Boolean": comp.fmu.getBoolean,
                    "String": comp.fmu.getString,
                }.get(vtype)
                if getter is None:
                    continue
                try:
                    values = getter([v.valueReference for v in vs])
                except Exception:  # noqa: BLE001 - record what can be read
                    comp.pop_error()
                    values = [None] * len(vs)
                for v, value in zip(vs, values, strict=True):
                    if vtype == "Boolean" and value is not None:
                        value = bool(value)
                    out[f"{comp.name}.{v.name}"] = value
        return out

    def provenance(self, **run) -> dict:
        """What a result file records about its run (JSON-ready, no time stamps)."""
        import fmpy
        import numpy
        import scipy

        ssp = Path(self.ssp)
        return {
            "producer": f"ftv {FTV_VERSION} (ftv.master)",
            "ftv_version": FTV_VERSION,
            "python": sys.version.split()[0],
            "fmpy": fmpy.__version__,
            "numpy": numpy.__version__,
            "scipy": scipy.__version__,
            "ssp": str(self.ssp),
            "ssp_sha256": _sha256(ssp) if ssp.is_file() else None,
            "ssd": _rel(self.structure.path, self.root),
            "variant": self.variant or "default",
            "algorithm": self.algorithm,
            "loop_tol": self.loop_tol,
            "loop_max_iter": self.loop_max_iter,
            **run,
            "fmus": [{k: v for k, v in info.items()} for info in self.loaded],
            "parameter_sets": {
                name: [_rel(p, self.root) for p in decl.parameter_sets]
                for name, decl in self.structure.components.items()
            },
            "overrides": {k: v for k, v in self._overrides.items()},
            "parameters": self.parameter_values(),
        }

    # ------------------------------------------------------------------ simulate
    def simulate(
        self,
        stop_time: float,
        step: float,
        out: str | Path | None = None,
        record: list[str] | None = None,
        progress: bool = True,
        initialized: bool = False,
        *,
        step_timeout: float | None = None,
    ) -> dict:
        """Run from the start time to ``stop_time`` with communication step ``step``.

        Records ``record`` (default: every output) at each communication point to ``out``
        (CSV, with the provenance sidecar ``out.meta.json``) and returns {"final": {...},
        "steps": N, "wall_s": t, "csv": path, "meta": path, "rows": [...], "names": [...]}.
        ``step_timeout`` (s) overrides the system's for this run.
        """
        if step_timeout is not None:
            saved = self.step_timeout
            self.set_step_timeout(step_timeout)
            try:
                return self.simulate(stop_time, step, out, record, progress, initialized)
            finally:
                self.set_step_timeout(saved)
        ok = isinstance(step, int | float) and not isinstance(step, bool)
        if not (ok and step > 0 and math.isfinite(step)):
            raise MasterError(f"--step {step!r}: the communication step must be positive")
        ok = isinstance(stop_time, int | float) and not isinstance(stop_time, bool)
        if not (ok and math.isfinite(stop_time)):
            raise MasterError(f"--stop-time {stop_time!r}: give a finite time in s")
        if out is not None and Path(out).is_dir():
            raise MasterError(f"--out {out}: is a directory; give a file name (results.csv)")
        if not initialized:
            self.initialize(stop_time=stop_time)
        if self.mode == "initialization":
            self.exit_initialization()
        if not (stop_time > self.time):
            raise MasterError(f"--stop-time {stop_time!r} must be after the start {self.time}")
        n_steps = int(round((stop_time - self.time) / step))
        span = stop_time - self.time
        if n_steps < 1 or abs(n_steps * step - span) > 1e-9 * max(1.0, abs(stop_time)):
            k = max(1, math.ceil(span / step - 1e-9))
            raise MasterError(
                f"--step {step:g} s does not divide the run from {self.time:g} s to "
                f"{stop_time:g} s ({span / step:.6g} steps); give a step that does, "
                f"e.g. {span / k:.6g} s ({k} steps)"
            )
        if n_steps > MAX_STEPS:
            raise MasterError(
                f"--stop-time {stop_time!r} with --step {step!r}: {n_steps} steps, more than "
                f"the limit of {MAX_STEPS}; give a larger step or a shorter run"
            )
        names = [n for n, _ in self.output_names()] if record is None else list(record)
        units = dict(self.output_names())
        getter = self.recorder(names)
        writer = None
        if out is not None:
            meta = self.provenance(
                start_time_s=self.time,
                stop_time_s=stop_time,
                step_s=step,
                steps=n_steps,
                step_timeout_s=self.step_timeout,
            )
            try:
                writer = ResultWriter(
                    out, [("time", "s")] + [(n, units.get(n, "1")) for n in names], meta=meta
                )
            except OSError as exc:
                raise MasterError(
                    f"--out {out}: cannot write the results: {exc.strerror or exc}"
                ) from None
        wd = self._watchdog
        abandon = None
        if writer is not None and wd is not None:

            def abandon(msg, writer=writer):
                writer.close(complete=False, error=msg)

            wd.abandon.append(abandon)
        t_start = time.perf_counter()
        from ..progress import Progress  # tqdm on a terminal, plain lines otherwise

        bar = Progress(n_steps, "simulate", "steps", enabled=progress, delay=1.0)
        rows = []
        try:
            row = getter()
            s = sum(row)
            if s - s != 0.0:
                self._check_row(names, row)
            rows.append([self.time, *row])
            if writer:
                writer.write(rows[-1])
            t0 = self.time
            for k in range(1, n_steps + 1):
                self.step(step)
                self.time = t0 + k * step  # no drift from repeated addition
                row = getter()
                s = sum(row)
                if s - s != 0.0:  # a NaN or inf (or an overflow of the sum)
                    self._check_row(names, row)
                rows.append([self.time, *row])
                if writer:
                    writer.write(rows[-1])
                bar.n = k
        except BaseException as exc:
            bar.close()
            if writer:
                kept = writer.close(complete=False, error=str(exc))
                if isinstance(exc, MasterError):
                    last = rows[-1][0] if rows else None
                    upto = f"t = {_fmt_t(last)} s" if last is not None else "no row"
                    exc.args = (f"{exc} (results up to {upto} kept in {kept})",)
                    exc.results = kept
            raise
        finally:
            if abandon is not None and abandon in wd.abandon:
                wd.abandon.remove(abandon)
        bar.close()
        wall = time.perf_counter() - t_start
        csv_path = writer.close(complete=True) if writer else None
        return {
            "final": dict(zip(names, rows[-1][1:], strict=True)),
            "steps": n_steps,
            "wall_s": wall,
            "csv": str(csv_path) if csv_path else None,
            "meta": str(ResultWriter.meta_path(csv_path)) if csv_path else None,
            "rows": rows,
            "names": names,
        }

    def _check_row(self, names: list[str], row: list[float]) -> None:
        for key, v in zip(names, row, strict=True):
            if not math.isfinite(v):
                comp, vname = self._component(key)
                raise FMUValueError(comp, vname, v, t=self.time)

    def close(self) -> None:
        if self._watchdog is not None:
            self._watchdog.close()
            self._watchdog = None
        for comp in self.components:
            comp.terminate()
        self.components = []
        self.mode = "closed"
        self._finalizer()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _bound(raw) -> float | None:
    if raw is None:
        return None
    try:
        v = float(raw)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


__all__ = [
    "AlgebraicLoopError",
    "CoSimSystem",
    "FMUComponent",
    "FMUStatusError",
    "FMUValueError",
    "MasterError",
    "StepTimeoutError",
    "resolve_ssd",
]
