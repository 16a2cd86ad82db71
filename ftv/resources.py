"""Where the package finds the repository's files it needs at run time.

In a source checkout (and an editable install) the component scripts (``components/``),
the uncertainty study spec and the example mission are the repository's own files. A
built wheel carries copies of them under ``ftv/_shipped/`` (``setup.py`` copies
:data:`SHIPPED` there at build time), so an installed package works without a checkout.
This module is the one place that knows the checkout's layout; it imports nothing.
"""

from __future__ import annotations

import shutil
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
#: the source checkout this package sits in, if it does (the folder holding build_fmus.py)
CHECKOUT = PACKAGE_DIR.parent
#: the copies a wheel carries of the checkout's files
SHIPPED_DIR = PACKAGE_DIR / "_shipped"
#: the checkout's files the package needs at run time (relative to the checkout)
SHIPPED = ("components", "studies/uncertainty.toml", "missions/example.toml")


def in_checkout() -> bool:
    """Whether this package is the ``ftv/`` folder of a source checkout."""
    return (CHECKOUT / "build_fmus.py").is_file() and (CHECKOUT / "components").is_dir()


def source_path(rel: str) -> Path:
    """A file or folder of :data:`SHIPPED`: the checkout's own when this package is in a
    checkout, else the copy the wheel carries (which may be absent: the caller says so)."""
    if rel.split("/", 1)[0] not in {s.split("/", 1)[0] for s in SHIPPED}:
        raise KeyError(f"{rel}: not one of the files the package ships ({', '.join(SHIPPED)})")
    return CHECKOUT / rel if in_checkout() else SHIPPED_DIR / rel


def ship(checkout: Path, package_dir: Path) -> list[Path]:
    """Copy :data:`SHIPPED` from ``checkout`` into ``package_dir/_shipped`` (what a wheel
    build does; component scripts only, no caches); returns the files written."""
    out = []
    for rel in SHIPPED:
        src, dest = Path(checkout) / rel, Path(package_dir) / "_shipped" / rel
        files = sorted(src.glob("*.py")) if src.is_dir() else [src]
        for f in files:
            target = dest / f.name if src.is_dir() else dest
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(f, target)
            out.append(target)
    return out
