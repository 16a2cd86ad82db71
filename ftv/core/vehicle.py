"""The vehicle as data: parameter files with a value, a unit and a source for every number.

A vehicle is a directory of TOML files (``ftv/data/ctat/`` for the CTAT), one per
discipline (``airframe.toml``, ``aero.toml``, ``engine.toml``, ``coflow.toml``, ...).
Each table entry is a parameter::

    [mass]
    m = { value = 46.0, unit = "kg", source = "seed Table 2", description = "take-off mass" }

and is addressed by its dotted name, ``"mass.m"``. Units are SI (angles in rad) unless
the entry says otherwise; ``Vehicle.si(name)`` converts the few non-SI units used in the
files (deg, g/min, km/h, rpm, %) to SI. The SSP parameter sets (.ssv) are generated from
these same files, so the vehicle has one source of truth.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

DATA_DIR = Path(__file__).resolve().parents[1] / "data"  # ftv/data: vendored into FMUs too
CTAT_DIR = DATA_DIR / "ctat"
#: the system composition beside the vehicle data (ftv.ssp.system), not parameters
SYSTEM_FILE = "system.toml"

#: factor and offset to SI for the units the data files may use; SI units map to (1, 0)
_TO_SI: dict[str, tuple[float, str]] = {
    "deg": (math.pi / 180.0, "rad"),
    "g/min": (1e-3 / 60.0, "kg/s"),
    "km/h": (1.0 / 3.6, "m/s"),
    "rpm": (2.0 * math.pi / 60.0, "rad/s"),
    "%": (0.01, "1"),
    "kN": (1e3, "N"),
    "kPa": (1e3, "Pa"),
    "g": (1e-3, "kg"),
}


class VehicleDataError(ValueError):
    """A vehicle parameter file is malformed, or a parameter is missing or out of range."""


@dataclass(frozen=True)
class Parameter:
    """One vehicle parameter: value, unit, where it comes from, what it means."""

    name: str
    value: float | str | list
    unit: str = "1"
    source: str = ""
    description: str = ""
    file: str = ""

    def si(self) -> tuple[float, str]:
        """Value and unit converted to SI (angles to rad)."""
        if not isinstance(self.value, int | float) or isinstance(self.value, bool):
            raise VehicleDataError(f"parameter {self.name!r} ({self.file}) is not a number")
        if self.unit in _TO_SI:
            factor, unit = _TO_SI[self.unit]
            return float(self.value) * factor, unit
        return float(self.value), self.unit


@dataclass
class Vehicle:
    """A set of parameters, read from a directory of TOML files."""

    name: str
    params: dict[str, Parameter] = field(default_factory=dict)
    directory: Path | None = None
    #: data files other than the .toml (e.g. a co-flow table), as text, when the vehicle was
    #: embedded in an FMU (``ftv build --vehicle``) rather than read from a directory
    files: dict[str, str] = field(default_factory=dict)

    def read_text(self, name: str) -> str:
        """A data file of the vehicle (e.g. ``coflow.table``'s CSV) as text."""
        if name in self.files:
            return self.files[name]
        if self.directory is None:
            raise VehicleDataError(f"vehicle {self.name!r} carries no data file {name!r}")
        path = Path(self.directory) / name
        try:
            return path.read_text(encoding="utf-8")
        except OSError as exc:
            raise VehicleDataError(f"vehicle {self.name!r}: cannot read {path}: {exc}") from None

    def __getitem__(self, name: str) -> Parameter:
        try:
            return self.params[name]
        except KeyError:
            where = f" in {self.directory}" if self.directory else ""
            raise VehicleDataError(
                f"vehicle {self.name!r} has no parameter {name!r}{where}; "
                f"add it to the discipline's .toml file"
            ) from None

    def __contains__(self, name: str) -> bool:
        return name in self.params

    def si(self, name: str) -> float:
        """The parameter's value in SI units (angles in rad)."""
        return self[name].si()[0]

    def value(self, name: str):
        """The parameter's value as written in the file (any type)."""
        return self[name].value

    def with_values(self, **overrides: float) -> Vehicle:
        """A copy with some values replaced; keys use ``__`` for the dot (``mass__m=50``)."""
        new = dict(self.params)
        for key, val in overrides.items():
            name = key.replace("__", ".")
            new[name] = replace(self[name], value=val, source="override")
        return Vehicle(self.name, new, self.directory, self.files)

    def set(self, name: str, value, source: str = "override") -> Vehicle:
        """A copy with the parameter ``name`` set to ``value`` (in the file's unit)."""
        new = dict(self.params)
        new[name] = replace(self[name], value=value, source=source)
        return Vehicle(self.name, new, self.directory, self.files)

    def section(self, prefix: str) -> dict[str, Parameter]:
        """All parameters whose dotted name starts with ``prefix + '.'``."""
        p = prefix + "."
        return {k[len(p) :]: v for k, v in self.params.items() if k.startswith(p)}


def _walk(table: dict, prefix: str, file: str, out: dict[str, Parameter]) -> None:
    for key, entry in table.items():
        if prefix == "" and key == "meta":
            continue
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(entry, dict) and "value" in entry:
            unknown = set(entry) - {"value", "unit", "source", "description"}
            if unknown:
                raise VehicleDataError(f"{file}: parameter {name!r} has unknown keys {unknown}")
            if not entry.get("source"):
                raise VehicleDataError(
                    f"{file}: parameter {name!r} has no 'source'; every number needs one "
                    f"(a seed table, or 'assumption: <reason>')"
                )
            out[name] = Parameter(
                name=name,
                value=entry["value"],
                unit=str(entry.get("unit", "1")),
                source=str(entry["source"]),
                description=str(entry.get("description", "")),
                file=file,
            )
        elif isinstance(entry, dict):
            _walk(entry, name, file, out)
        else:
            raise VehicleDataError(
                f"{file}: {name!r} must be a table {{ value = ..., unit = ..., source = ... }}"
            )


#: (name, {file name: text}) of a vehicle embedded in an FMU's component script by
#: ``ftv build --vehicle`` (see :func:`embed_default_vehicle`); None: the CTAT
_EMBEDDED: tuple[str, dict[str, str]] | None = None


def embed_default_vehicle(name: str, texts: dict[str, str] | None) -> None:
    """Make ``load_vehicle()`` (no directory) return the vehicle given as file texts.

    The component script of an FMU built for another vehicle starts with this call, so the
    vehicle's data travel inside the FMU (in its vendored copy of this module, which no
    other FMU shares). ``texts``: ``{"airframe.toml": "...", "coflow_table.csv": "..."}``;
    None restores the CTAT default.
    """
    global _EMBEDDED
    _EMBEDDED = None if texts is None else (name, dict(texts))


def vehicle_from_texts(name: str, texts: dict[str, str]) -> Vehicle:
    """A Vehicle from the texts of its data files (the ``*.toml`` parsed, others kept)."""
    params: dict[str, Parameter] = {}
    files = {}
    for fname in sorted(texts):
        if fname.endswith(".toml"):
            _read_toml_text(texts[fname], fname, params)
        else:
            files[fname] = texts[fname]
    meta = [tomllib.loads(texts[f]).get("meta", {}) for f in sorted(texts) if f.endswith(".toml")]
    for m in meta:
        name = m.get("vehicle", name)
    return Vehicle(name, params, None, files)


def _read_toml_text(text: str, fname: str, params: dict[str, Parameter]) -> None:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleDataError(f"{fname}: not valid TOML: {exc}") from None
    found: dict[str, Parameter] = {}
    _walk(data, "", fname, found)
    clash = set(found) & set(params)
    if clash:
        raise VehicleDataError(f"{fname}: parameters {sorted(clash)} defined twice")
    params.update(found)


#: the parsed TOML files of a vehicle directory, written beside them when an FMU is built
#: (:func:`write_parsed_snapshot`): an FMU's import reads JSON (C) instead of parsing TOML
#: (pure Python, ~6 ms a file here); each entry carries the SHA-256 of the text it was
#: parsed from and is used only for that exact text
PARSED_SNAPSHOT = "_parsed_toml.json"


def _read_snapshot(directory: Path) -> dict:
    try:
        text = (directory / PARSED_SNAPSHOT).read_text(encoding="utf-8")
    except OSError:
        return {}
    import json

    try:
        snap = json.loads(text)
    except ValueError:
        return {}
    return snap if isinstance(snap, dict) else {}


def _parse_toml(path: Path, text: str, snapshot: dict) -> dict:
    """``tomllib.loads(text)``, from the snapshot when it holds this file's exact text."""
    entry = snapshot.get(path.name)
    if isinstance(entry, dict) and "data" in entry:
        import hashlib

        if entry.get("sha256") == hashlib.sha256(text.encode("utf-8")).hexdigest():
            return entry["data"]
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleDataError(f"{path}: not valid TOML: {exc}") from None


def write_parsed_snapshot(directory: str | Path) -> Path | None:
    """Write :data:`PARSED_SNAPSHOT` of ``directory``'s parameter files (build time); None
    (and no file) if a file holds a value JSON cannot carry exactly (a TOML date)."""
    import hashlib
    import json

    directory = Path(directory)
    snap = {}
    for path in sorted(p for p in directory.glob("*.toml") if p.name != SYSTEM_FILE):
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text)
        try:
            exact = json.loads(json.dumps(data)) == data
        except (TypeError, ValueError):
            exact = False
        if not exact:
            return None
        snap[path.name] = {"sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
                           "data": data}  # fmt: skip
    out = directory / PARSED_SNAPSHOT
    out.write_text(json.dumps(snap, separators=(",", ":")), encoding="utf-8")
    return out


def load_vehicle(directory: str | Path | None = None) -> Vehicle:
    """Read every ``*.toml`` in ``directory`` (default: the CTAT data) into one Vehicle."""
    if directory is None and _EMBEDDED is not None:
        return vehicle_from_texts(*_EMBEDDED)
    directory = Path(directory) if directory is not None else CTAT_DIR
    if not directory.is_dir():
        raise VehicleDataError(f"vehicle data directory {directory} does not exist")
    params: dict[str, Parameter] = {}
    name = directory.name
    files = sorted(p for p in directory.glob("*.toml") if p.name != SYSTEM_FILE)
    if not files:
        raise VehicleDataError(f"no .toml parameter files in {directory}")
    snapshot = _read_snapshot(directory)
    for path in files:
        data = _parse_toml(path, path.read_text(encoding="utf-8"), snapshot)
        meta = data.get("meta", {})
        name = meta.get("vehicle", name)
        found: dict[str, Parameter] = {}
        _walk(data, "", path.name, found)
        clash = set(found) & set(params)
        if clash:
            raise VehicleDataError(f"{path.name}: parameters {sorted(clash)} defined twice")
        params.update(found)
    return Vehicle(name, params, directory)
