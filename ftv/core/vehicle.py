"""The vehicle as data: parameter files with a value, a unit and a source for every number.

A vehicle is a directory of TOML files (``ftv/data/ctat/`` for the CTAT), one per
discipline (``airframe.toml``, ``aero.toml``, ``engine.toml``, ``coflow.toml``, ...).
Each table entry is a parameter::

    [mass]
    m = { value = 46.0, unit = "kg", source = "seed Table 2", description = "take-off mass" }

and is addressed by its dotted name, ``"mass.m"``. Units are SI (angles in rad) unless
the entry says otherwise; ``Vehicle.si(name)`` converts them to SI. The core knows the units
of its own table (:data:`UNITS_TO_SI`: the FMUs' unit table, ``ftv.core.fmi.units``, and the
aerodynamic derivatives' 1/rad, 1/deg); a unit it does not know is refused when the file is
read, naming the file and line, unless the caller passes a ``convert`` function (the host
side does: ``ftv build`` converts any unit pint reads, before the build, so that the FMUs
carry SI values). The SSP parameter sets (.ssv) are generated from these same files, so the
vehicle has one source of truth.
"""

from __future__ import annotations

import math
import os
import re
import stat as _stat
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from .fmi.units import UNITS as _UNIT_TABLE

DATA_DIR = Path(__file__).resolve().parents[1] / "data"  # ftv/data: vendored into FMUs too
CTAT_DIR = DATA_DIR / "ctat"
#: the system composition beside the vehicle data (ftv.ssp.system), not parameters
SYSTEM_FILE = "system.toml"


def _si_name(exps: dict[str, int]) -> str:
    return next(u for u, (e, f, o) in _UNIT_TABLE.items() if e == exps and f == 1.0 and o == 0.0)


#: the units a vehicle file may use, as the physics core converts them: unit -> (factor,
#: offset, SI unit), SI = value * factor + offset (the FMUs' unit table, plus the 1/rad of
#: the aerodynamic derivatives); any other unit is refused, or converted by the caller's
#: ``convert`` (:func:`load_vehicle`)
UNITS_TO_SI: dict[str, tuple[float, float, str]] = {
    **{u: (f, o, _si_name(e)) for u, (e, f, o) in _UNIT_TABLE.items()},
    "1/rad": (1.0, 0.0, "1/rad"),
    "1/deg": (180.0 / math.pi, 0.0, "1/rad"),
}

#: a host-side unit converter: unit -> (SI unit, factor, offset), ValueError if it cannot
Converter = Callable[[str], tuple[str, float, float]]

#: a name that becomes a file name (the vehicle's ``<name>.ssp``): a plain name
_PLAIN_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,63}")
PLAIN_NAME_RULE = (
    "it becomes a file name: give a plain name of 1 to 64 letters, digits, '_', '-', '.' "
    "or '+', starting with a letter, a digit or '_', without '..' (no path separator, no "
    "leading dot or dash)"
)


def plain_name_problem(name: object) -> str | None:
    """Why ``name`` cannot be a file name of its own (None: it can); see PLAIN_NAME_RULE."""
    if not isinstance(name, str):
        return f"{name!r} is not a string"
    if not _PLAIN_NAME.fullmatch(name) or ".." in name:
        shown = name if len(name) <= 80 else name[:80] + "..."
        return f"{shown!r} is not a plain name; {PLAIN_NAME_RULE}"
    return None


#: the largest data file (e.g. a co-flow table) a vehicle may name: it travels in the FMUs
MAX_DATA_FILE_BYTES = 4 << 20
DATA_FILE_RULE = (
    "a file parameter names a regular file inside the vehicle's own folder (a relative "
    "path without '..'; a symbolic link must not lead out of the folder), of at most 4 MiB"
)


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
    #: the line of the file that holds it (0: not known)
    line: int = 0

    @property
    def where(self) -> str:
        """``file:line`` of the parameter (as far as known)."""
        return f"{self.file}:{self.line}" if self.file and self.line else self.file

    def si(self) -> tuple[float, str]:
        """Value and unit converted to SI (angles to rad); VehicleDataError for a unit that
        is not in :data:`UNITS_TO_SI` (it is never taken as SI)."""
        if not isinstance(self.value, int | float) or isinstance(self.value, bool):
            raise VehicleDataError(f"parameter {self.name!r} ({self.where}) is not a number")
        if self.unit not in UNITS_TO_SI:
            raise VehicleDataError(_unknown_unit(self.name, self.unit, self.where))
        factor, offset, unit = UNITS_TO_SI[self.unit]
        return float(self.value) * factor + offset, unit


