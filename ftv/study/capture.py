"""What a study worker reports of a point: its name, the FMUs' log lines of the point
(captured per thread from fmpy's print) and an exception as one line of text."""

from __future__ import annotations

import io
import os
import socket
import sys
import threading
import traceback

_LOCK = threading.Lock()


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


class _ThreadStdout:
    """sys.stdout that sends what one thread prints to that thread's buffer (fmpy prints
    the FMU log messages; a Dask worker may run points in several threads at once)."""

    def __init__(self, orig):
        self._orig = orig
        self._local = threading.local()

    def write(self, text):
        buf = getattr(self._local, "buf", None)
        return (buf if buf is not None else self._orig).write(text)

    def flush(self):
        buf = getattr(self._local, "buf", None)
        (buf if buf is not None else self._orig).flush()

    def __getattr__(self, name):
        return getattr(self._orig, name)


class capture:  # noqa: N801 - used as a function: ``with capture(buf): ...``
    """Collect what the FMUs log (through fmpy's print) in ``buf``, in this thread.

    A plain context manager class (no generator): a study enters it three times per
    point."""

    __slots__ = ("_buf", "_proxy")

    def __init__(self, buf: io.StringIO):
        self._buf = buf

    def __enter__(self):
        proxy = sys.stdout
        if not isinstance(proxy, _ThreadStdout):
            with _LOCK:
                if not isinstance(sys.stdout, _ThreadStdout):
                    sys.stdout = _ThreadStdout(sys.stdout)
                proxy = sys.stdout
        self._proxy = proxy
        proxy._local.buf = self._buf
        return None

    def __exit__(self, *exc):
        self._proxy._local.buf = None
        return False


def error_text(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}"
    if not isinstance(exc, ValueError | RuntimeError):
        tb = traceback.extract_tb(exc.__traceback__)
        if tb:
            text += f" (at {os.path.basename(tb[-1].filename)}:{tb[-1].lineno})"
    return text


def log_text(text: str, limit: int = 600) -> str:
    """The distinct FMU log lines of a point (first ones first), shortened."""
    seen: list[str] = []
    for line in text.splitlines():
        line = line.strip()
        if line and line not in seen:
            seen.append(line)
    out = " | ".join(seen)
    return out if len(out) <= limit else out[: limit - 3] + "..."
