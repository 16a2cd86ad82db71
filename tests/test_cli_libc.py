"""The command line answers fmpy's ``ctypes.util.find_library("c")`` without forking
``ldconfig -p`` (ftv.master.libc, issue 30). References: ldconfig itself (the real
find_library, run in a child process), and the interpreter's audit events (a
``subprocess.Popen`` event is raised for every child process started)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from ftv.master import libc

glibc = pytest.mark.skipif(
    sys.platform != "linux" or not (os.confstr("CS_GNU_LIBC_VERSION") or "").startswith("glibc"),
    reason="glibc on Linux only",
)

_CHILD = """
import sys
started = []
def hook(event, args):
    if event == "subprocess.Popen":
        started.append(args[1])
sys.addaudithook(hook)
if sys.argv[1] == "known":
    from ftv.master.libc import answer_libc_lookup
    answer_libc_lookup()
import ctypes.util
name = ctypes.util.find_library("c")
import fmpy
print(name, fmpy.libc._name, len(started), " ".join(map(str, started)))
"""


def _child(mode: str) -> list[str]:
    p = subprocess.run([sys.executable, "-c", _CHILD, mode], capture_output=True, text=True,
                       timeout=120)  # fmt: skip
    assert p.returncode == 0, p.stderr
    return p.stdout.split()


@glibc
def test_the_answer_is_ldconfigs_and_nothing_is_forked():
    name, loaded, forks, *_ = _child("ldconfig")  # the real look-up, as fmpy makes it
    assert name == loaded == libc.GLIBC_SONAME and int(forks) >= 1
    name, loaded, forks, *what = _child("known")
    assert name == loaded == libc.GLIBC_SONAME
    assert int(forks) == 0, what


def test_other_libraries_are_looked_up_as_before():
    import ctypes.util

    before = ctypes.util.find_library
    try:
        libc.answer_libc_lookup()
        assert ctypes.util.find_library("m") == before("m")
        assert ctypes.util.find_library("no-such-library-xyz") is None
    finally:
        ctypes.util.find_library = before
