"""The master's errors: one line each, naming the component, the FMI function, the time
and what the FMU said, so that a failed run reads as a diagnosis and not a traceback.

:class:`MasterError` is the root (a co-simulation that cannot be set up or go on);
:class:`FMUStatusError` and :class:`FMUValueError` are raised on the hot path without a
time (the component does not know it) and ``located`` at the communication point by the
master. :class:`StepTimeout` is the one exception the watchdog injects into the stuck
thread; it is a BaseException so that no ``except Exception`` on the way swallows it.
"""

from __future__ import annotations

import math
import re

from ..runctl import signal_name

#: FMI 2.0 fmi2Status values by number (FMI 2.0 sec. 2.1.3), as messages name them
FMI2_STATUS = {
    0: "fmi2OK",
    1: "fmi2Warning",
    2: "fmi2Discard",
    3: "fmi2Error",
    4: "fmi2Fatal",
    5: "fmi2Pending",
}


def status_name(function: str, status: int) -> str:
    """The status as the standard of ``function`` names it: ``fmi2Error`` after an FMI 2.0
    call, ``fmi3Error`` after an FMI 3.0 one (fmi3Status has the same numbers, FMI 3.0
    sec. 2.2.3, and no Pending)."""
    name = FMI2_STATUS.get(status)
    if name is None or (function.startswith("fmi3") and status == 5):
        return str(status)
    return function[:4] + name[4:] if function.startswith("fmi3") else name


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
            f"{status_name(function, status)} from {function}"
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
_FTV_PREFIX = re.compile(r"\S+ instance '(?P<name>[^']*)', (?P<fn>fmi[23]\w+) at t=(?P<t>\S+) s: ")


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
            f"{comp.GET_REAL}{at}; every exchanged value must be a finite number"
        )

    def located(self, t: float, h: float | None = None) -> FMUValueError:
        return FMUValueError(self._comp, self.variable, self.value, t=t)


# ------------------------------------------------------------------ run-time messages
#: the mantissas of the "round" communication steps a message suggests (m x 10^k s)
_ROUND_MANTISSAS = (1, 2, 2.5, 4, 5)


def _divides(span: float, step: float, stop: float) -> int | None:
    """The number of steps if ``step`` divides ``span`` as the master requires (to 1e-9
    relative to the stop time), else None."""
    n = round(span / step)
    if n >= 1 and abs(n * step - span) <= 1e-9 * max(1.0, abs(stop)):
        return int(n)
    return None


def round_steps(start: float, stop: float, step: float, count: int = 2) -> list[tuple[float, int]]:
    """Up to ``count`` round steps (1, 2, 2.5, 4 or 5 x 10^k s, within a factor of 10 of
    ``step``) that divide the run from ``start`` to ``stop``, nearest to ``step`` first (by
    ratio); each with its number of steps. Empty if none does (e.g. a run of 10.007 s)."""
    span = stop - start
    if not (span > 0 and step > 0 and math.isfinite(span) and math.isfinite(step)):
        return []
    k0 = math.floor(math.log10(step))
    found = []
    for k in range(k0 - 2, k0 + 2):
        for m in _ROUND_MANTISSAS:
            c = float(f"{m}e{k}")  # the decimal value itself, as it is printed
            n = _divides(span, c, stop) if step / 10 <= c <= step * 10 else None
            if n is not None and c != step:
                found.append((abs(math.log(c / step)), c, n))
    return [(c, n) for _, c, n in sorted(found)[:count]]


def _count(n: int) -> str:
    return f"{n} step" if n == 1 else f"{n} steps"


def step_hint(start: float, stop: float, step: float, stop_name: str = "--stop-time") -> str:
    """What to give instead of a ``step`` that does not divide the run from ``start`` to
    ``stop`` (the end of the sentence "give a step that does, ..."): round steps that do,
    nearest first, and the stop times nearest to ``stop`` that keep ``step``. Every number
    printed divides as the master checks it (:func:`_divides`)."""
    steps = [f"{c:g} s ({_count(n)})" for c, n in round_steps(start, stop, step)]
    keep = []
    n = (stop - start) / step
    for k in sorted({math.floor(n), math.ceil(n)}):
        t = float(f"{start + k * step:.12g}")
        if k >= 1 and _divides(t - start, step, t) == k:
            keep.append(f"{t:.12g} s ({_count(k)})")
    text = "e.g. " + " or ".join(steps) if steps else ""
    if keep:
        text += ("; or keep" if text else "or keep") + f" {step:g} s with {stop_name} "
        text += " or ".join(keep)
    return text or "a step that is a whole fraction of the run"


def _who(signame: str) -> str:
    """Who sends a signal, as a message says it."""
    return {
        "SIGINT": "by the user (SIGINT, Ctrl-C)",
        "SIGTERM": "by SIGTERM (a request to end the process)",
        "SIGHUP": "by SIGHUP (the terminal closed)",
    }.get(signame, f"by {signame}")


#: what a Python-backed FMU logs when a signal's exception reached its code: FtvSlave's
#: ``Interrupted: SIGINT`` (ftv.runctl.Interrupted) or ``KeyboardInterrupt: ...`` (Python's
#: own), or pythonfmu's wrapper's ``PyObject_CallMethod Interrupted('SIGINT')``
_SIGNAL_IN_FMU = re.compile(r"\bInterrupted(?:: |\(')(?P<sig>SIG[A-Z0-9]+)|\bKeyboardInterrupt\b")


def interruption(
    exc: BaseException, signum: int | None = None, t: float | None = None
) -> str | None:
    """The run's end as an interruption, if it was one: ``signum`` (a signal received,
    :func:`ftv.runctl.received`), a KeyboardInterrupt, or an FMU's error that is a signal's
    exception raised inside the FMU's code. The component in whose call it arrived is named
    as where, not blamed: its fmi2Error is the signal's doing (``t``: the master's time, said
    when no FMU call is named). None for any other failure."""
    name = signal_name(signum) if signum else None
    if isinstance(exc, KeyboardInterrupt):
        sig = getattr(exc, "signum", None)
        name = name or (signal_name(sig) if sig else "SIGINT")
    where = f" at t = {fmt_t(t)} s" if t is not None else ""
    if isinstance(exc, FMUStatusError):
        found = _SIGNAL_IN_FMU.search(exc.detail or "")
        if found and not name:
            name = found["sig"] or "SIGINT"
        if name:
            at = f" at t = {fmt_t(exc.time)} s" if exc.time is not None else ""
            where = (
                f" during the {exc.function} of component {exc.component!r}{at} (the signal "
                f"arrived in the FMU's code, which returned "
                f"{FMI2_STATUS.get(exc.status, exc.status)} because of it; the component "
                "did not fail)"
            )
    if not name:
        return None
    return f"run interrupted {_who(name)}{where}"
