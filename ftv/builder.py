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
them instead of the CTAT's.

``ftv build-component FILE.py:CLASS --slot SLOT --out FILE.fmu`` builds a user's subclass of
a slot's base class (:mod:`ftv.core.slots`) into an FMU, checks it against the slot's contract
(:mod:`ftv.conformance`) and keeps it only if it fits.
"""

from __future__ import annotations

import hashlib
import importlib.util
import shutil
import sys
import tempfile
import time
from pathlib import Path

from .core import vehicle as _vehicle_mod
from .core.vehicle import CTAT_DIR, SYSTEM_FILE, load_vehicle
from .resources import source_path
from .ssp.system import SYSTEM

#: the component scripts: the checkout's components/, or the copy a wheel carries
COMPONENTS_DIR = source_path("components")

#: (component script in components/, class name = FMU model name) of the system's FMUs
FMUS: list[tuple[str, str]] = [(script, model) for model, script in SYSTEM.models.items()]

#: the case-study cruise (seed section VI) at which a built SSP starts (system.toml [start])
CRUISE_SPEED_M_S = SYSTEM.si("start.speed")
CRUISE_ALTITUDE_M = SYSTEM.si("start.altitude")

_BUILD_OUTPUTS = {"fmus", "ssp"}


class BuildError(ValueError):
    """A build cannot be done (the message names the file and the fix)."""


# ------------------------------------------------------------------ vehicle FMUs
def vehicle_texts(directory: str | Path) -> dict[str, str]:
    """The vehicle's data files (``*.toml`` and the files they name, e.g. CSV) as text."""
    directory = Path(directory)
    vehicle = load_vehicle(directory)  # checks the TOML (value, unit, source)
    texts = {
        p.name: p.read_text(encoding="utf-8")
        for p in sorted(directory.glob("*.toml"))
        if p.name != SYSTEM_FILE  # the composition, not vehicle data
    }
    for p in vehicle.params.values():
        if isinstance(p.value, str) and (directory / p.value).is_file():
            texts[p.value] = (directory / p.value).read_text(encoding="utf-8")
    return texts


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


def build_fmus(
    dest: str | Path,
    vehicle_dir: str | Path | None = None,
    only: list[str] | None = None,
    verbose: bool = True,
) -> list[Path]:
    """Build the system's FMUs (or the models in ``only``) for a vehicle into ``dest``."""
    from .core.aero.cache import warm
    from .fmi.build import build_fmu  # here: the other commands never load the FMU builder

    dest = Path(dest)
    known = [cls for _, cls in FMUS]
    for n in only or []:
        if n not in known:
            raise BuildError(f"--only {n}: no such FMU; choose from {', '.join(known)}")
    todo = [(s, c) for s, c in FMUS if not only or c in only]
    ctat = _is_ctat(vehicle_dir)
    vehicle = load_vehicle(None if ctat else vehicle_dir)
    warm(vehicle)  # the derived aerodynamic data travel inside the FMUs
    from .core.propulsion import cycle

    cycle.warm_tables(cycle.CycleDesign.from_vehicle(vehicle))  # so do the cycle tables
    texts = None if ctat else vehicle_texts(vehicle_dir)
    out = []
    saved = _vehicle_mod._EMBEDDED
    with tempfile.TemporaryDirectory(prefix="ftv_build_") as tmp:
        try:
            for script, cls in todo:
                t0 = time.perf_counter()
                src = COMPONENTS_DIR / script
                if texts is not None:
                    sub = Path(tmp) / cls
                    sub.mkdir()
                    src = _embedded_script(src, vehicle.name, texts, sub)
                path = build_fmu(src, dest, model_name=cls, class_name=cls)
                if verbose:
                    print(f"  built {path.name} ({time.perf_counter() - t0:.2f} s)")
                out.append(path)
        finally:
            _vehicle_mod._EMBEDDED = saved  # the build imported the scripts in this process
    return out


def cruise_trim(ssp_dir: str | Path) -> tuple[dict, dict]:
    """Trim the default system in ``ssp_dir`` at the case-study cruise (288 km/h)."""
    from .core.models.rigid_body import STATE_NAMES
    from .master.system import CoSimSystem
    from .trim import api

    with CoSimSystem(ssp_dir) as system:
        res = api.trim_phase(system, "cruise", V=CRUISE_SPEED_M_S, h=CRUISE_ALTITUDE_M)
    if not res.feasible:
        raise BuildError(
            f"ftv build: the 288 km/h cruise of {ssp_dir} does not trim ({res.limiting}: "
            f"{res.message}); build with --no-trim for an untrimmed SSP"
        )
    controls = {f"{k}_cmd": v for k, v in res.controls.items()}
    state = {f"{n}_0": v for n, v in zip(STATE_NAMES, res.state, strict=True)}
    return controls, state


