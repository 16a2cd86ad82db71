"""File parameters of an FMU (a path that an .ssv can set): where they may point.

A file parameter is resolved, and refused unless it is

* inside the FMU's own resources folder (a relative value is taken relative to it), or
  inside the folder of the SSP that the running system was loaded from (the nearest
  folder above the file that holds an SSP's ``SystemStructure.ssd``) - after symbolic
  links are resolved;
* a regular file (not a device, a FIFO, a socket or a folder) of at most ``max_bytes``.

Error messages name the parameter and the path and never quote the file's contents.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

#: the largest file a file parameter may name, bytes
MAX_FILE_BYTES = 4 * 1024 * 1024


class FileParameterError(ValueError):
    """A file parameter names a file the FMU may not read (the message says why)."""


def _ssp_root(path: Path) -> Path | None:
    for folder in path.parents:
        if (folder / "SystemStructure.ssd").is_file():
            return folder
    return None


def resolve_file_parameter(
    name: str, value: str, resources: str | Path | None, *, max_bytes: int = MAX_FILE_BYTES
) -> Path:
    """The real path of the file parameter ``name`` = ``value``, checked (see the module)."""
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
    try:
        st = os.stat(real)
    except OSError as exc:
        raise FileParameterError(
            f"parameter {name} = {value!r}: cannot be read ({exc.strerror or type(exc).__name__})"
        ) from None
    if not stat.S_ISREG(st.st_mode):
        raise FileParameterError(f"parameter {name} = {value!r}: {real} is not a regular file")
    if st.st_size > max_bytes:
        raise FileParameterError(
            f"parameter {name} = {value!r}: {real} has {st.st_size} bytes, more than the "
            f"limit of {max_bytes}"
        )
    return real
