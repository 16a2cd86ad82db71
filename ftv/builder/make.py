"""``ftv build`` and ``ftv build-component``: FMUs of your own vehicle and components.

``ftv build [--vehicle DIR] [--only NAME ...] --out DIR`` builds the component FMUs of a
vehicle described by a data folder with the layout of ``ftv/data/ctat/`` (TOML files,
value/unit/source per number, plus the data files they name, e.g. a co-flow table) into
``DIR/fmus/`` and the SSP system into ``DIR/ssp/`` (unpacked) and ``DIR/ssp/<vehicle>.ssp``.
The SSP starts at the trimmed 288 km/h cruise of the vehicle (``--no-trim``: untrimmed).
With no ``--vehicle``: the CTAT (what ``python build_fmus.py`` builds in the repository).

An FMU built for another vehicle carries that vehicle's data inside it: the build puts a
copy of the data files at the top of each component's script
(:func:`ftv.core.vehicle.embed_default_vehicle`), so the FMU's own copy of the physics core reads
them instead of the CTAT's. Every FMU built (the CTAT's too) also carries the vehicle's
record as data, ``resources/ftv-vehicle-record.json`` (:mod:`ftv.trim.jet_record`): what
a host reads to know the vehicle (the trim report's secondary-jet figure).

``ftv build-component FILE.py:CLASS --slot SLOT --out FILE.fmu`` builds a user's subclass of
a slot's base class (:mod:`ftv.core.slots`) into an FMU, checks it against the slot's contract
(:mod:`ftv.builder.conformance`) and keeps it only if it fits.
"""

from __future__ import annotations

import hashlib
import importlib.util
import math
import os
import re
import shutil
import sys
import tempfile
import time
import tomllib
from pathlib import Path

from ..core import vehicle as _vehicle_mod
from ..core.vehicle import (
    CTAT_DIR,
    SYSTEM_FILE,
    UNITS_TO_SI,
    Vehicle,
    VehicleDataError,
    load_vehicle,
    plain_name_problem,
)
from ..resources import source_path
from ..ssp.system import SYSTEM
from . import cruise

#: the component scripts: the checkout's components/, or the copy a wheel carries
COMPONENTS_DIR = source_path("components")

#: (component script in components/, class name = FMU model name) of the system's FMUs
FMUS: list[tuple[str, str]] = [(script, model) for model, script in SYSTEM.models.items()]


_BUILD_OUTPUTS = {"fmus", "ssp"}


class BuildError(ValueError):
    """A build cannot be done (the message names the file and the fix)."""


class CruiseNotTrimmed(BuildError):
    """The built system's cruise does not trim (exit code 3, as an infeasible trim)."""


# ------------------------------------------------------------------ vehicle data
def _convert_unit(unit: str) -> tuple[str, float, float]:
    """The host's unit converter for :func:`ftv.core.vehicle.load_vehicle`: any unit pint
    reads, in a dimension of the FMUs' unit table, to (SI unit, factor, offset)."""
    from .. import units

    try:
        si = units.si_unit(unit)
        offset = units.to_si(0.0, unit)
        factor = units.to_si(1.0, unit) - offset
    except units.UnitError as exc:
        raise ValueError(str(exc)) from None
    if not (math.isfinite(factor) and math.isfinite(offset) and factor != 0.0):
        raise ValueError(f"{unit!r} does not convert to a finite, non-zero factor")
    return si, factor, offset


def _check_dimensions(vehicle: Vehicle, directory: Path) -> None:
    """Each number of a vehicle in the dimension of the CTAT's parameter of that name (the
    reference data: ``m = 2 furlong/fortnight`` is a speed, not a mass)."""
    ref = load_vehicle(CTAT_DIR)
    for name, p in vehicle.params.items():
        r = ref.params.get(name)
        if r is None or r.unit not in UNITS_TO_SI or p.unit not in UNITS_TO_SI:
            continue
        if isinstance(p.value, str) or isinstance(r.value, str):
            continue
        got, want = UNITS_TO_SI[p.unit][2], UNITS_TO_SI[r.unit][2]
        if got != want:
            raise BuildError(
                f"{directory / p.where}: parameter {name!r} is in {got} (SI of the unit written), "
                f"but {name} is a quantity in {want} (the CTAT's data: {r.unit!r}); write it "
                f"in a unit of {want}"
            )