def _unknown_unit(name: str, unit: str, where: str, why: str = "") -> str:
    return (
        f"{where}: parameter {name!r} has unit {unit!r}, which the physics core does not "
        f"convert{f' ({why})' if why else ''}; write it in one of "
        f"{', '.join(sorted(UNITS_TO_SI))} (ftv build converts any unit pint reads to SI)"
    )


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
        """A data file of the vehicle (e.g. ``coflow.table``'s CSV) as text: only a file
        inside the vehicle's own folder (:meth:`data_path`); errors never quote it."""
        if name in self.files:
            return self.files[name]
        if self.directory is None:
            raise VehicleDataError(f"vehicle {self.name!r} carries no data file {name!r}")
        users = [p for p in self.params.values() if p.value == name]
        what = f"{users[0].where}: parameter {users[0].name!r}" if users else "data file"
        path = self.data_path(name, f"vehicle {self.name!r}, {what}")
        try:
            return path.read_text(encoding="utf-8")
        except (OSError, UnicodeError) as exc:
            why = exc.strerror if isinstance(exc, OSError) else "not UTF-8 text"
            raise VehicleDataError(
                f"vehicle {self.name!r}, {what}: cannot read {path} ({why})"
            ) from None

    def data_path(self, name: object, what: str) -> Path:
        """The file a file parameter names, resolved; VehicleDataError (naming ``what``
        and the rule, :data:`DATA_FILE_RULE`) unless it is a regular file of at most
        :data:`MAX_DATA_FILE_BYTES` inside the vehicle's folder, links resolved."""
        if self.directory is None:
            raise VehicleDataError(f"{what}: vehicle {self.name!r} has no folder")
        shown = repr(name) if len(repr(name)) <= 200 else repr(name)[:200] + "..."
        if (
            not isinstance(name, str)
            or not name
            or "\0" in name
            or "\\" in name
            or os.path.isabs(name)
            or name.startswith("~")
            or ".." in Path(name).parts
        ):
            raise VehicleDataError(
                f"{what}: {shown} is not a relative path inside the folder; {DATA_FILE_RULE}"
            )
        base = Path(self.directory).resolve()
        path = (base / name).resolve()
        if not path.is_relative_to(base):
            raise VehicleDataError(
                f"{what}: {shown} leads out of the vehicle folder {base} (a link to {path}); "
                f"{DATA_FILE_RULE}"
            )
        try:
            st = path.stat()
        except OSError:
            raise VehicleDataError(f"{what}: {shown}: no such file in {base}") from None
        if not _stat.S_ISREG(st.st_mode):
            raise VehicleDataError(f"{what}: {shown} is not a regular file; {DATA_FILE_RULE}")
        if st.st_size > MAX_DATA_FILE_BYTES:
            raise VehicleDataError(
                f"{what}: {shown} holds {st.st_size} bytes, more than {MAX_DATA_FILE_BYTES}; "
                f"{DATA_FILE_RULE}"
            )
        return path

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


_TOML_KEY = re.compile(r'"((?:[^"\\]|\\.)*)"|\'([^\']*)\'|([A-Za-z0-9_-]+)')
#: (unambiguous, so linear: the spaces around the name are stripped afterwards; the lazy
#: name between two runs of spaces was quadratic in a long line of spaces)
_TOML_TABLE = re.compile(r"\s*\[([^\[\]]+)\]\s*(?:#.*)?")
_TOML_ASSIGN = re.compile(
    r"""^\s*((?:[A-Za-z0-9_-]+|"(?:[^"\\]|\\.)*"|'[^']*')"""
    r"""(?:\s*\.\s*(?:[A-Za-z0-9_-]+|"(?:[^"\\]|\\.)*"|'[^']*'))*)\s*="""
)


def _dotted(key: str) -> str:
    return ".".join(a or b or c for a, b, c in _TOML_KEY.findall(key))


def key_lines(text: str) -> dict[str, int]:
    """The line of each table header and ``key =`` of a TOML text, by dotted name (the
    first line that names it): where a message points to. A plain line scan (no TOML
    parse): good enough for the data files' layout, one entry a line."""
    out: dict[str, int] = {}
    table = ""
    for i, line in enumerate(text.splitlines(), start=1):
        m = _TOML_TABLE.fullmatch(line)
        if m:
            table = _dotted(m.group(1).strip())
            out.setdefault(table, i)
            continue
        m = _TOML_ASSIGN.match(line)
        if m:
            key = _dotted(m.group(1))
            out.setdefault(f"{table}.{key}" if table else key, i)
    return out


