"""The two editions of a component FMU: what an FMI 2.0 and an FMI 3.0 build differ in.

One component class, two standards: the FMI 2.0 edition runs the component over
pythonfmu (``ftv.core.fmi.fmi2slave``), the FMI 3.0 edition over pythonfmu3
(``ftv.core.fmi.fmi3slave``). Each build vendors the whole core; the FMI 3.0 core's
``core/fmi/slave.py`` is a copy of ``slave3.py``, so the component script and
``ftv.core.slots`` import the FMI 3.0 ``FtvSlave`` unchanged (and the FMI 2.0 adapter,
which imports pythonfmu, is never imported). The two cores differ, so they have different
names (``_ftvcore_<digest>``), and so do the component packages and entry modules: both
editions of a component load side by side in one process. :class:`Edition` holds the
names and paths that differ; :func:`edition` gives one by its standard ("2.0" or "3.0").
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .errors import FmuBuildError

__all__ = ["EDITIONS", "STANDARDS", "Edition", "edition"]

_SLAVE, _SLAVE3 = "core/fmi/slave.py", "core/fmi/slave3.py"


@dataclass(frozen=True)
class Edition:
    """What an FMU build of one FMI standard uses."""

    #: "2.0" or "3.0"
    standard: str
    #: the pythonfmu package the FMU carries in its resources (its builder's package)
    pythonfmu: str
    #: the folder of the FMU's Linux binary
    linux_dir: str
    #: the modelDescription attribute holding the content hash
    token: str
    #: the sub-folder of fmus/ the build writes this edition to ("" for fmus/ itself)
    subdir: str

    @property
    def platform(self) -> str:
        """The platform tuple the binary folder names (``linux64``, ``x86_64-linux``)."""
        return self.linux_dir.rsplit("/", 1)[-1]

    def builder(self):
        """pythonfmu's (or pythonfmu3's) FmuBuilder and the options it is given; the
        installed package's (:func:`_check_installed`)."""
        _check_installed(self.pythonfmu)
        if self.standard == "2.0":
            from pythonfmu import FmuBuilder

            states = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}
        else:
            from pythonfmu3 import FmuBuilder

            states = {"canGetAndSetFMUState": True, "canSerializeFMUState": True}
        return FmuBuilder, {"needsExecutionTool": False, **states}

    def pythonfmu_version(self) -> str:
        if self.standard == "2.0":
            from pythonfmu import __version__
        else:
            from pythonfmu3 import __version__
        return __version__

    def core_files(self, core: Path) -> None:
        """Make the staged core ``core`` this edition's: for FMI 3.0, ``slave.py`` becomes
        a copy of ``slave3.py`` (the whole core is carried either way; the other
        standard's adapter is never imported)."""
        if self.standard == "3.0":
            slave3 = core / _SLAVE3
            if not slave3.is_file():
                raise FmuBuildError(f"FMI 3.0 build: the core has no {_SLAVE3}")
            (core / _SLAVE).write_bytes(slave3.read_bytes())

    def templates(self, entry: str, boot: str) -> tuple[str, str]:
        """The entry and bootstrap templates for this edition (those of ``.templates`` are
        FMI 2.0's): pythonfmu3's binary finds the entry class by a class line naming
        ``Fmi3Slave`` among its bases, and the bootstrap checks pythonfmu3's files."""
        if self.standard == "2.0":
            return entry, boot
        line = "class {model}(_ftv_boot.FtvComponent):"
        keep = "_ftv_boot.keep_module_dict(globals())\n"
        if entry.count(line) != 1 or entry.count(keep) != 1 or '"pythonfmu"' not in boot:
            raise FmuBuildError(
                "FMI 3.0 build: the entry/bootstrap templates (ftv/fmi/templates.py) no "
                "longer have the lines the FMI 3.0 edition adapts; update ftv/fmi/edition.py"
            )
        entry = entry.replace(
            keep,
            keep + "\nfrom pythonfmu3 import Fmi3Slave  # noqa: E402 (checked by the bootstrap)\n",
        ).replace(line, "class {model}(_ftv_boot.FtvComponent, Fmi3Slave):")
        return entry, boot.replace('"pythonfmu"', '"pythonfmu3"')


def _check_installed(package: str) -> None:
    """Refuse to build with an FMU's own copy of ``package``: an FMU run in this process
    stages its pythonfmu (checked, without the builder's binaries) and that copy stays the
    process's ``package``; pythonfmu's builder would then pack an FMU with no binary."""
    import sys
    from importlib import metadata

    mod = sys.modules.get(package)
    if mod is None or getattr(mod, "__file__", None) is None:
        return
    try:
        installed = Path(metadata.distribution(package).locate_file(package)).resolve()
    except metadata.PackageNotFoundError:
        return  # (the import below says what is missing)
    here = Path(mod.__file__).resolve().parent
    if here != installed:
        raise FmuBuildError(
            f"this process imported {package} from {here}, an FMU's own copy (an FMU ran "
            f"in this process before the build), not the installed {installed}: its "
            "builder has no binaries to pack; build in a process that runs no FMU first "
            "(`ftv build`, `python build_fmus.py`)"
        )


EDITIONS = {
    "2.0": Edition("2.0", "pythonfmu", "binaries/linux64", "guid", ""),
    "3.0": Edition("3.0", "pythonfmu3", "binaries/x86_64-linux", "instantiationToken", "fmi3"),
}
#: the standards a component is built for
STANDARDS = tuple(EDITIONS)


def edition(standard: str) -> Edition:
    """The edition of FMI standard ``standard`` ("2.0" or "3.0"; "2"/"3" accepted)."""
    key = {"2": "2.0", "3": "3.0"}.get(str(standard), str(standard))
    if key not in EDITIONS:
        raise FmuBuildError(
            f"FMU build: FMI standard {standard!r} is not one ftv builds; give 2.0 or 3.0"
        )
    return EDITIONS[key]