def load_build_vehicle(directory: str | Path) -> Vehicle:
    """A user's vehicle as ``ftv build`` reads it: every unit the physics core does not know
    converted to SI (pint), or refused naming the file and line; each number in the
    dimension of the CTAT's parameter of the same name; the name a plain file name."""
    directory = Path(directory)
    try:
        vehicle = load_vehicle(directory, convert=_convert_unit)
    except VehicleDataError as exc:
        raise BuildError(f"--vehicle {directory}: {exc}") from None
    problem = plain_name_problem(vehicle.name)
    if problem:
        raise BuildError(
            f"--vehicle {directory}: the vehicle name (its folder's name, no [meta] vehicle "
            f'in its .toml files) {problem}; set [meta] vehicle = "NAME" in airframe.toml'
        )
    _check_dimensions(vehicle, directory)
    return vehicle


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _toml_str(text: str) -> str:
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ch < " " or ch == "\x7f":
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if v != v else ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x, where) for x in v) + "]"
    if isinstance(v, dict):
        return (
            "{ "
            + ", ".join(f"{_toml_key(k)} = {_toml_value(x, where)}" for k, x in v.items())
            + " }"
        )
    raise BuildError(f"{where}: a value of type {type(v).__name__} cannot be converted; write "
                     "its units in SI (then the file is embedded as it is)")  # fmt: skip


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else _toml_str(key)


def toml_text(data: dict, where: str = "TOML") -> str:
    """``data`` (as ``tomllib`` reads a vehicle file) written as TOML: tables as headers,
    parameters (tables with a ``value``) inline, one a line; ``tomllib.loads`` reads back
    ``data``."""
    lines: list[str] = []

    def table(d: dict, path: list[str]) -> None:
        leaves = [(k, v) for k, v in d.items() if not (isinstance(v, dict) and "value" not in v)]
        subs = [(k, v) for k, v in d.items() if isinstance(v, dict) and "value" not in v]
        if path and (leaves or not subs):
            lines.append(f"\n[{'.'.join(_toml_key(k) for k in path)}]")
        for k, v in leaves:
            lines.append(f"{_toml_key(k)} = {_toml_value(v, where)}")
        for k, v in subs:
            table(v, [*path, k])

    table(data, [])
    return "\n".join(lines).lstrip("\n") + "\n"


def _in_core_units(path: Path, vehicle: Vehicle) -> str:
    """The text of the vehicle file ``path``, with every number whose unit the physics core
    does not know replaced by its SI value from ``vehicle`` (as converted on loading): the
    FMU's core reads it as it is. Unchanged (the same bytes) when nothing was converted."""
    text = path.read_text(encoding="utf-8")
    data = tomllib.loads(text)
    changed = False

    def walk(d: dict, prefix: str) -> None:
        nonlocal changed
        for k, entry in d.items():
            if not isinstance(entry, dict) or (prefix == "" and k == "meta"):
                continue
            name = f"{prefix}.{k}" if prefix else k
            if "value" not in entry:
                walk(entry, name)
                continue
            p = vehicle.params[name]
            unit = str(entry.get("unit", "1")).strip()
            if p.unit != unit:
                entry["source"] = (
                    f"{entry['source']} [ftv build: converted from {entry['value']!r} {unit}]"
                )
                entry["value"], entry["unit"] = p.value, p.unit
                changed = True

    walk(data, "")
    if not changed:
        return text
    out = (
        f"# {path.name} of vehicle {vehicle.name!r}, its units converted to SI by ftv build\n"
        + toml_text(data, str(path))
    )
    if tomllib.loads(out) != data:  # pragma: no cover - the writer's own check
        raise BuildError(f"{path}: cannot write its converted values back as TOML")
    return out


