"""The step timeout: the master's guarded FMU calls run on a worker thread that the
calling thread waits on, at most ``step_timeout`` (``CoSimSystem(step_timeout=...)``;
README "Robustness").

The master tells it what it is doing: :meth:`Watchdog.run` names the activity (the
communication step, the propagation, the initialization), and the component adapter
writes each FMI call it starts (component and FMI function) into the shared
:class:`Calling` record. A call that overruns gets :class:`~.errors.StepTimeout` raised
asynchronously in the worker thread (``PyThreadState_SetAsyncExc``); a Python-backed FMU
(FtvSlave) turns it into fmi2Error and :meth:`Watchdog.run` into
:class:`~.errors.StepTimeoutError` (the component is marked failed).

The exception is delivered only when Python bytecode runs, so an FMU blocked in native
code (a C FMU, ``time.sleep``, a blocking read) or one that swallows the exception cannot
be interrupted. Since the call runs on the worker, the calling thread is not stuck with
it: ``grace`` (at least 1 s) after the interruption it gives the call up - the component
is marked hung, the :class:`Calling` record refuses every later FMI call of the system
(on any thread, so the worker cannot go on with the step should the call ever return),
and :class:`~.errors.StepTimeoutError` says what did not return. The caller's own error
path then runs as for any failure (the recorder keeps the rows, the command line exits
with status 124); closing the system frees no FMU while the given-up call may still be
inside one. A native loop that never releases the GIL cannot even be detected: run FMUs
you do not trust in a separate process with an OS time limit.
"""

from __future__ import annotations

import ctypes
import logging
import queue
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from .errors import StepTimeout, StepTimeoutError, fmt_t

_LOG = logging.getLogger("ftv.master")

_SetAsyncExc = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_ulong, ctypes.c_void_p)(
    ("PyThreadState_SetAsyncExc", ctypes.pythonapi)
)
#: how long (s) a call interrupted by a signal (Ctrl-C, SIGTERM) may take to return
SIGNAL_GRACE = 1.0
#: a stuck thread whose innermost frame is in the master's own files is in a native call
_MASTER_DIR = Path(__file__).resolve().parent


class Calling:
    """What the master is calling now: the component (an FMUComponent, or None between
    FMU calls) and the FMI function, or the activity when no FMU call has started yet.
    Written by the master before each call (two attribute stores), read by the watchdog
    when a call overruns. After a call was given up, :meth:`refuse` makes every later
    write, and so every later FMI call of the system, raise."""

    __slots__ = ("component", "function", "why")

    def __init__(self) -> None:
        self.component = None
        self.function = "an FMU call"
        self.why = ""

    def refuse(self, why: str) -> None:
        """From now on, starting any FMI call raises StepTimeoutError(``why``). The
        adapter writes this record before every FMI call, so the store itself is the
        check: no per-call test on the normal path."""
        self.why = why
        self.__class__ = _RefusingCalling


class _RefusingCalling(Calling):
    """A :class:`Calling` of a system whose call was given up (see Calling.refuse)."""

    __slots__ = ()

    def __setattr__(self, name, value):
        raise StepTimeoutError(
            f"{self.why}; no FMU call of this system can run any more (close it)"
        )