def write_system(
    fmu_dir: str | Path,
    ssp_dir: str | Path,
    vehicle_dir: str | Path | None = None,
    trim: bool = True,
    ssp_file: str | Path | None = None,
) -> Path:
    """Write the SSP of the FMUs in ``fmu_dir`` into ``ssp_dir`` and pack it; return the .ssp.

    With ``trim``, the Controls and initial-state parameter sets are the trimmed cruise of
    the system just written (trimmed on its FMUs), else the untrimmed defaults.
    """
    from .ssp.archive import pack_ssp
    from .ssp.write import write_ssp_directory

    fmu_dir, ssp_dir = Path(fmu_dir), Path(ssp_dir)
    vehicle = load_vehicle(None if _is_ctat(vehicle_dir) else vehicle_dir)
    ssp_file = Path(ssp_file) if ssp_file else ssp_dir / f"{vehicle.name}.ssp"
    x0 = {"h_0": CRUISE_ALTITUDE_M, "u_0": CRUISE_SPEED_M_S}
    write_ssp_directory(fmu_dir, ssp_dir, vehicle=vehicle, initial_state=x0, copy_fmus=True)
    if trim:
        controls, state = cruise_trim(ssp_dir)
        write_ssp_directory(
            fmu_dir, ssp_dir, vehicle=vehicle, controls=controls, initial_state=state,
            copy_fmus=True,
        )  # fmt: skip
    pack_ssp(ssp_dir, ssp_file)
    return ssp_file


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


def build(
    out: str | Path,
    vehicle_dir: str | Path | None = None,
    only: list[str] | None = None,
    trim: bool = True,
    verbose: bool = True,
    check_out: bool = True,
) -> dict:
    """Build a vehicle's FMUs into ``out/fmus`` and, unless ``only``, its SSP into ``out/ssp``.

    Returns ``{"fmus": [paths], "ssp": path or None, "vehicle": name}``. ``out`` must be new,
    empty, or an earlier build (its FMUs and SSP files are replaced).
    """
    out = Path(out)
    if check_out:
        _check_out(out)
    if vehicle_dir is not None and not Path(vehicle_dir).is_dir():
        raise BuildError(f"--vehicle {vehicle_dir}: no such directory (a folder of .toml files)")
    name = load_vehicle(None if _is_ctat(vehicle_dir) else vehicle_dir).name
    if verbose:
        print(f"building {len(only) if only else len(FMUS)} FMUs of {name} into {out / 'fmus'}/")
    fmus = build_fmus(out / "fmus", vehicle_dir, only, verbose)
    ssp = None
    if not only:
        ssp = write_system(out / "fmus", out / "ssp", vehicle_dir, trim=trim)
        if verbose:
            print(f"  packed {ssp}" + ("" if trim else " (untrimmed controls)"))
    elif verbose:
        print("  --only: no SSP written (it needs every FMU)")
    return {"fmus": fmus, "ssp": ssp, "vehicle": name}


# ------------------------------------------------------------------ user components
def _import_user(path: Path, class_name: str):
    """Import the user's file (this ftv importable); return (class, data files it read)."""
    from .core import slots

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
    spec: str, slot: str, out: str | Path, model_name: str | None = None, force: bool = False
):
    """Build ``FILE.py:CLASS`` (a subclass of the slot's base class) into the FMU ``out``.

    Before the build the class is instantiated once, outside any FMU (its data are read and
    checked then: a co-flow table's units, monotonicity and dead zone); after it, the FMU
    is checked against the slot (:func:`ftv.conformance.check_component`) and removed if
    it does not fit. Returns the :class:`~ftv.conformance.CheckReport`.
    """
    from .conformance import check_component
    from .core import slots
    from .fmi.build import build_fmu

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
    if out.exists() and not force:
        raise BuildError(f"--out {out}: exists; remove it or pass --force to replace it")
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
            built = build_fmu(script, tmp / "fmu", model_name=name, class_name=class_name)
        finally:
            slots._EMBEDDED_DATA = None
        report = check_component(built, slot)
        if not report.fits:
            raise BuildError(
                f"{spec}: the FMU built does not fit slot {slot!r}; not written:\n"
                + report.format(only_problems=True)
            )
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built, out)
    report.fmu = str(out)
    return report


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
    b.set_defaults(handler=cmd_build)

    c = subparsers.add_parser(
        "build-component", help="build your own component (subclass of a slot's base class)"
    )
    c.add_argument("spec", metavar="FILE.py:CLASS", help="your file and class")
    c.add_argument("--slot", required=True, help="coflow_map, bleed_penalty or engine")
    c.add_argument("--out", required=True, metavar="FILE.fmu", help="the FMU to write")
    c.add_argument("--model-name", default=None, help="FMU model name (default: the class)")
    c.add_argument("--force", action="store_true", help="replace an existing --out file")
    c.set_defaults(handler=cmd_build_component)  # fmt: skip


def cmd_build(args) -> int:
    from .fmi.build import FmuBuildError

    try:
        build(args.out, args.vehicle, args.only, trim=not args.no_trim)
    except FmuBuildError as exc:
        print(f"ftv build: FAILED: {exc}", file=sys.stderr)
        return 1
    return 0


def cmd_build_component(args) -> int:
    from .fmi.build import FmuBuildError

    try:
        report = build_component(args.spec, args.slot, args.out, args.model_name, args.force)
    except FmuBuildError as exc:
        print(f"ftv build-component: FAILED: {exc}", file=sys.stderr)
        return 1
    print(report.format())
    print(f"wrote {args.out}")
    return 0
