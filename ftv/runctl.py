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
import stat
import tempfile
import threading
from pathlib import Path

from . import interrupts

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


def signal_name(signum: int) -> str:
    """``SIGINT`` ..., or ``signal N`` for a number that names none."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _handler(signum, frame):
    if not _received or _received[-1] != signum or len(_received) < 64:
        _received.append(signum)  # (bounded: a deferred signal is re-raised every 20 ms)
    interrupts.deliver(signum, frame, Interrupted)  # raises where that is safe


def install() -> None:
    """Handle SIGINT, SIGTERM and SIGHUP by raising :class:`Interrupted` (main thread),
    where that is safe (:mod:`ftv.interrupts`: never inside an FMU's code, a ctypes
    callback or a clean-up; a deferred signal is raised as soon as the FMU call returns)."""
    del _received[:]
    interrupts.reset()
    # tempfile probes its folder on first use with a file it then removes: a signal in
    # between left that empty file behind (an 8-letter name in TMPDIR); probe it now
    tempfile.gettempdir()
    if threading.current_thread() is not threading.main_thread():
        return
    for s in HANDLED:
        try:
            signal.signal(s, _handler)
        except (OSError, ValueError):  # pragma: no cover - e.g. an ignored SIGHUP under nohup
            pass


def ending() -> None:
    """The command has its exit status: ignore the handled signals from here on. Python's
    finalisation restores their default action, so a copy arriving late (a wrapper such as
    ``timeout`` forwards a second Ctrl-C) killed the exiting process by the signal (status
    -2 instead of 130, in 2 of 12 soak runs)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for s in HANDLED:
        try:
            signal.signal(s, signal.SIG_IGN)
        except (OSError, ValueError):  # pragma: no cover
            pass


# ------------------------------------------------------------------ stale work folders
WORKDIR_PREFIX = "ftv_master_"
#: a work folder's name: ftv_master_<pid>_n<pid namespace inode>b<boot id, 8 hex>[L]_...;
#: ``L``: the folder is locked (flock on the folder itself) as long as its owner lives
_WORKDIR = re.compile(rf"^{WORKDIR_PREFIX}(\d+)_(?:n(\d+)b([0-9a-f]{{8}})(L?)_)?")
#: an FMU's staging folder (ftv.fmi.build's bootstrap): ftv-fmu-<Model>-<pid>-n<ns>b<boot>[L]-
_STAGING = re.compile(r"^ftv-fmu-[A-Za-z0-9_]+?-(?:(\d+)-n(\d+)b([0-9a-f]{8})(L?)-)?")
_LOCKS: dict[str, int] = {}  # this process's locked work folders -> the fd holding the lock
#: what both names start with: the sweep's first test of each entry of the temporary folder
#: (a busy /tmp holds thousands: a DirEntry and two regex matches an entry were ~28 M
#: instructions of every command on this machine's 5 700 entries; a name and a
#: ``str.startswith``, ~12 M, most of it reading the folder)
_PREFIXES = (WORKDIR_PREFIX, "ftv-fmu-")


def owner_tag() -> str:
    """``n<pid namespace inode>b<boot id>`` of this process: a pid in a folder's name is
    trusted only with this tag (a pid of another namespace, or of an earlier boot, is
    another process's). ``n0``: unknown (no /proc) - then only a lock proves anything."""
    try:
        ns = os.stat("/proc/self/ns/pid").st_ino
    except OSError:
        ns = 0
    try:
        with open("/proc/sys/kernel/random/boot_id", encoding="ascii") as f:
            boot = f.read().strip().replace("-", "")[:8].lower()
    except OSError:
        boot = ""
    if not re.fullmatch(r"[0-9a-f]{8}", boot):
        ns, boot = 0, "0" * 8
    return f"n{ns}b{boot}"


def workdir_prefix() -> str:
    """The prefix of this process's work folders (``tempfile.mkdtemp(prefix=...)``): pid,
    pid namespace and boot, so that a sweep in another namespace never takes it for dead."""
    return f"{WORKDIR_PREFIX}{os.getpid()}_{owner_tag()}_"


