"""Validated modelDescriptions cached per user, keyed by their content (issue 30).

Reading and validating an FMU's modelDescription.xml (the FMI 2.0 schema, fmpy's reader
and checks, ours) costs ~4 ms an FMU, ~60 M instructions for the six FMUs of the default
system, at every load of every process. What it yields depends only on the file's bytes
and on the code that reads it, so it is kept in the user's FMU cache (:mod:`.fmu_cache`:
the same folder, used only if it is the user's own with mode 0700; ``FTV_FMU_CACHE=off``
switches both off):

* ``<cache>/descriptions/<key>``: ``key`` the SHA-256 of the file's bytes and of the
  reading code (this module, :mod:`.fmus`, :mod:`.annotations`, fmpy's and Python's
  versions: a change of any of them is another key, never a stale description);
* an entry holds the SHA-256 of its payload, then the payload: fmpy's ModelDescription
  as pickled when it was read and passed every check, and whether it declares its FMU
  stateless. It is written read-only (0400) by one ``rename`` of a finished file.

An entry is used only if its payload has the SHA-256 it carries (a changed, truncated or
cut entry is removed and the file read again), it unpickles with fmpy's description
classes and plain data only (:class:`_Unpickler`: any other class or function, e.g. a
forged entry that would run code, refuses it before anything of it is called), and the
description passes the master's own checks again (:func:`.fmus.read_fmu_description`:
co-simulation, a C identifier for the binary, a GUID). What it protects against is what
the FMU cache does: other users, accidental changes, interrupted and concurrent writes; a
process of the same user that forges a consistent entry gets no code run, and no
description past those checks.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import pickle
import stat
import sys
import tempfile
from pathlib import Path

__all__ = ["DescriptionCache", "open_descriptions"]

MAGIC = b"ftv-description 1\n"
#: the classes an entry may hold besides fmpy's description classes (plain data)
_PLAIN = {"set", "frozenset", "list", "dict", "tuple", "float", "int", "bool", "str"}
_READERS = ("fmus.py", "annotations.py", "ssd.py", "load.py", "description_cache.py")
_TAG: list[bytes] = []  # the reading code's digest, computed once per process


def _code_tag() -> bytes | None:
    """What the key covers besides the file: the reading code and its versions (None:
    the code's files cannot be read, e.g. from a zip: then nothing is cached)."""
    if not _TAG:
        import fmpy

        h = hashlib.sha256(f"{fmpy.__version__}\0{sys.version}\0".encode())
        here = os.path.dirname(os.path.abspath(__file__))
        try:
            for name in _READERS:
                with open(os.path.join(here, name), "rb") as fh:
                    h.update(fh.read() + b"\0")
        except OSError:
            _TAG.append(None)
        else:
            _TAG.append(h.digest())
    return _TAG[0]


#: the modules whose classes an entry may hold (their own classes only: no function)
_CLASSES = ("fmpy.model_description", "ftv.master.ssd")


class _Unpickler(pickle.Unpickler):
    """Builds the description classes of :data:`_CLASSES` and plain data; refuses any
    other global (a function, a class of another module) before anything is called."""

    def find_class(self, module: str, name: str):
        if module == "builtins" and name in _PLAIN:
            return getattr(__import__("builtins"), name)
        if module in _CLASSES:
            found = getattr(sys.modules.get(module), name, None)
            if isinstance(found, type) and found.__module__ == module:
                return found
        raise pickle.UnpicklingError(f"{module}.{name} is not part of a description")


class DescriptionCache:
    """The entries in ``folder`` (the user's, 0700: :func:`open_descriptions`)."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)

    @staticmethod
    def key(data: bytes, kind: str = "md") -> str:
        """The key of a file of ``kind`` ("md": a modelDescription.xml; "ssd" and "ssv"
        with the file's place in the SSP) and bytes ``data``."""
        head = b"ftv-" + kind.encode("utf-8", "surrogateescape") + b"\0" + _code_tag()
        return hashlib.sha256(head + b"\0" + data).hexdigest()

    def get(self, key: str):
        """(what was kept, its flag) of entry ``key``, or None: none, or one that changed
        or holds anything but descriptions and plain data (then it is removed)."""
        path = self.folder / key
        try:
            fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        except FileNotFoundError:
            return None
        except OSError:
            self.discard(key)  # (a symbolic link, ...)
            return None
        try:
            st = os.fstat(fd)
            ok = stat.S_ISREG(st.st_mode) and st.st_uid == os.geteuid()
            with os.fdopen(fd, "rb") as fh:
                fd = -1
                blob = fh.read() if ok else b""
        finally:
            if fd >= 0:
                os.close(fd)
        head, payload = blob[: len(MAGIC) + 65], blob[len(MAGIC) + 65 :]
        want = MAGIC + hashlib.sha256(payload).hexdigest().encode() + b"\n"
        if not ok or head != want:
            self.discard(key)
            return None
        try:
            got, flag = _Unpickler(io.BytesIO(payload)).load()
        except Exception:  # noqa: BLE001 - any refusal or damage: read the file again
            self.discard(key)
            return None
        if not isinstance(flag, bool):
            self.discard(key)
            return None
        return got, flag

    def put(self, key: str, obj, flag: bool = False) -> None:
        """Keep the validated ``obj`` (and ``flag``: for a description, whether it
        declares its FMU stateless) under ``key`` (a failure to write, e.g. a full disk,
        only means it is read again next time)."""
        try:
            payload = pickle.dumps((obj, bool(flag)), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # noqa: BLE001 - a description that does not pickle: not kept
            return
        blob = MAGIC + hashlib.sha256(payload).hexdigest().encode() + b"\n" + payload
        try:
            fd, tmp = tempfile.mkstemp(dir=self.folder, prefix="tmp-")
        except OSError:
            return
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(blob)
            os.chmod(tmp, 0o400)
            os.replace(tmp, self.folder / key)
        except OSError:
            with contextlib.suppress(OSError):
                os.unlink(tmp)

    def discard(self, key: str) -> None:
        with contextlib.suppress(OSError):
            os.unlink(self.folder / key)


def open_descriptions(cache) -> DescriptionCache | None:
    """The cache of descriptions in the user's FMU cache ``cache`` (an open
    :class:`~.fmu_cache.FMUCache`; None: none, or its ``descriptions`` folder is not a
    folder of the user's with mode 0700)."""
    if cache is None or _code_tag() is None:
        return None
    folder = cache.root / "descriptions"
    with contextlib.suppress(FileExistsError, OSError):
        os.mkdir(folder, 0o700)
    try:
        st = os.lstat(folder)
    except OSError:
        return None
    if (
        not stat.S_ISDIR(st.st_mode)
        or st.st_uid != os.geteuid()
        or stat.S_IMODE(st.st_mode) & 0o077
    ):
        return None
    return DescriptionCache(folder)