def _names_a_file(directory: Path, value: str) -> bool:
    """Whether a text parameter names a file: a path (separator, '..', absolute, '~'), or
    the name of something in the vehicle's folder."""
    if "\0" in value or "/" in value or "\\" in value or os.path.isabs(value):
        return True
    if value.startswith("~") or ".." in Path(value).parts:
        return True
    return os.path.lexists(directory / value)


def vehicle_texts(directory: str | Path, vehicle: Vehicle | None = None) -> dict[str, str]:
    """The vehicle's data files (``*.toml``, in the units the physics core knows, and the
    files their text parameters name, e.g. a CSV) as text, to embed in its FMUs.

    A text parameter that names a file may name only a regular file inside the vehicle's
    own folder (links resolved; :data:`ftv.core.vehicle.DATA_FILE_RULE`): anything else is
    refused naming the parameter, and no error quotes a data file's content."""
    directory = Path(directory)
    vehicle = vehicle or load_build_vehicle(directory)
    texts = {
        p.name: _in_core_units(p, vehicle)
        for p in sorted(directory.glob("*.toml"))
        if p.name != SYSTEM_FILE  # the composition, not vehicle data
    }
    for p in vehicle.params.values():
        if not isinstance(p.value, str) or not _names_a_file(directory, p.value):
            continue
        what = f"--vehicle {directory}: {directory / p.where}: parameter {p.name!r}"
        try:
            path = vehicle.data_path(p.value, what)
        except VehicleDataError as exc:
            raise BuildError(str(exc)) from None
        try:
            texts[p.value] = path.read_text(encoding="utf-8")
        except (OSError, UnicodeError) as exc:
            why = exc.strerror if isinstance(exc, OSError) else "not UTF-8 text"
            raise BuildError(f"{what}: cannot read {path} ({why})") from None
    return texts


# ------------------------------------------------------------------ vehicle FMUs
def _is_ctat(vehicle_dir: Path | None) -> bool:
    return vehicle_dir is None or Path(vehicle_dir).resolve() == CTAT_DIR.resolve()


def _embedded_script(script: Path, name: str, texts: dict[str, str], where: Path) -> Path:
    """``script`` with the vehicle's data embedded at its top, written into ``where``."""
    source = script.read_text(encoding="utf-8")
    if "from __future__" in source:
        raise BuildError(f"{script}: a component script for ftv build must not use __future__")
    header = (
        f"# ftv build: the data of vehicle {name!r} embedded (generated; do not edit)\n"
        "from ftv.core.vehicle import embed_default_vehicle as _ftv_embed_vehicle\n\n"
        f"_ftv_embed_vehicle({name!r}, {texts!r})\n"
        f"# ---- component script {script.name} ----\n"
    )
    out = where / script.name
    out.write_text(header + source, encoding="utf-8")
    return out


#: ``--fmi`` of ``ftv build``, ``build_fmus.py`` and ``ftv build-component``: the FMI
#: standards built (each component's FMI 2.0 edition into ``fmus/``, its FMI 3.0 edition
#: into ``fmus/fmi3/``: one declaration, two standards)
FMI_CHOICES = {"2": ("2.0",), "3": ("3.0",), "both": ("2.0", "3.0")}


def fmi_standards(choice: str) -> tuple[str, ...]:
    """The standards of an ``--fmi`` choice ("2", "3" or "both")."""
    if choice not in FMI_CHOICES:
        raise BuildError(f"--fmi {choice!r}: choose 2, 3 or both")
    return FMI_CHOICES[choice]