def _lock_folder(path: str) -> int | None:
    """An fd of the folder ``path`` holding an exclusive flock on it, or None if another
    process holds one (or there is no flock here)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - no flock (Windows): names prove it alone
        return None
    flags = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def make_workdir(suffix: str = "", dir: str | Path | None = None) -> Path:  # noqa: A002
    """A new work folder of this process (mode 0700), named by :func:`workdir_prefix` and
    marked ``L``: locked (flock on the folder) until it is removed or the process ends. A
    sweep removes a locked folder once its lock can be taken, whatever the pid in its name
    (in any namespace). The folder is locked under a name without the mark, then renamed:
    a folder with the mark is always locked while its owner lives."""
    for held in list(_LOCKS):  # the locks of folders removed since
        if not os.path.isdir(held):
            os.close(_LOCKS.pop(held))
    tmp = tempfile.mkdtemp(prefix=workdir_prefix() + suffix, dir=dir)
    fd = _lock_folder(tmp)
    if fd is None:  # pragma: no cover - no flock: the name (pid, namespace, boot) proves it
        return Path(tmp)
    head, name = os.path.split(tmp)
    tag = owner_tag()
    final = os.path.join(head, name.replace(f"_{tag}_", f"_{tag}L_", 1))
    os.rename(tmp, final)
    _LOCKS[final] = fd
    return Path(final)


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


def _boot_time() -> float | None:
    try:
        with open("/proc/stat", encoding="ascii") as f:
            for line in f:
                if line.startswith("btime "):
                    return float(line.split()[1])
    except (OSError, ValueError):
        pass
    return None


def _stale(folder: str, m: re.Match, tag: str, mtime: float) -> tuple[bool, int | None]:
    """Whether the owner of a work or staging folder is provably dead: a folder marked
    locked (``L``) whose lock can be taken; one not marked whose name carries this pid
    namespace and boot and whose pid is gone; any last changed before this boot.
    Returns (stale, the fd holding the lock taken, which the caller closes)."""
    pid, ns, boot, locked = m.group(1), m.group(2), m.group(3), m.group(4)
    if locked:
        fd = _lock_folder(folder)
        return (True, fd) if fd is not None else (False, None)
    if ns is not None and not tag.startswith("n0b"):
        if f"n{ns}b{boot}" == tag and int(pid) != os.getpid() and not _alive(int(pid)):
            return True, None
    booted = _boot_time()
    return (booted is not None and mtime < booted - 60.0), None


def remove_stale_workdirs(tmp: str | Path | None = None) -> list[Path]:
    """Remove this user's work folders (``ftv_master_*``) and FMU staging folders
    (``ftv-fmu-*``, also in ``$FTV_FMU_STAGING_DIR``) whose owner is provably dead
    (:func:`_stale`: its lock can be taken, or its name's pid is gone in this very pid
    namespace and boot, or it predates this boot); returns them. Folders of live
    processes, of other users, of another namespace unlocked or locked by a live process,
    and of unknown origin are left alone."""
    roots = [Path(tmp or tempfile.gettempdir())]
    staging = os.environ.get("FTV_FMU_STAGING_DIR")
    if tmp is None and staging:
        roots.append(Path(staging))
    removed = []
    uid = os.getuid() if hasattr(os, "getuid") else None
    tag = owner_tag()
    for root in dict.fromkeys(roots):
        try:  # (names only: a DirEntry of each of thousands of entries cost ~1/4 more)
            names = [n for n in os.listdir(root) if n.startswith(_PREFIXES)]
        except OSError:
            continue
        for name in names:
            m = _WORKDIR.match(name) or _STAGING.match(name)
            if not m:
                continue
            path = os.path.join(root, name)
            try:
                st = os.lstat(path)
                if not stat.S_ISDIR(st.st_mode):
                    continue
                if uid is not None and st.st_uid != uid:
                    continue
            except OSError:
                continue
            if path in _LOCKS:
                continue
            stale, fd = _stale(path, m, tag, st.st_mtime)
            try:
                if stale:
                    shutil.rmtree(path, ignore_errors=True)
            finally:
                if fd is not None:
                    os.close(fd)
            if stale and not os.path.exists(path):
                removed.append(Path(path))
    return removed
