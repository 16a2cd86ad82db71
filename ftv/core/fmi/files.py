"""File parameters of an FMU (a path that an .ssv can set): where they may point.

A file parameter is read, and refused unless it is

* inside the FMU's own resources folder (a relative value is taken relative to it), or
  inside the folder of the SSP that the running system was loaded from (the nearest
  folder above the file that holds an SSP's ``SystemStructure.ssd``) - after symbolic
  links are resolved;
* a regular file (not a device, a FIFO, a socket or a folder) of at most ``max_bytes``.

The file is opened once and every check after the path's is made on that open
descriptor (``fstat``, the path the descriptor names), and the bytes returned are read
from it: a file swapped, replaced by a link, a FIFO or a bigger file between the check and
the read is refused, never read (a separate check then read would read whatever is there
by then). Error messages name the parameter and the path and never quote the file's
contents.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

#: the largest file a file parameter may name, bytes
MAX_FILE_BYTES = 4 * 1024 * 1024

# no blocking open of a FIFO swapped in, no following a link swapped in as the last part
_OPEN_FLAGS = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
_OPEN_FLAGS |= getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)


class FileParameterError(ValueError):
    """A file parameter names a file the FMU may not read (the message says why)."""


def _ssp_root(path: Path) -> Path | None:
    for folder in path.parents:
        if (folder / "SystemStructure.ssd").is_file():
            return folder
    return None


def _checked_location(name: str, value: str, resources: str | Path | None) -> Path:
    """The real path of ``value``, refused unless inside the resources or an SSP folder."""
    if "\0" in value:
        raise FileParameterError(f"parameter {name}: the path contains a NUL byte")
    raw = Path(value)
    res = Path(os.path.realpath(resources)) if resources else None
    if not raw.is_absolute():
        if res is None:
            raise FileParameterError(
                f"parameter {name} = {value!r}: a relative path needs the FMU's resources"
            )
        raw = res / raw
    real = Path(os.path.realpath(raw))
    inside_resources = res is not None and res in real.parents
    if not inside_resources and _ssp_root(real) is None:
        raise FileParameterError(
            f"parameter {name} = {value!r}: {real} is neither inside this FMU's resources nor "
            "inside the folder of an SSP; put the file in the SSP (resources/...)"
        )
    return real


def _opened_path(fd: int) -> Path | None:
    """The path the open descriptor ``fd`` names (Linux: /proc/self/fd), else None."""
    try:
        return Path(os.readlink(f"/proc/self/fd/{fd}"))
    except OSError:
        return None


def _check_open_file(name: str, value: str, real: Path, fd: int, max_bytes: int) -> None:
    """Refuse the open ``fd`` unless it is the regular file ``real`` of at most max_bytes."""
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        raise FileParameterError(f"parameter {name} = {value!r}: {real} is not a regular file")
    if st.st_size > max_bytes:
        raise FileParameterError(
            f"parameter {name} = {value!r}: {real} has {st.st_size} bytes, more than the "
            f"limit of {max_bytes}"
        )
    opened = _opened_path(fd)
    if opened is not None:
        same = opened == real
    else:  # no /proc: the path must still name the opened file
        now = os.stat(real)
        same = (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino)
    if not same:
        raise FileParameterError(
            f"parameter {name} = {value!r}: {real} was replaced while it was being opened"
        )


def read_file_parameter(
    name: str, value: str, resources: str | Path | None, *, max_bytes: int = MAX_FILE_BYTES
) -> tuple[Path, bytes]:
    """The real path and the bytes of the file parameter ``name`` = ``value`` (see the
    module): the location, type and size checked on the descriptor the bytes come from."""
    real = _checked_location(name, value, resources)
    try:
        # a device or FIFO is refused before it is opened (opening one can act)
        if not stat.S_ISREG(os.stat(real).st_mode):
            raise FileParameterError(f"parameter {name} = {value!r}: {real} is not a regular file")
        fd = os.open(real, _OPEN_FLAGS)
    except OSError as exc:
        raise FileParameterError(
            f"parameter {name} = {value!r}: cannot be read ({exc.strerror or type(exc).__name__})"
        ) from None
    try:
        _check_open_file(name, value, real, fd, max_bytes)
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(max_bytes + 1)
    finally:
        os.close(fd)
    if len(data) > max_bytes:  # it grew after the fstat
        raise FileParameterError(
            f"parameter {name} = {value!r}: {real} has more than the limit of {max_bytes} bytes"
        )
    return real, data