def build_fmus(
    dest: str | Path,
    vehicle_dir: str | Path | None = None,
    only: list[str] | None = None,
    verbose: bool = True,
    standards: tuple[str, ...] = FMI_CHOICES["both"],
) -> list[Path]:
    """Build the system's FMUs (or the models in ``only``) for a vehicle into ``dest``: the
    FMI 2.0 editions into ``dest``, the FMI 3.0 ones into ``dest/fmi3`` (``standards``);
    returns the paths, the FMI 2.0 editions first."""
    from ..core.aero.cache import warm
    from ..fmi.build import build_fmu  # here: the other commands never load the FMU builder
    from ..fmi.edition import edition
    from ..trim.jet_record import write_record

    dest = Path(dest)
    known = [cls for _, cls in FMUS]
    for n in only or []:
        if n not in known:
            raise BuildError(f"--only {n}: no such FMU; choose from {', '.join(known)}")
    todo = [(s, c) for s, c in FMUS if not only or c in only]
    ctat = _is_ctat(vehicle_dir)
    vehicle = load_vehicle() if ctat else load_build_vehicle(vehicle_dir)
    warm(vehicle)  # the derived aerodynamic data travel inside the FMUs
    from ..core.propulsion import cycle

    cycle.warm_tables(cycle.CycleDesign.from_vehicle(vehicle))  # so do the cycle tables
    texts = None if ctat else vehicle_texts(vehicle_dir, vehicle)
    editions = [edition(s) for s in standards]
    out: dict[str, list[Path]] = {ed.standard: [] for ed in editions}
    saved = _vehicle_mod._EMBEDDED
    with tempfile.TemporaryDirectory(prefix="ftv_build_") as tmp:
        record = [write_record(vehicle, tmp)]  # the vehicle's record, in every FMU
        try:
            for script, cls in todo:
                src = COMPONENTS_DIR / script
                if texts is not None:
                    sub = Path(tmp) / cls
                    sub.mkdir()
                    src = _embedded_script(src, vehicle.name, texts, sub)
                for ed in editions:
                    t0 = time.perf_counter()
                    where = dest / ed.subdir if ed.subdir else dest
                    path = build_fmu(src, where, record, model_name=cls, class_name=cls,
                                     standard=ed.standard)  # fmt: skip
                    if verbose:
                        shown = f"{ed.subdir}/{path.name}" if ed.subdir else path.name
                        print(f"  built {shown} ({time.perf_counter() - t0:.2f} s)")
                    out[ed.standard].append(path)
        finally:
            _vehicle_mod._EMBEDDED = saved  # the build imported the scripts in this process
    return [p for paths in out.values() for p in paths]


def cruise_trim(ssp_dir: str | Path, name: str) -> tuple[dict, dict]:
    """Trim the default system in ``ssp_dir`` (of the vehicle ``name``) at the case-study
    cruise (:mod:`.cruise`)."""

    def refuse(why: str) -> BuildError:
        return CruiseNotTrimmed(
            f"the {cruise.cruise_label()} cruise of vehicle {name!r} does not trim ({why}); "
            "fix the vehicle's data, or build with --no-trim for an untrimmed SSP"
        )

    return cruise.cruise_trim(ssp_dir, refuse=refuse)


def write_system(
    fmu_dir: str | Path,
    ssp_dir: str | Path,
    vehicle_dir: str | Path | None = None,
    trim: bool = True,
    ssp_file: str | Path | None = None,
) -> Path:
    """Write the SSP of the FMUs in ``fmu_dir`` into ``ssp_dir`` and pack it; return the .ssp.

    With ``trim``, the Controls and initial-state parameter sets are the trimmed cruise of
    the system (trimmed on its FMUs, in an untrimmed copy written to a temporary folder:
    a cruise that does not trim leaves ``ssp_dir`` as it was), else the untrimmed defaults.
    """
    from ..ssp.archive import pack_ssp
    from ..ssp.write import write_ssp_directory

    fmu_dir, ssp_dir = Path(fmu_dir), Path(ssp_dir)
    vehicle = load_vehicle() if _is_ctat(vehicle_dir) else load_build_vehicle(vehicle_dir)
    ssp_file = Path(ssp_file) if ssp_file else ssp_dir / f"{_plain(vehicle.name)}.ssp"
    controls, state = None, cruise.untrimmed_start()
    if trim:
        with tempfile.TemporaryDirectory(prefix="ftv-trim-") as tmp:
            untrimmed = Path(tmp) / "ssp"
            write_ssp_directory(fmu_dir, untrimmed, vehicle=vehicle, initial_state=state,
                                copy_fmus=True)  # fmt: skip
            controls, state = cruise_trim(untrimmed, vehicle.name)
    write_ssp_directory(fmu_dir, ssp_dir, vehicle=vehicle, controls=controls,
                        initial_state=state, copy_fmus=True)  # fmt: skip
    # packed beside the target, then renamed over it: a link at ssp_file is replaced, not
    # written through (pack_ssp writes <file>.part where it is told)
    ssp_file.parent.mkdir(parents=True, exist_ok=True)
    part = Path(tempfile.mkdtemp(prefix=".ftv-pack-", dir=ssp_file.parent))
    try:
        os.replace(pack_ssp(ssp_dir, part / ssp_file.name), ssp_file)
    finally:
        shutil.rmtree(part, ignore_errors=True)
    return ssp_file


