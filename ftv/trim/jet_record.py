"""The vehicle record an FMU built by ``ftv build`` carries: the data of the vehicle it was
built from that the trim report's secondary-jet figure needs (:mod:`.secondary_jet`).

``ftv build`` (:func:`ftv.builder.make.build_fmus`) writes :data:`RECORD_FILE` into the
resources folder of every FMU it builds (FMI 2.0 section 2.1: ``resources/`` holds any
files the FMU carries), the CTAT's as well as a user's ``--vehicle``. It is data, not
code: a host reads it from the FMU as loaded (the folder it was unpacked to), never from
the FMU's Python module. An FMU without it (a user's own component, an FMU from another
tool or an older build) has no record, and the figure is then refused, not guessed.

Content (JSON, SI as the key names and ``ftv.core.propulsion.cycle.CycleDesign`` say)::

    {"format": "ftv-cosim.vehicle-record", "version": 1, "vehicle": "CTAT-H",
     "cycle": {<every CycleDesign field>: number},
     "secondary_supply": {"supply_pressure_factor": number, "tank_temperature_K": number}}

``cycle`` is ``CycleDesign.from_vehicle`` of the vehicle (engine.toml [engine], [cycle]);
``secondary_supply`` its coflow.toml ``secondary_supply.supply_pressure_factor`` and
``secondary_supply.tank_temperature``. A record read back is checked as hostile input:
size, UTF-8 JSON, format and version, every field present, a finite number in its range.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from ..core.propulsion.cycle import CycleDesign

#: the record's file name in an FMU's resources folder
RECORD_FILE = "ftv-vehicle-record.json"
FORMAT = "ftv-cosim.vehicle-record"
VERSION = 1
#: a record is a few hundred bytes; anything much larger is not one
MAX_BYTES = 16384
_SUPPLY = {
    "supply_pressure_factor": "secondary_supply.supply_pressure_factor",
    "tank_temperature_K": "secondary_supply.tank_temperature",
}
_CYCLE_FIELDS = tuple(f.name for f in dataclasses.fields(CycleDesign))


class RecordError(ValueError):
    """A vehicle record is missing or not a valid record (the message says which and why)."""


@dataclasses.dataclass(frozen=True)
class VehicleRecord:
    """A vehicle record as read (SI)."""

    vehicle: str
    design: CycleDesign
    supply_pressure_factor: float
    tank_temperature_K: float


def record_of(vehicle) -> dict:
    """The record of a :class:`ftv.core.vehicle.Vehicle` (JSON-ready)."""
    design = CycleDesign.from_vehicle(vehicle)
    return {
        "format": FORMAT,
        "version": VERSION,
        "vehicle": vehicle.name,
        "cycle": {n: getattr(design, n) for n in _CYCLE_FIELDS},
        "secondary_supply": {k: vehicle.si(name) for k, name in _SUPPLY.items()},
    }


def write_record(vehicle, folder: str | Path) -> Path:
    """Write the record of ``vehicle`` into ``folder``; return its path."""
    path = Path(folder) / RECORD_FILE
    text = json.dumps(record_of(vehicle), indent=1, allow_nan=False) + "\n"
    path.write_text(text, encoding="utf-8")
    return path


def _number(value, where: str, low: float, high: float, open_low=True) -> float:
    """``value`` as a float if it is a finite number in (low, high] (``open_low``) or
    [low, high], else RecordError naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RecordError(f"{where} = {value!r:.40} is not a number")
    try:
        x = float(value)  # (a JSON integer of 400 digits is none: OverflowError)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise RecordError(f"{where} = {str(value):.40} is not a finite number")
    if (x <= low if open_low else x < low) or x > high:
        lo = "(" if open_low else "["
        raise RecordError(f"{where} = {x!r} is outside {lo}{low:g}, {high:g}]")
    return x