def _line_of(lines: dict[str, int], name: str) -> int:
    """The line of ``name``, else of the nearest table above it that has one (0: none)."""
    while name:
        if name in lines:
            return lines[name]
        name = name.rpartition(".")[0]
    return 0


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _numbers(v: object) -> bool:
    """A number, or a (nested) non-empty list of numbers."""
    if isinstance(v, list):
        return bool(v) and all(_numbers(x) for x in v)
    return _is_number(v)


def _scaled(v, factor: float, offset: float):
    if isinstance(v, list):
        return [_scaled(x, factor, offset) for x in v]
    return float(v) * factor + offset


def _to_core_unit(value, unit: str, name: str, where: str, convert: Converter | None):
    """(value, unit) with the unit one of :data:`UNITS_TO_SI`: as it is, or converted to
    SI by ``convert`` (a number or a list of numbers); VehicleDataError naming ``where``
    otherwise - a unit is never taken as SI because it is not known."""
    if unit in UNITS_TO_SI:
        return value, unit
    if not _numbers(value):
        raise VehicleDataError(
            f"{where}: parameter {name!r} has unit {unit!r} but its value is not a number "
            '(nor a list of numbers); give text and tables the unit "1"'
        )
    if convert is None:
        raise VehicleDataError(_unknown_unit(name, unit, where))
    try:
        si, factor, offset = convert(unit)
    except ValueError as exc:
        raise VehicleDataError(_unknown_unit(name, unit, where, str(exc))) from None
    if si not in UNITS_TO_SI or UNITS_TO_SI[si][:2] != (1.0, 0.0):
        raise VehicleDataError(_unknown_unit(name, unit, where, f"it converts to {si!r}"))
    return _scaled(value, factor, offset), si


def _walk(
    table: dict,
    prefix: str,
    file: str,
    out: dict[str, Parameter],
    lines: dict[str, int] | None = None,
    convert: Converter | None = None,
) -> None:
    lines = lines or {}
    for key, entry in table.items():
        if prefix == "" and key == "meta":
            continue
        name = f"{prefix}.{key}" if prefix else key
        line = _line_of(lines, name)
        where = f"{file}:{line}" if line else file
        if isinstance(entry, dict) and "value" in entry:
            unknown = set(entry) - {"value", "unit", "source", "description"}
            if unknown:
                raise VehicleDataError(f"{where}: parameter {name!r} has unknown keys {unknown}")
            if not entry.get("source"):
                raise VehicleDataError(
                    f"{where}: parameter {name!r} has no 'source'; every number needs one "
                    f"(a seed table, or 'assumption: <reason>')"
                )
            unit = entry.get("unit", "1")
            if not isinstance(unit, str):
                raise VehicleDataError(f"{where}: parameter {name!r}: unit {unit!r} is not text")
            value, unit = _to_core_unit(entry["value"], unit.strip(), name, where, convert)
            out[name] = Parameter(
                name=name,
                value=value,
                unit=unit,
                source=str(entry["source"]),
                description=str(entry.get("description", "")),
                file=file,
                line=line,
            )
        elif isinstance(entry, dict):
            _walk(entry, name, file, out, lines, convert)
        else:
            raise VehicleDataError(
                f"{where}: {name!r} must be a table {{ value = ..., unit = ..., source = ... }}"
            )


def _meta_name(meta: object, text: str, where: str, default: str) -> str:
    """The vehicle name of a file's ``[meta] vehicle`` (a plain name: it names the
    vehicle's .ssp), else ``default``; VehicleDataError at the file and line otherwise."""
    if not isinstance(meta, dict) or "vehicle" not in meta:
        return default
    problem = plain_name_problem(meta["vehicle"])
    if problem:
        line = _line_of(key_lines(text), "meta.vehicle")
        raise VehicleDataError(f"{where}{f':{line}' if line else ''}: [meta] vehicle: {problem}")
    return meta["vehicle"]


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
            name = _read_toml_text(texts[fname], fname, params, name)
        else:
            files[fname] = texts[fname]
    return Vehicle(name, params, None, files)


