"""The master's errors: one line each, naming the component, the FMI function, the time
and what the FMU said, so that a failed run reads as a diagnosis and not a traceback.

:class:`MasterError` is the root (a co-simulation that cannot be set up or go on);
:class:`FMUStatusError` and :class:`FMUValueError` are raised on the hot path without a
time (the component does not know it) and ``located`` at the communication point by the
master. :class:`StepTimeout` is the one exception the watchdog injects into the stuck
thread; it is a BaseException so that no ``except Exception`` on the way swallows it.
"""

from __future__ import annotations

import re

#: FMI 2.0 fmi2Status values by number (FMI 2.0 sec. 2.1.3), as messages name them
FMI2_STATUS = {
    0: "fmi2OK",
    1: "fmi2Warning",
    2: "fmi2Discard",
    3: "fmi2Error",
    4: "fmi2Fatal",
    5: "fmi2Pending",
}


def fmt_t(t: float | None) -> str:
    """A time in s as messages print it (``?`` when unknown)."""
    return "?" if t is None else f"{t:.10g}"


class MasterError(RuntimeError):
    """A co-simulation that cannot be set up or cannot go on (message names the part)."""


class InputFileError(MasterError, ValueError):
    """A file the run was given (the SSP, a swapped-in FMU) is not there: a wrong input,
    nothing ran (the command line exits 2)."""


class AlgebraicLoopError(MasterError):
    pass


class StepTimeoutError(MasterError):
    """An FMU call did not return within ``step_timeout`` (it was interrupted)."""


class StepTimeout(BaseException):  # noqa: N818 - raised inside the FMU, named for its log
    """Raised asynchronously in the thread that overran ``step_timeout``. A BaseException,
    so that no ``except Exception`` on the way swallows it; FtvSlave turns it into
    fmi2Error, the master into :class:`StepTimeoutError`."""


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
            f"{FMI2_STATUS.get(status, status)} from {function}"
        )
        if t is not None:
            msg += f" at t = {fmt_t(t)} s" + (f" (h = {h:g} s)" if h is not None else "")
        if detail:
            msg += f": {_own_words(detail, comp.name, function, t)}"
        elif t is not None and status == 2:
            msg += ": the FMU did not complete the step and logged no reason"
        super().__init__(msg)

    def located(self, t: float, h: float | None = None) -> FMUStatusError:
        """The same error, with the time and the FMU's last logged error message."""
        comp = self._comp
        return FMUStatusError(
            comp, self.function, self.status, t=t, h=h, detail=self.detail or comp.pop_error()
        )


#: how an ftv FMU begins its error messages (ftv.core.fmi.slave FtvSlave._ftv_prefix):
#: "<model> instance '<name>', <function> at t=<time> s: "
_FTV_PREFIX = re.compile(r"\S+ instance '(?P<name>[^']*)', (?P<fn>fmi2\w+) at t=(?P<t>\S+) s: ")


def _own_words(detail: str, name: str, function: str, t: float | None) -> str:
    """The FMU's message without its own prefix where that prefix repeats what the master's
    message already says (this instance, this function, this time); any other message
    (another instance's, another time's, another tool's FMU) is kept whole."""
    m = _FTV_PREFIX.match(detail)
    if m is None or t is None or m["name"] != name or m["fn"] != function:
        return detail
    try:
        same_time = float(m["t"]) == t
    except ValueError:
        return detail
    return detail[m.end() :] if same_time else detail


class FMUValueError(MasterError):
    """An FMU returned a NaN or an infinite value for a connected or recorded output."""

    def __init__(self, comp, variable: str, value: float, *, t: float | None = None):
        self.component, self.variable, self.value, self.time = comp.name, variable, value, t
        self._comp = comp
        at = f" at t = {fmt_t(t)} s" if t is not None else ""
        super().__init__(
            f"component {comp.name!r} ({comp.path.name}) returned {variable} = {value!r} from "
            f"fmi2GetReal{at}; every exchanged value must be a finite number"
        )

    def located(self, t: float, h: float | None = None) -> FMUValueError:
        return FMUValueError(self._comp, self.variable, self.value, t=t)