#: the ranges of a record's numbers (low, high, low open), by the ending or start of their
#: names: those of a small turbojet burning a hydrocarbon or hydrogen, which the cycle model
#: and the slot formula are written for; a number outside is refused, not computed with
#: (a tank at 1e308 K gave an infinite figure, a supply factor of 1e300 a plausible one)
_RANGES = (
    ("eta_", (0.0, 1.0, True)),  # efficiencies
    ("dp_", (0.0, 0.5, False)),  # total-pressure losses
    ("gamma_", (1.0, 5.0 / 3.0, True)),  # ratios of specific heats (a monatomic gas's)
    ("cp_", (0.0, 2.0e4, True)),  # J/(kg K): air ~1005, hydrogen ~14300
    ("_K", (0.0, 3000.0, True)),  # temperatures
    ("_Pa", (0.0, 1.0e7, True)),  # pressures
    ("_rpm", (0.0, 1.0e6, True)),
    ("_N", (0.0, 1.0e6, True)),  # thrusts
    ("_kg_s", (0.0, 100.0, True)),  # fuel flows
    ("_J_kg", (0.0, 2.0e8, True)),  # heating values: kerosene 4.3e7, hydrogen 1.2e8
    ("PR_max", (1.0, 100.0, True)),  # compressor pressure ratio
    ("supply_pressure_factor", (0.0, 10.0, True)),  # the slot's supply / the nozzle's pt5
)


def _range(name: str) -> tuple[float, float, bool]:
    """(low, high, low open) of the record's number ``name`` (:data:`_RANGES`)."""
    for key, rng in _RANGES:
        if name.startswith(key) or name.endswith(key):
            return rng
    raise AssertionError(f"no range for the record's {name}")  # a field added without one


def _table(doc: dict, key: str, names, where: str) -> dict:
    got = doc.get(key)
    if not isinstance(got, dict):
        raise RecordError(f"{where}: {key!r} is not a table of numbers")
    missing = [n for n in names if n not in got]
    extra = sorted(str(n) for n in got if n not in names)
    if missing or extra:
        raise RecordError(f"{where}: {key!r} lacks {missing} / has unknown {extra[:5]}")
    return got


def parse_record(data: bytes, where: str) -> VehicleRecord:
    """The record in ``data`` (the bytes of a record file), checked; RecordError naming
    ``where`` and the field otherwise."""
    if len(data) > MAX_BYTES:
        raise RecordError(f"{where}: more than a record's {MAX_BYTES} bytes")
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeError, ValueError, RecursionError) as exc:  # (nested 6000 deep)
        raise RecordError(f"{where}: not UTF-8 JSON ({type(exc).__name__})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise RecordError(f"{where}: not an {FORMAT} (no such 'format' field)")
    if doc.get("version") != VERSION or isinstance(doc.get("version"), bool):
        raise RecordError(f"{where}: version {doc.get('version')!r:.20}, this ftv reads {VERSION}")
    name = doc.get("vehicle")
    if not isinstance(name, str) or not name.isprintable() or not 0 < len(name) <= 200:
        raise RecordError(f"{where}: 'vehicle' is not a printable name of 1-200 characters")
    cyc = _table(doc, "cycle", _CYCLE_FIELDS, where)
    design = CycleDesign(
        **{n: _number(cyc[n], f"{where}: cycle.{n}", *_range(n)) for n in _CYCLE_FIELDS}
    )
    sup = _table(doc, "secondary_supply", tuple(_SUPPLY), where)
    return VehicleRecord(
        name,
        design,
        *(_number(sup[n], f"{where}: {n}", *_range(n)) for n in _SUPPLY),
    )


def read_record(unzipdir: str | Path, where: str) -> VehicleRecord:
    """The record of the FMU unpacked in ``unzipdir`` (its ``resources/``); RecordError if
    it has none (``where``: how the message names the FMU) or it is not valid."""
    path = Path(unzipdir) / "resources" / RECORD_FILE
    try:
        if path.is_symlink() or not path.is_file():
            raise RecordError(f"{where} carries no vehicle record (resources/{RECORD_FILE})")
        with open(path, "rb") as f:
            data = f.read(MAX_BYTES + 1)
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise RecordError(f"{where}: cannot read resources/{RECORD_FILE} ({why})") from None
    return parse_record(data, f"{where}: resources/{RECORD_FILE}")
