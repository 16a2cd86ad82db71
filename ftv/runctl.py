"""How a command ends: signals, exit codes, and the work folders of dead processes.

Exit codes of ``ftv`` (also in ``ftv --help`` and the README):

====  ==============================================================
0     done
1     failed (a component, a file or a computation failed; the message says which)
2     usage (the command line or an input is wrong; nothing ran)
3     trim infeasible (the answer is "this cannot be trimmed", with the limiting variable)
124   hang (an FMU did not return within ``--step-timeout``)
130   interrupted by Ctrl-C (SIGINT); SIGTERM and SIGHUP end with 128 + signal (143, 129)
====  ==============================================================

SIGINT, SIGTERM and SIGHUP are handled alike: the Python code running at that moment
gets :class:`Interrupted` (a ``KeyboardInterrupt``), so every ``with`` block closes:
result rows written so far are kept in ``NAME.partial``, the master's work folder (the
unpacked FMUs) is removed. Because a Python-backed FMU turns any exception into
``fmi2Error``, the signal is also recorded (:func:`received`): a run that ends in an error
after a signal is reported as interrupted, not as a failing component.

The master's work folders are named ``ftv_master_<pid>_*``; :func:`remove_stale_workdirs`
(run at every start of ``ftv``) removes those of this user whose process is gone (after a
SIGKILL or a crash of an FMU).
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import tempfile
import threading
from pathlib import Path

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INFEASIBLE, EXIT_HANG, EXIT_INTERRUPTED = (
    0,
    1,
    2,
    3,
    124,
    130,
)
EXIT_CODES_HELP = (
    "exit codes: 0 done, 1 failed, 2 usage (bad command line or input; nothing ran), "
    "3 trim infeasible, 124 hang (--step-timeout), 130 interrupted (Ctrl-C; SIGTERM 143, "
    "SIGHUP 129)"
)
HANDLED = tuple(s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGHUP")) if s)
_received: list[int] = []


class Interrupted(KeyboardInterrupt):  # noqa: N818 - a KeyboardInterrupt by another signal
    """A handled signal arrived (``signum``)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def received() -> int | None:
    """The first handled signal received since :func:`install`, or None."""
    return _received[0] if _received else None


def note(signum: int) -> None:
    """Record a signal (for handlers installed elsewhere, e.g. a study's)."""
    _received.append(signum)


def exit_status(signum: int) -> int:
    return 128 + int(signum)


def _handler(signum, frame):
    _received.append(signum)
    raise Interrupted(signum)


def install() -> None:
    """Handle SIGINT, SIGTERM and SIGHUP by raising :class:`Interrupted` (main thread)."""
    del _received[:]
    if threading.current_thread() is not threading.main_thread():
        return
    for s in HANDLED:
        try:
            signal.signal(s, _handler)
        except (OSError, ValueError):  # pragma: no cover - e.g. an ignored SIGHUP under nohup
            pass


# ------------------------------------------------------------------ stale work folders
WORKDIR_PREFIX = "ftv_master_"
_WORKDIR = re.compile(rf"^{WORKDIR_PREFIX}(\d+)_")


def workdir_prefix() -> str:
    """The prefix of this process's work folders (``tempfile.mkdtemp(prefix=...)``)."""
    return f"{WORKDIR_PREFIX}{os.getpid()}_"


def _alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return True
    return True


def remove_stale_workdirs(tmp: str | Path | None = None) -> list[Path]:
    """Remove this user's ``ftv_master_<pid>_*`` folders whose process is gone; returns
    them. Folders of live processes, of other users, and without a pid are left alone."""
    root = Path(tmp or tempfile.gettempdir())
    removed = []
    uid = os.getuid() if hasattr(os, "getuid") else None
    try:
        entries = list(os.scandir(root))
    except OSError:
        return removed
    for e in entries:
        m = _WORKDIR.match(e.name)
        if not m:
            continue
        try:
            st = e.stat(follow_symlinks=False)
            if not e.is_dir(follow_symlinks=False):
                continue
            if uid is not None and st.st_uid != uid:
                continue
        except OSError:
            continue
        pid = int(m.group(1))
        if pid == os.getpid() or _alive(pid):
            continue
        shutil.rmtree(e.path, ignore_errors=True)
        if not os.path.exists(e.path):
            removed.append(Path(e.path))
    return removed
