"""Messages that a terminal shows as they are meant.

* :func:`one_line`: a message (or an exception) on one line, for a one-line error.
* :func:`clean_fmu_text`: an FMU's log message with terminal escape sequences and control
  characters removed and cut to :data:`MAX_MESSAGE` characters (the full text goes to the
  ``ftv.master`` logger at DEBUG level: ``ftv --log-file FILE``).
* :func:`archive_paths`: a message naming a file inside the master's temporary work
  folder (``/tmp/ftv_master_123_x/ssp/SystemStructure.ssd:5``) names it inside the archive
  instead (``CTAT.ssp:SystemStructure.ssd:5``).
"""

from __future__ import annotations

import re
from pathlib import Path

#: characters of an FMU message shown (the rest is in the log)
MAX_MESSAGE = 400
# CSI (ESC [ ... final), OSC (ESC ] ... BEL or ESC \), other two-character escapes
_ESCAPES = re.compile(
    r"\x1b\[[0-?]*[ -/]*[@-~]|\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)?|\x1b[@-_]|\x9b[0-?]*[ -/]*[@-~]"
)
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")
_WORKDIR = re.compile(
    r"(?P<dir>(?:[A-Za-z]:)?[^\s'\"():]*ftv_master_\d+_[A-Za-z0-9_]+)[/\\](?P<part>ssp|fmu_\d{3})[/\\]"
)


def one_line(text) -> str:
    """``text`` (or an exception's message) on one line, runs of white space as one space;
    an exception without a message gives its type's name."""
    line = " ".join(str(text).split())
    if not line and isinstance(text, BaseException):
        return type(text).__name__
    return line


def clean_fmu_text(text: str, limit: int = MAX_MESSAGE) -> str:
    """One line, no escapes or control characters, at most ``limit`` characters."""
    text = _ESCAPES.sub("", text)
    text = _CONTROL.sub(" ", text)
    text = " ".join(text.split())
    if len(text) > limit:
        text = f"{text[:limit]}... ({len(text) - limit} more characters in the log)"
    return text


def archive_paths(message: str, ssp: str | Path | None) -> str:
    """Replace paths in the master's work folder by ``ARCHIVE:member``."""
    name = Path(ssp).name if ssp else "the SSP"

    def sub(m):
        return f"{name}:" if m.group("part") == "ssp" else f"(unpacked FMU {m.group('part')}):"

    return _WORKDIR.sub(sub, message)
