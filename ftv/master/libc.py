"""fmpy's look-up of the C library, answered without a child process (issue 30).

``import fmpy`` calls ``ctypes.util.find_library("c")``, which on Linux forks
``ldconfig -p`` and parses its listing: a fork, an exec and ~5 M instructions of every
command that loads a system. In a glibc process the answer is known, glibc's soname
:data:`GLIBC_SONAME` (what ldconfig names: ``tests/test_cli_libc.py`` compares them), so
:func:`answer_libc_lookup` (called by the command line before anything imports fmpy) makes
``find_library("c")`` answer it; any other name is looked up as before.
"""

from __future__ import annotations

import os
import sys

#: glibc's soname on Linux, but on alpha and ia64 (libc.so.6.1), where nothing is answered
GLIBC_SONAME = "libc.so.6"


def answer_libc_lookup() -> None:
    """Make ``ctypes.util.find_library("c")`` answer :data:`GLIBC_SONAME` in a glibc
    process on Linux that has not imported fmpy yet; elsewhere nothing changes."""
    if "fmpy" in sys.modules or sys.platform != "linux" or os.uname().machine in (
        "alpha", "ia64"
    ):  # fmt: skip
        return
    try:
        if not (os.confstr("CS_GNU_LIBC_VERSION") or "").startswith("glibc "):
            return
    except (ValueError, OSError):
        return
    import ctypes.util

    look_up = ctypes.util.find_library

    def find_library(name: str) -> str | None:
        return GLIBC_SONAME if name == "c" else look_up(name)

    ctypes.util.find_library = find_library