def _plain(name: str) -> str:
    problem = plain_name_problem(name)
    if problem:
        raise BuildError(f"vehicle name: {problem}")
    return name


def _inside(out: Path, path: Path, what: str) -> Path:
    """``path`` if it lies inside ``out`` (its folder resolved, itself not a link)."""
    root = out.resolve()
    if path.is_symlink() or not path.parent.resolve().is_relative_to(root):
        raise BuildError(
            f"{what} {path}: does not lie inside --out {out} (or is a symbolic link); "
            "refused: give a plain vehicle name and an --out without links in it"
        )
    return path


def _check_out(out: Path) -> None:
    """Refuse an output folder that holds anything but an earlier build (user files)."""
    if out.exists() and not out.is_dir():
        raise BuildError(f"--out {out}: is a file; give a directory")
    if out.is_dir():
        other = sorted(p.name for p in out.iterdir() if p.name not in _BUILD_OUTPUTS)
        if other:
            raise BuildError(
                f"--out {out}: holds files other than a build's fmus/ and ssp/ "
                f"({', '.join(other[:5])}{', ...' if len(other) > 5 else ''}); "
                "give a new or empty directory"
            )


def _refuse_links(out: Path) -> None:
    """Refuse an earlier build in ``out`` that holds a symbolic link (a build writes none):
    the new build would write where it points."""
    for sub in sorted(_BUILD_OUTPUTS):
        top = out / sub
        found = [top] if top.is_symlink() else []
        if top.is_dir() and not found:
            for folder, dirs, files in os.walk(top):
                found += [Path(folder, n) for n in (*dirs, *files) if Path(folder, n).is_symlink()]
        if found:
            raise BuildError(
                f"--out {out}: {found[0]} is a symbolic link; refused (the build would write "
                "where it points): remove it, or give a new directory"
            )


def build(
    out: str | Path,
    vehicle_dir: str | Path | None = None,
    only: list[str] | None = None,
    trim: bool = True,
    verbose: bool = True,
    check_out: bool = True,
    standards: tuple[str, ...] = FMI_CHOICES["both"],
) -> dict:
    """Build a vehicle's FMUs into ``out/fmus`` (FMI 3.0 editions: ``out/fmus/fmi3``) and,
    unless ``only``, its SSP into ``out/ssp`` (it needs the FMI 2.0 editions).

    Returns ``{"fmus": [FMI 2.0 paths], "fmus3": [FMI 3.0 paths], "ssp": path or None,
    "vehicle": name}``. ``out`` must be new, empty, or an earlier build (its FMUs and SSP
    files are replaced).
    """
    out = Path(out)
    if check_out:
        _check_out(out)
    if vehicle_dir is not None and not Path(vehicle_dir).is_dir():
        raise BuildError(f"--vehicle {vehicle_dir}: no such directory (a folder of .toml files)")
    ctat = _is_ctat(vehicle_dir)
    name = _plain((load_vehicle() if ctat else load_build_vehicle(vehicle_dir)).name)
    _refuse_links(out)
    ssp_file = _inside(out, out / "ssp" / f"{name}.ssp", "the SSP")
    if verbose:
        eds = " and ".join(f"FMI {s}" for s in standards)
        print(
            f"building {len(only) if only else len(FMUS)} FMUs of {name} ({eds}) into "
            f"{out / 'fmus'}/"
        )
    built = [
        _inside(out, p, "the FMU")
        for p in build_fmus(out / "fmus", vehicle_dir, only, verbose, standards)
    ]
    fmus = [p for p in built if p.parent == out / "fmus"]
    fmus3 = [p for p in built if p.parent != out / "fmus"]
    ssp = None
    if not only and "2.0" not in standards:
        if verbose:
            print("  --fmi 3: no SSP written (it is written from the FMI 2.0 editions)")
    elif not only:
        ssp = write_system(out / "fmus", out / "ssp", vehicle_dir, trim=trim, ssp_file=ssp_file)
        if verbose:
            print(f"  packed {ssp}" + ("" if trim else " (untrimmed controls)"))
    elif verbose:
        print("  --only: no SSP written (it needs every FMU)")
    return {"fmus": fmus, "fmus3": fmus3, "ssp": ssp, "vehicle": name}


