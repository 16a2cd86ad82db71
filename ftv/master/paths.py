"""Paths and files as the load path checks them: inside a root (no '..' escape), relative
to it, their size, SHA-256 and identity (to notice a file changed meanwhile). Used by
several steps of :mod:`.load`; no step of its own."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        while chunk := fh.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()


def tree_size(root: Path) -> int:
    """Bytes of every file below ``root`` (symbolic links as links)."""
    total = 0
    for dirpath, _dirs, files in os.walk(root):
        for f in files:
            try:
                total += os.lstat(os.path.join(dirpath, f)).st_size
            except OSError:
                pass
    return total


def inside(path: Path, root: Path) -> bool:
    """``path`` lexically inside ``root`` (no '..' escape; symlinks are the caller's)."""
    p = Path(os.path.abspath(path))
    r = Path(os.path.abspath(root))
    return p == r or r in p.parents


def rel(path: Path, root: Path) -> str:
    return Path(os.path.relpath(os.path.abspath(path), os.path.abspath(root))).as_posix()


def stamp(path: Path) -> tuple:
    """(size, mtime, inode, device, ctime) of ``path``: another value later, another file
    (the ctime changes with any write, chmod or utime, and no program can set it back)."""
    st = path.stat()
    return st.st_size, st.st_mtime_ns, st.st_ino, st.st_dev, st.st_ctime_ns