def _read_toml_text(text: str, fname: str, params: dict[str, Parameter], name: str) -> str:
    import tomllib  # (here: a process that reads no TOML, e.g. from snapshots, needs none)

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleDataError(f"{fname}: not valid TOML: {exc}") from None
    found: dict[str, Parameter] = {}
    _walk(data, "", fname, found, key_lines(text))
    clash = set(found) & set(params)
    if clash:
        raise VehicleDataError(f"{fname}: parameters {sorted(clash)} defined twice")
    params.update(found)
    return _meta_name(data.get("meta"), text, fname, name)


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


def _sha256(text: str) -> str:
    """The SHA-256 of ``text`` (UTF-8), hex: what the snapshot and :data:`_LOADED` key on."""
    import hashlib

    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _parse_toml(path: Path, text: str, digest: str, snapshot: dict, parsed=None) -> dict:
    """``tomllib.loads(text)`` (``digest``: its :func:`_sha256`), from the snapshot when it
    holds this file's exact text, else from ``parsed`` (a host's cache by content:
    ``get(text)`` -> the data or None, ``put(text, data)``; e.g.
    :class:`ftv.master.parsed_toml.ParsedToml`) when given."""
    entry = snapshot.get(path.name)
    if isinstance(entry, dict) and "data" in entry and entry.get("sha256") == digest:
        return entry["data"]
    if parsed is not None:
        got = parsed.get(text)
        if isinstance(got, dict):
            return got
    import tomllib

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleDataError(f"{path}: not valid TOML: {exc}") from None
    if parsed is not None:
        parsed.put(text, data)
    return data


def write_parsed_snapshot(directory: str | Path) -> Path | None:
    """Write :data:`PARSED_SNAPSHOT` of ``directory``'s parameter files (build time); None
    (and no file) if a file holds a value JSON cannot carry exactly (a TOML date)."""
    import json
    import tomllib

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
        snap[path.name] = {"sha256": _sha256(text), "data": data}
    out = directory / PARSED_SNAPSHOT
    out.write_text(json.dumps(snap, separators=(",", ":")), encoding="utf-8")
    return out


#: :func:`load_vehicle`'s results in this process, by the folder and each parameter
#: file's name and SHA-256 (the texts it read): the FMUs of a system, whose shared core
#: reads the same data folder, parse and check it once (each gets its own ``params`` dict)
_LOADED: dict[tuple, Vehicle] = {}


def _read_texts(base: Path, files: list[Path]) -> list[str]:
    """The parameter files' texts (refused: a link out of the folder ``base``, resolved,
    not UTF-8; a file that is no link lies in its folder)."""
    texts = []
    for path in files:
        if path.is_symlink() and not path.resolve().is_relative_to(base):
            raise VehicleDataError(
                f"{path}: a symbolic link that leads out of the vehicle folder {base}; "
                "the parameter files must lie inside it"
            )
        try:
            texts.append(path.read_text(encoding="utf-8"))
        except UnicodeError:
            raise VehicleDataError(f"{path}: not UTF-8 text; save it as UTF-8") from None
    return texts


def load_vehicle(
    directory: str | Path | None = None, convert: Converter | None = None, parsed=None
) -> Vehicle:
    """Read every ``*.toml`` in ``directory`` (default: the CTAT data) into one Vehicle
    (``parsed``: a cache of parsed texts by content, :func:`_parse_toml`).

    A unit that is not in :data:`UNITS_TO_SI` is refused (VehicleDataError naming the file
    and line) unless ``convert`` (unit -> (SI unit, factor, offset), ValueError if it
    cannot) converts it: the parameter then holds the SI value and unit. ``[meta] vehicle``
    must be a plain name (:data:`PLAIN_NAME_RULE`)."""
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
    base = directory.resolve()
    texts = _read_texts(base, files)
    digests = [_sha256(t) for t in texts]  # (each text hashed once: key and snapshot)
    key = (str(base), *zip([p.name for p in files], digests)) if convert is None else None
    if key is not None and key in _LOADED:  # the same texts as this process read
        done = _LOADED[key]
        return Vehicle(done.name, dict(done.params), directory)
    snapshot = _read_snapshot(directory)
    for path, text, digest in zip(files, texts, digests, strict=True):
        data = _parse_toml(path, text, digest, snapshot, parsed)
        name = _meta_name(data.get("meta"), text, str(path), name)
        found: dict[str, Parameter] = {}
        _walk(data, "", path.name, found, key_lines(text), convert)
        clash = set(found) & set(params)
        if clash:
            raise VehicleDataError(f"{path.name}: parameters {sorted(clash)} defined twice")
        params.update(found)
    if key is not None:
        _LOADED[key] = Vehicle(name, dict(params), directory)
    return Vehicle(name, params, directory)