# ------------------------------------------------------------------ user components
def _import_user(path: Path, class_name: str):
    """Import the user's file (this ftv importable); return (class, data files it read)."""
    from ..core import slots

    digest = hashlib.sha256(str(path).encode()).hexdigest()[:8]
    modname = f"_ftvuser_{path.stem}_{digest}"
    spec = importlib.util.spec_from_file_location(modname, path)
    if spec is None:
        raise BuildError(f"{path}: not a Python file")
    module = importlib.util.module_from_spec(spec)
    saved_log, saved_data = slots._READ_LOG, slots._EMBEDDED_DATA
    slots._READ_LOG, slots._EMBEDDED_DATA = [], None
    sys.modules[modname] = module
    try:
        spec.loader.exec_module(module)
        read = list(slots._READ_LOG)
    except Exception as exc:
        raise BuildError(f"importing {path} failed: {type(exc).__name__}: {exc}") from exc
    finally:
        slots._READ_LOG, slots._EMBEDDED_DATA = saved_log, saved_data
        sys.modules.pop(modname, None)
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type):
        found = [n for n, v in vars(module).items() if isinstance(v, type)]
        raise BuildError(f"{path} defines no class {class_name!r} (classes: {', '.join(found)})")
    return cls, read


def build_component(
    spec: str,
    slot: str,
    out: str | Path,
    model_name: str | None = None,
    force: bool = False,
    standards: tuple[str, ...] = FMI_CHOICES["2"],
):
    """Build ``FILE.py:CLASS`` (a subclass of the slot's base class) into the FMU ``out``
    (``standards``: its FMI 2.0 edition into ``out``, the FMI 3.0 one into ``out``, or,
    with both, into ``fmi3/<out's name>`` beside it; ``report.written`` lists them).

    Before the build the class is instantiated once, outside any FMU (its data are read and
    checked then: a co-flow table's units, monotonicity and dead zone); after it, the FMU
    is checked against the slot (:func:`ftv.builder.conformance.check_component`) and removed if
    it does not fit. Returns the :class:`~ftv.builder.conformance.CheckReport`.
    """
    from ..core import slots
    from .conformance import check_component

    if slot not in slots.CONTRACTS:
        raise BuildError(f"--slot {slot!r}: choose from {', '.join(slots.CONTRACTS)}")
    if ":" not in spec:
        raise BuildError(f"{spec!r}: write it as FILE.py:CLASS (e.g. my_map.py:MyMap)")
    file, class_name = spec.rsplit(":", 1)
    path = Path(file).resolve()
    out = Path(out)
    if not path.is_file():
        raise BuildError(f"{file}: no such file")
    if out.suffix != ".fmu":
        raise BuildError(f"--out {out}: give a file name ending in .fmu")
    targets = _component_targets(out, standards, force, model_name)
    cls, data_files = _import_user(path, class_name)
    base = slots.BASE_CLASSES[slot]
    if not issubclass(cls, base):
        other = [s for s, b in slots.BASE_CLASSES.items() if issubclass(cls, b)]
        hint = f" (it is a {other[0]} component)" if other else ""
        raise BuildError(
            f"{spec}: {class_name} is not a subclass of {base.__module__}.{base.__name__}, the "
            f"base class of slot {slot!r}{hint}"
        )
    # the pre-build check: one instance, outside any FMU (data read and validated here)
    try:
        cls(instance_name="pre-build-check", resources=str(path.parent))
    except Exception as exc:
        cause = exc.__cause__ or exc
        raise BuildError(f"{spec}: {type(cause).__name__}: {cause}") from None
    name = model_name or cls.__name__
    texts = {n: (path.parent / n).read_text(encoding="utf-8") for n in dict.fromkeys(data_files)}
    with tempfile.TemporaryDirectory(prefix="ftv_component_") as tmp:
        tmp = Path(tmp)
        src = path.read_text(encoding="utf-8")
        if "from __future__" in src:
            raise BuildError(f"{file}: a component file for ftv build-component must not use "
                             "`from __future__` imports")  # fmt: skip
        script = tmp / "src" / path.name
        script.parent.mkdir()
        script.write_text(
            "# ftv build-component: data files embedded (generated; do not edit)\n"
            "from ftv.core.slots import _embed_data as _ftv_embed_data\n\n"
            f"_ftv_embed_data({texts!r})\n# ---- {path.name} ----\n" + src,
            encoding="utf-8",
        )
        try:
            built = _editions(script, tmp, name, class_name, standards)
        finally:
            slots._EMBEDDED_DATA = None
        report = check_component(built["2.0"], slot)
        if not report.fits:
            raise BuildError(
                f"{spec}: the FMU built does not fit slot {slot!r}; not written:\n"
                + report.format(only_problems=True)
            )
        for std, target in targets.items():
            _write_atomically(built[std], target, force)
    report.fmu = str(out)
    report.written = [str(p) for p in targets.values()]
    return report