class Watchdog:
    """Runs guarded calls on its worker thread, each bounded by ``timeout`` seconds (see
    the module docstring). ``calling``: the record the master writes; ``clock()``: the
    master's time (s) for the report. A call costs two queue hand-overs and a lock."""

    def __init__(self, timeout: float, calling: Calling, clock: Callable[[], float | None]):
        self.timeout = float(timeout)
        self.grace = max(1.0, self.timeout)
        self.calling = calling
        self._clock = clock
        self._lock = threading.Lock()
        self._busy = False  # the worker is inside a job (written under the lock)
        self._tid = 0
        self.fired: dict | None = None  # what was interrupted, once it was
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._done: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._serve, name="ftv-master-fmi", daemon=True)
        self._thread.start()

    @property
    def busy(self) -> bool:
        """A guarded call is still running (after it was given up: it never returned)."""
        with self._lock:
            return self._busy

    def close(self) -> None:
        """Let the worker end after its job (at once when idle)."""
        self._jobs.put(None)

    def run(self, activity: str, fn, *args):
        """``fn(*args)`` on the worker under the timeout, ``activity`` naming it; a hang
        becomes StepTimeoutError (the interrupted component is marked failed, or hung)."""
        if self.calling.why:  # a call was given up (Calling.refuse)
            raise StepTimeoutError(f"{self.calling.why}; the system cannot run any more (close it)")
        self.fired = None
        self.calling.component, self.calling.function = None, activity
        self._jobs.put((fn, args))
        ok, value = self._wait()
        if self.fired is not None:
            if self._mark_failed():
                raise StepTimeoutError(
                    f"{self.describe()}; it was interrupted and the system stopped (the FMU "
                    "is left failed; close the system)"
                ) from None
            raise StepTimeoutError(  # it started after the deadline, or returned just at it
                f"{self.describe()}; it returned later, and the system stopped"
            ) from None
        if ok:
            return value
        raise value

    def _wait(self) -> tuple[bool, object]:
        """The job's (ok, result or exception); interrupts it when it overruns, gives it up
        ``grace`` later. A signal in the calling thread interrupts the job as well."""
        deadline = time.monotonic() + self.timeout
        try:
            out = self._done.get(timeout=self.timeout)
            if time.monotonic() <= deadline:
                return out
            self._overran()  # it came, but after the deadline (a timeout below the GIL's
            return out  # switch interval): the same verdict as a call interrupted at it
        except queue.Empty:
            self._overran()
        except BaseException:  # Ctrl-C or a handled signal: stop the FMU call, then go
            self._overran()
            try:
                self._wait_grace(SIGNAL_GRACE)
                self._mark_failed()
            except StepTimeoutError:  # given up: the signal is still what ends the run
                pass
            raise
        return self._wait_grace(self.grace)

    def _mark_failed(self) -> bool:
        """An interrupted component returned (fmi2Error, or too late): it is failed.
        False if nothing was interrupted (the call had not started at the deadline)."""
        info = self.fired or {}
        comp = info.get("component")
        if info.get("interrupted") and comp is not None:
            comp.failed = max(comp.failed, 3)
            comp.pop_error()
        return bool(info.get("interrupted"))

    def _overran(self) -> None:
        """The deadline passed: note what was running and interrupt it - now, or as soon as
        the worker has started the call (a timeout shorter than the hand-over)."""
        with self._lock:
            if self.fired is None:
                self.fired = self._what()
                self.fired["interrupted"] = False
            if self._busy and not self.fired["interrupted"]:
                if self.fired["component"] is None:  # the call started after the deadline
                    self.fired.update(self._what())
                self.fired["interrupted"] = True
                _SetAsyncExc(self._tid, id(StepTimeout))

    def _wait_grace(self, grace: float) -> tuple[bool, object]:
        end = time.monotonic() + grace
        while (left := end - time.monotonic()) > 0.0:
            try:
                return self._done.get(timeout=min(left, 0.05))
            except queue.Empty:
                self._overran()  # a call that started late is interrupted too
            except BaseException:
                self._give_up(grace)
                raise
        raise StepTimeoutError(self._give_up(grace))

    def _serve(self) -> None:
        """The worker: one job at a time, (ok, result) handed back; an interruption that
        arrives after the job returned still counts as one (the call overran)."""
        self._tid = threading.get_ident()
        while True:
            job = self._jobs.get()
            if job is None:
                return
            try:
                with self._lock:
                    self._busy = True
                out = (True, job[0](*job[1]))
            except BaseException as exc:  # noqa: BLE001 - handed to the caller
                out = (False, exc)
            while True:
                try:
                    self._finish()
                    break
                except StepTimeout as exc:  # delivered after the call returned
                    out = (False, exc)
            self._done.put(out)

    def _finish(self) -> None:
        with self._lock:
            self._busy = False
            if self.fired is not None:
                _SetAsyncExc(self._tid, None)  # clear it, if not delivered yet

    def _give_up(self, grace: float) -> str:
        """The call did not return after the interruption: leave it, refuse the rest."""
        if self.fired is None:
            self.fired = self._what()
        msg = (
            f"{self.describe()}; interrupting it did not free it (blocked in native code, "
            f"or it ignores the interruption) for another {grace:g} s; the call is "
            "left running and the FMU is not freed"
        )
        comp = self.fired.get("component")
        if comp is not None:
            comp.hung = True
        self.calling.refuse(msg)
        _LOG.error("%s", msg)
        return msg

    def _what(self) -> dict:
        """What the master said it is calling, at what time, and where the worker is."""
        return {
            "component": self.calling.component,
            "function": self.calling.function,
            "t": self._clock(),
            "where": self._where(),
        }

    def _where(self) -> str:
        """The worker's innermost frame: the FMU's Python code (file:line), or the
        master's own call into the FMU's native code."""
        frame = sys._current_frames().get(self._tid)
        if frame is None:
            return ""
        code = frame.f_code
        if Path(code.co_filename).resolve().parent == _MASTER_DIR:
            return "in the FMU's native code"
        return f"in {Path(code.co_filename).name}:{frame.f_lineno} ({code.co_name})"

    def describe(self) -> str:
        info = self.fired or {}
        comp = info.get("component")
        who = f"component {comp.name!r} ({comp.path.name})" if comp is not None else "an FMU"
        where = f", {info['where']}" if info.get("where") else ""
        return (
            f"{who} did not return from {info.get('function')} at t = {fmt_t(info.get('t'))} s "
            f"within the step timeout of {self.timeout:g} s{where}"
        )
