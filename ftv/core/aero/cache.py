"""A cache of the derived aerodynamic data (the DATCOM estimate with its vortex-lattice
solve takes seconds; an FMU instantiates in milliseconds with the cache).

The key is a hash of every vehicle parameter and of the estimating code
(``datcom.py`` and the lattice, method-choice and stall modules it calls), so a changed
planform, fin, calibration or method re-derives; the cache is plain JSON (no pickle: it
is read inside FMUs, under another package name).
``python build_fmus.py`` warms it before it vendors the core into the FMUs; a miss at run
time derives the data as before and writes nothing.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from ..vehicle import DATA_DIR
from .data import AeroData

CACHE_DIR = DATA_DIR / "_derived"
_HERE = Path(__file__).resolve().parent
#: hash of the estimating code and of the data set's form, taken at import (an FMU's
#: files may be gone later)
_CODE_HASH = hashlib.sha256(
    b"".join(
        (_HERE / f).read_bytes()
        for f in ("datcom.py", "vlm.py", "methods.py", "stall.py", "data.py")
        if (_HERE / f).is_file()
    )
).hexdigest()


def key(vehicle) -> str:
    h = hashlib.sha256()
    for name in sorted(vehicle.params):
        p = vehicle.params[name]
        h.update(f"{name}={p.value!r} [{p.unit}]\n".encode())
    h.update(_CODE_HASH.encode())
    return h.hexdigest()[:20]


def _path(vehicle) -> Path:
    return CACHE_DIR / f"aero-{key(vehicle)}.json"


def _to_json(d: AeroData) -> dict:
    return {
        "coeffs": {k: np.asarray(v).tolist() for k, v in d.coeffs.items()},
        "mach_bounds": list(d.mach_bounds),
        "mach_rep": list(d.mach_rep),
        "blend_half_width": d.blend_half_width,
        "alpha_range": list(d.alpha_range),
        "beta_max": d.beta_max,
        "mach_max": d.mach_max,
        "S": d.S,
        "b": d.b,
        "cbar": d.cbar,
        "info": {k: list(v) for k, v in d.info.items()},
        "fit_residual": d.fit_residual,
    }


def _from_json(j: dict) -> AeroData:
    return AeroData(
        coeffs={k: np.array(v, dtype=float) for k, v in j["coeffs"].items()},
        mach_bounds=tuple(j["mach_bounds"]),
        mach_rep=tuple(j["mach_rep"]),
        blend_half_width=j["blend_half_width"],
        alpha_range=tuple(j["alpha_range"]),
        beta_max=j["beta_max"],
        mach_max=j["mach_max"],
        S=j["S"],
        b=j["b"],
        cbar=j["cbar"],
        info={k: tuple(v) for k, v in j["info"].items()},
        fit_residual=j["fit_residual"],
    )


def derive_cached(vehicle) -> AeroData:
    """``datcom.derive(vehicle)``, from the cache when it holds this vehicle and code."""
    path = _path(vehicle)
    if path.is_file():
        try:
            return _from_json(json.loads(path.read_text(encoding="utf-8")))
        except (OSError, ValueError, KeyError, TypeError):
            pass  # a damaged cache file: derive again
    from . import datcom  # the estimation, only on a miss

    return datcom.derive(vehicle)


def warm(vehicle) -> Path:
    """Derive and store the data of ``vehicle`` (stale entries are removed)."""
    from . import datcom

    data = datcom.derive(vehicle)
    CACHE_DIR.mkdir(parents=True, exist_ok=True)
    path = _path(vehicle)
    for old in CACHE_DIR.glob("aero-*.json"):
        if old != path:
            old.unlink()
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(_to_json(data)), encoding="utf-8")
    tmp.replace(path)
    return path