def _component_targets(out: Path, standards, force: bool, model_name: str | None) -> dict:
    """Where each edition of a user's component goes (by standard): ``out``, or with both
    standards the FMI 3.0 edition in ``fmi3/`` beside it; each refused if it exists
    (without ``force``) or is a link, and a ``model_name`` that cannot name files."""
    targets = {s: out for s in standards}
    if len(standards) > 1:
        targets["3.0"] = out.parent / "fmi3" / out.name
    for target in targets.values():
        _check_component_out(target, force)
    if model_name is not None and not (
        model_name.isidentifier() and model_name.isascii() and len(model_name) <= 64
    ):
        shown = model_name if len(model_name) <= 80 else model_name[:80] + "..."
        raise BuildError(
            f"--model-name {shown!r}: give a C identifier of at most 64 characters (it names "
            "the FMU's files), e.g. MyMap"
        )
    return targets


def _editions(script: Path, tmp: Path, name: str, class_name: str, standards) -> dict:
    """Build ``script``'s FMUs into ``tmp``, by standard: the FMI 2.0 edition always (the
    slot check runs on it), and each of ``standards``."""
    from ..fmi.build import build_fmu

    return {
        std: build_fmu(script, tmp / std, model_name=name, class_name=class_name, standard=std)
        for std in ("2.0", *(s for s in standards if s != "2.0"))
    }


def _check_component_out(out: Path, force: bool) -> None:
    """Refuse an --out that is a symbolic link (existing or dangling; even with --force: the
    FMU would go where it points), that is not a regular file, or that exists (no --force)."""
    if out.is_symlink():
        raise BuildError(
            f"--out {out}: is a symbolic link (to {os.readlink(out)}); refused even with "
            "--force (the FMU would be written where it points): give the path of the file "
            "itself, or remove the link first"
        )
    if out.exists() and not out.is_file():
        raise BuildError(f"--out {out}: exists and is not a regular file; give a new file name")
    if out.exists() and not force:
        raise BuildError(f"--out {out}: exists; remove it or pass --force to replace it")


