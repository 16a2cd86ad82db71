"""Linear modes at the check flights' trim points (ftv.trim.linearize), as report tables
whose columns are read off the mode rows (unit from the key's suffix)."""

from __future__ import annotations

import importlib
import importlib.util

from ..trim import api
from .plan import log
from .table import Col, Table
from .trims import Point


def modes(system, points: list[tuple[str, Point]]) -> tuple[str, list[tuple[str, list]]]:
    """Linear modes at trim points via ftv.trim.linearize, if that module exists.

    Returns (status, [(label, modes_table rows)]); status is "ok", "not available: ..."
    or "failed: ..." (stated in the report, never replaced by made-up data)."""
    name = f"{__package__.rpartition('.')[0]}.trim.linearize"
    try:
        spec = importlib.util.find_spec(name)
    except ModuleNotFoundError:
        spec = None
    if spec is None:
        return f"not available: the module {name} does not exist in this installation", []
    out = []
    try:
        lin = importlib.import_module(name)
        plant = api.plant_for(system)
        for label, p in points:
            if not p.ok:
                continue
            model = lin.linearize(plant, p.res)
            out.append((label, list(lin.modes_table(model))))
    except Exception as exc:  # noqa: BLE001 - reported in the report, not hidden
        log(f"modes: failed: {type(exc).__name__}: {exc}")
        return f"failed: {type(exc).__name__}: {exc}", out
    return "ok", out


def modes_table(label: str, rows: list[dict], slug: str) -> Table:
    keys: list[str] = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    cols = []
    for k in keys:
        sample = plain(next((r[k] for r in rows if r.get(k) is not None), None))
        numeric = isinstance(sample, float | int) and not isinstance(sample, bool)
        unit = unit_from_key(k)
        if unit == "-" and numeric:
            unit = "1"
        fmt = ".4g" if numeric else "s"
        if k.endswith("_share"):  # a participation in [0, 1]: 1e-32 is a decoupled mode's 0
            fmt = ".3f"
        cols.append(Col(k, label_from_key(k), unit, fmt))
    t = Table(slug, f"Modes at {label}", cols)
    for r in rows:
        t.add({k: plain(r.get(k)) for k in keys})
    return t


def plain(v):
    if isinstance(v, list | tuple):
        return ", ".join(str(plain(x)) for x in v)
    if isinstance(v, complex):
        return f"{v.real:.6g}{v.imag:+.6g}j"
    if hasattr(v, "item"):  # numpy scalar
        v = v.item()
        if isinstance(v, complex):
            return f"{v.real:.6g}{v.imag:+.6g}j"
    return v


UNIT_SUFFIX = {
    "_rad_s": "rad/s",
    "_hz": "Hz",
    "_Hz": "Hz",
    "_s": "s",
    "_deg": "deg",
    "_1_s": "1/s",
    "_m_s": "m/s",
}


def _suffix(key: str) -> str | None:
    for suf in sorted(UNIT_SUFFIX, key=len, reverse=True):
        if key.endswith(suf):
            return suf
    return None


def unit_from_key(key: str) -> str:
    suf = _suffix(key)
    return "-" if suf is None else UNIT_SUFFIX[suf]


def label_from_key(key: str) -> str:
    """The report's column label of a modes key: its unit suffix (in the unit cell
    already) dropped, words spaced (``eigenvalue_real_1_s`` -> ``eigenvalue real``)."""
    suf = _suffix(key)
    return (key[: -len(suf)] if suf else key).replace("_", " ")
