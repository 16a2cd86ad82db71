"""Step 4 of an FMU build: the ftv C shim in front of pythonfmu's Linux binary.

The shim (``ftv/fmi/shim/ftv_fmi2_shim.c`` for FMI 2.0 and pythonfmu,
``ftv/fmi/shim/ftv_fmi3_shim.c`` for FMI 3.0 and pythonfmu3, both including
``ftv_shim_common.c``; compiled here with the system C compiler) turns the errors the
Python side logs into fmi2Error / fmi3Error, gets libpython loaded for a non-Python host,
works around the wrappers' lifetime bugs, and refuses an instantiation whose GUID
(FMI 2.0) or instantiationToken (FMI 3.0) is not its FMU's (the build writes it into the
shim's slot: :func:`with_guid`).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from functools import lru_cache
from pathlib import Path

from .errors import FmuBuildError

__all__ = [
    "GUID_TAG",
    "REAL_LIB_NAME",
    "SHIM_SOURCE",
    "SHIM_SOURCES",
    "compiled_shim",
    "with_guid",
]

_SHIM_DIR = Path(__file__).resolve().parent / "shim"
# per FMI version: the shim's source and the fmpy c-code header it is compiled against
SHIM_SOURCES = {
    "2.0": (_SHIM_DIR / "ftv_fmi2_shim.c", "fmi2Functions.h"),
    "3.0": (_SHIM_DIR / "ftv_fmi3_shim.c", "fmi3Functions.h"),
}
SHIM_SOURCE = SHIM_SOURCES["2.0"][0]  # the FMI 2.0 shim (the name older call sites use)
REAL_LIB_NAME = "libpythonfmu-export.so"  # the shim loads this name from its own dir


def _find_cc() -> str | None:
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return cand
    return None


def compiled_shim(standard: str = "2.0") -> bytes:
    """Compile the C shim of FMI version ``standard`` ("2.0" or "3.0") once per process;
    return the shared library's bytes (its GUID slot unpatched: :func:`with_guid`)."""
    return _compiled_shim(standard)


@lru_cache(maxsize=2)
def _compiled_shim(standard: str) -> bytes:
    if standard not in SHIM_SOURCES:
        raise FmuBuildError(
            f"FMU build: no ftv C shim for FMI {standard!r}; the shims are for "
            + " and ".join(SHIM_SOURCES)
        )
    source, header = SHIM_SOURCES[standard]
    if not sys.platform.startswith("linux"):
        raise FmuBuildError(
            f"FMU build: the ftv C shim is built for Linux only (this is {sys.platform}); "
            "pass c_shim=False"
        )
    missing = [p for p in (source, _SHIM_DIR / "ftv_shim_common.c") if not p.is_file()]
    if missing:
        raise FmuBuildError(
            f"FMU build: the ftv FMI shim source {missing[0]} is missing (an install "
            "without ftv/fmi/shim/*.c?); build from a source checkout, or pass c_shim=False"
        )
    cc = _find_cc()
    if cc is None:
        raise FmuBuildError(
            "FMU build: no C compiler found ($CC, cc, gcc, clang) to build the ftv FMI shim "
            f"that turns Python-side errors into FMI {standard} errors; install gcc, or pass "
            "c_shim=False (errors then come back as fmi2Discard/fmi2OK, logged)"
        )
    import fmpy

    include = Path(fmpy.__file__).parent / "c-code"
    if not (include / header).is_file():
        raise FmuBuildError(
            f"FMU build: FMI {standard} headers ({header}) not found in {include}; "
            "install an fmpy that has them (fmpy >= 0.3 for FMI 3.0)"
        )
    with tempfile.TemporaryDirectory(prefix="ftv_shim_") as tmp:
        out = Path(tmp) / "shim.so"
        cmd = [
            cc,
            "-shared",
            "-fPIC",
            "-O2",
            "-std=c99",
            "-fvisibility=hidden",
            "-Wl,-Bsymbolic",
            f"-I{include}",
            str(source),
            "-o",
            str(out),
            "-ldl",
            "-lpthread",
            "-lm",
        ]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0 or not out.is_file():
            raise FmuBuildError(
                "FMU build: compiling the ftv FMI shim failed:\n  "
                + " ".join(cmd)
                + "\n"
                + res.stderr
            )
        return out.read_bytes()


GUID_TAG = b"ftv-guid-slot:"  # the shim's GUID slot: this tag, then 49 bytes


def with_guid(shim: bytes, guid: str, label: str) -> bytes:
    """The shim (either standard's) with the FMU's GUID (FMI 2.0) or instantiationToken
    (FMI 3.0) in its slot: it refuses any other at fmi2Instantiate /
    fmi3InstantiateCoSimulation. At most 48 ASCII characters."""
    at = shim.find(GUID_TAG + b"?" * 49)
    if at < 0 or shim.count(GUID_TAG) != 1:
        raise FmuBuildError(f"{label}: the compiled shim has no single GUID slot")
    value = guid.encode("ascii")
    if len(value) > 48:
        raise FmuBuildError(f"{label}: GUID {guid!r} does not fit the shim's slot")
    at += len(GUID_TAG)
    return shim[:at] + value.ljust(49, b"\0") + shim[at + 49 :]