def _write_atomically(src: Path, out: Path, force: bool) -> None:
    """Copy ``src`` to ``out``: into a new file beside it (O_EXCL, no link followed), then
    renamed over it - a link planted at ``out`` meanwhile is replaced, never written through."""
    out.parent.mkdir(parents=True, exist_ok=True)
    _check_component_out(out, force)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".part", dir=out.parent)
    try:
        with os.fdopen(fd, "wb") as dst, open(src, "rb") as f:
            shutil.copyfileobj(f, dst)
            dst.flush()
            os.fsync(dst.fileno())
        os.chmod(tmp, 0o644 & ~_umask())
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


# ------------------------------------------------------------------ command line
def register(subparsers) -> None:
    """Add ``build`` and ``build-component`` to the ``ftv`` command's subparsers."""
    b = subparsers.add_parser("build", help="build the FMUs and the SSP of a vehicle")
    b.add_argument(
        "--vehicle",
        default=None,
        metavar="DIR",
        help="vehicle data folder (layout of ftv/data/ctat/; default the CTAT)",
    )
    b.add_argument(
        "--only",
        nargs="+",
        default=None,
        metavar="NAME",
        help="build only these FMUs (model names, e.g. Airframe); no SSP",
    )
    b.add_argument("--out", required=True, metavar="DIR", help="output directory")
    b.add_argument("--no-trim", action="store_true", help="SSP with untrimmed controls")
    b.add_argument(
        "--fmi",
        choices=tuple(FMI_CHOICES),
        default="both",
        help="FMI standard of the FMUs: 2 (fmus/), 3 (fmus/fmi3/) or both (default)",
    )
    b.set_defaults(handler=cmd_build)

    c = subparsers.add_parser(
        "build-component",
        help="build your own component (subclass of a slot's base class); runs your file",
        description=(
            "Build FILE.py:CLASS into an FMU and keep it only if it fits the slot. This "
            "imports FILE.py and runs it in this process, with your permissions: its module "
            "code runs at import, and the build instantiates CLASS and calls its methods "
            "(the pre-build check, the feed-through probe and the slot check call them many "
            "times). Build only files you trust, as you would run them with python."
        ),
    )
    c.add_argument(
        "spec", metavar="FILE.py:CLASS", help="your file (imported and run: trust it) and class"
    )
    c.add_argument("--slot", required=True, help="coflow_map, bleed_penalty or engine")
    c.add_argument("--out", required=True, metavar="FILE.fmu", help="the FMU to write")
    c.add_argument("--model-name", default=None, help="FMU model name (default: the class)")
    c.add_argument("--force", action="store_true", help="replace an existing --out file")
    c.add_argument(
        "--fmi",
        choices=tuple(FMI_CHOICES),
        default="2",
        help="FMI standard: 2 (default), 3, or both (the FMI 3.0 edition then goes to "
        "fmi3/<FILE>.fmu beside --out); the slot check runs on the FMI 2.0 edition",
    )
    c.set_defaults(handler=cmd_build_component)  # fmt: skip


def cmd_build(args) -> int:
    from ..fmi.build import FmuBuildError

    try:
        build(
            args.out,
            args.vehicle,
            args.only,
            trim=not args.no_trim,
            standards=fmi_standards(args.fmi),
        )
    except FmuBuildError as exc:
        print(f"ftv build: FAILED: {exc}", file=sys.stderr)
        return 1
    except CruiseNotTrimmed as exc:
        from ..runctl import EXIT_INFEASIBLE

        print(f"ftv: error: {exc}", file=sys.stderr)
        return EXIT_INFEASIBLE
    return 0


def cmd_build_component(args) -> int:
    from ..fmi.build import FmuBuildError

    try:
        report = build_component(
            args.spec, args.slot, args.out, args.model_name, args.force, fmi_standards(args.fmi)
        )
    except FmuBuildError as exc:
        print(f"ftv build-component: FAILED: {exc}", file=sys.stderr)
        return 1
    print(report.format())
    for path in report.written:
        print(f"wrote {path}")
    return 0
