"""The step timeout: a thread that bounds the wall-clock time of the master's calls into
the FMUs (``CoSimSystem(step_timeout=...)``; README "Robustness").

The master tells it what it is doing: :meth:`Watchdog.run` names the activity (the
communication step, the propagation, the initialization), and the component adapter
writes each FMI call it starts (component and FMI function) into the shared
:class:`Calling` record. A call that overruns gets :class:`~.errors.StepTimeout` raised
asynchronously in the calling thread (``PyThreadState_SetAsyncExc``); a Python-backed FMU
(FtvSlave) turns it into fmi2Error and :meth:`Watchdog.run` into
:class:`~.errors.StepTimeoutError`. The exception is delivered only when Python bytecode
runs, so an FMU blocked in native code (a C FMU, ``time.sleep``, a blocking read) or one
that swallows the exception cannot be interrupted; ``grace`` (at least 1 s) later the
watchdog lets the owner write what it has (``abandon`` callbacks: partial results, error
file) and ends the process with :data:`HANG_EXIT_STATUS` (``exit_on_hang``; False waits
forever). A native loop that never releases the GIL cannot even be detected: run FMUs you
do not trust in a separate process with an OS time limit.
"""

from __future__ import annotations

import ctypes
import logging
import os
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from ..runctl import EXIT_HANG
from .errors import StepTimeout, StepTimeoutError, fmt_t

_LOG = logging.getLogger("ftv.master")

#: exit status of the process when an FMU hangs beyond interruption (as GNU timeout)
HANG_EXIT_STATUS = EXIT_HANG

_SetAsyncExc = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_ulong, ctypes.c_void_p)(
    ("PyThreadState_SetAsyncExc", ctypes.pythonapi)
)
#: a stuck thread whose innermost frame is in the master's own files is in a native call
_MASTER_DIR = Path(__file__).resolve().parent


class Calling:
    """What the master is calling now: the component (an FMUComponent, or None between
    FMU calls) and the FMI function, or the activity when no FMU call has started yet.
    Written by the master before each call (two attribute stores), read by the watchdog
    when a call overruns."""

    __slots__ = ("component", "function")

    def __init__(self) -> None:
        self.component = None
        self.function = "an FMU call"


class Watchdog:
    """Bounds the wall-clock time of guarded calls (see the module docstring).

    ``calling``: the record the master writes; ``clock()``: the master's time (s) for the
    report; ``before_exit()``: clean-up that ``os._exit`` would skip (the work directory).
    ``arm``/``disarm`` around a call cost a lock and a clock read, nothing else; the
    thread polls every ``min(0.1, timeout / 20)`` s."""

    def __init__(
        self,
        timeout: float,
        exit_on_hang: bool,
        calling: Calling,
        clock: Callable[[], float | None],
        before_exit: Callable[[], object],
    ):
        self.timeout = float(timeout)
        self.grace = max(1.0, self.timeout)
        self.exit_on_hang = exit_on_hang
        self.calling = calling
        self._clock, self._before_exit = clock, before_exit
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

    def arm(self, activity: str = "an FMU call") -> None:
        with self._lock:
            self._tid = threading.get_ident()
            self._deadline = time.monotonic() + self.timeout
            self.fired = None
            self.calling.component, self.calling.function = None, activity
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

    def run(self, activity: str, fn, *args):
        """``fn(*args)`` under the timeout, ``activity`` naming it; a hang becomes
        StepTimeoutError (the interrupted component is marked failed)."""
        self.arm(activity)
        try:
            try:
                return fn(*args)
            finally:
                self.disarm()
        except BaseException as exc:
            try:
                self.disarm()
            except StepTimeout:  # delivered just now: it cannot come a second time
                self.disarm()
            if self.fired is None or isinstance(exc, KeyboardInterrupt | SystemExit):
                raise
            comp = self.fired.get("component")
            if comp is not None:
                comp.failed = max(comp.failed, 3)
                comp.pop_error()
            raise StepTimeoutError(
                f"{self.describe()}; it was interrupted and the system stopped (the FMU is "
                "left failed; close the system)"
            ) from None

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
        """What the master said it is calling, at what time, and where the thread is."""
        return {
            "component": self.calling.component,
            "function": self.calling.function,
            "t": self._clock(),
            "where": self._where(),
        }

    def _where(self) -> str:
        """The stuck thread's innermost frame: the FMU's Python code (file:line), or the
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
        try:
            self._before_exit()  # os._exit skips the interpreter's clean-up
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
