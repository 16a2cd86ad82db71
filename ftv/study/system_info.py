"""What validating a study spec reads of the SSP, without instantiating any FMU: its
variants, each variant's components, their FMU sources (checked as the master checks
them) and variables (from the modelDescription), and a parameter value against the range
its FMU declares."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from ..units import UNITS, canonical, from_si, to_si
from .errors import StudySpecError, _suggest
from .input_spec import _number_and_unit, _unit_for


# --------------------------------------------------------------------------- the system
class _SystemInfo:
    """What validation needs of the SSP without instantiating any FMU: the variants, each
    variant's components and their variables (from the modelDescription)."""

    def __init__(self, ssp: Path, where: str):
        from ..master.errors import MasterError
        from ..master.fmus import ArchivedFMUs
        from ..master.sources import resolve_ssd
        from ..master.unpack import unpack_ssp
        from ..runctl import workdir_prefix

        self.ssp = ssp
        # (named as the master's: a folder left by a killed process is removed later)
        self._tmp = Path(tempfile.mkdtemp(prefix=workdir_prefix() + "spec_")).resolve()
        self._resolve = resolve_ssd
        self._error = MasterError
        try:  # an archive's FMUs are left packed (as the master's step 1 leaves them):
            # one is unpacked only if its variables are read (issue 30: the default
            # system's 10 FMUs are 30 MB the validation wrote and never read)
            got = unpack_ssp(ssp, None, self._tmp)
        except (MasterError, ValueError, OSError) as exc:
            self.close()
            raise StudySpecError(f"{where}: {exc}") from None
        self.root = got.root
        self._packed = None
        if got.packed is not None:
            self._packed = ArchivedFMUs(got.ssp, got.root, got.packed, got.stamp)
        self._structures: dict[str, object] = {}
        self._md: dict[Path, dict] = {}

    def close(self) -> None:
        shutil.rmtree(self._tmp, ignore_errors=True)

    def variants(self) -> list[str]:
        names = ["default"] + sorted(
            p.stem for p in self.root.glob("*.ssd") if p.name != "SystemStructure.ssd"
        )
        return names

    def structure(self, variant: str, where: str):
        """(the variant's structure, its .ssd, the SSP's root), read as the master's step 2
        reads it (:func:`ftv.master.load.read`: from the user's cache of validated
        descriptions when it holds it)."""
        from ..master.description_cache import open_descriptions
        from ..master.fmu_cache import FMUCache
        from ..master.ssd import read_ssd

        if variant not in self._structures:
            try:
                path, root = self._resolve(self.root, variant, self._tmp)
                cache = open_descriptions(FMUCache.open())
                self._structures[variant] = (read_ssd(path, root, cache), path, root)
            except (self._error, ValueError, OSError) as exc:
                raise StudySpecError(f"{where}: {exc}") from None
        return self._structures[variant]

    def variables(self, variant: str, component: str, swaps: dict, where: str) -> dict:
        from fmpy import read_model_description

        st, path, root = self.structure(variant, where)
        if component not in st.components:
            raise StudySpecError(
                f"{where}: the system has no component {component!r}; "
                f"{_suggest(component, st.components)}components: {sorted(st.components)}"
            )
        fmu = self.source(variant, component, swaps, where)
        if fmu not in self._md:
            if self._packed is not None and self._packed.holds(fmu):
                try:  # (refused if the archive changed since its other files were read)
                    self._packed.unpack([fmu])
                except (self._error, ValueError, OSError) as exc:
                    raise StudySpecError(f"{where}: {exc}") from None
            try:
                md = read_model_description(str(fmu), validate=False)
            except Exception as exc:  # noqa: BLE001 - fmpy raises several kinds
                raise StudySpecError(f"{where}: cannot read the FMU {fmu}: {exc}") from None
            self._md[fmu] = {v.name: v for v in md.modelVariables}
        return self._md[fmu]

    def source(self, variant: str, component: str, swaps: dict, where: str) -> Path:
        """The FMU file of a component, checked as the master checks it (a relative
        reference inside the SSP, a regular file, or a file of the archive still packed)
        before anything reads it."""
        import stat

        from ..master.sources import component_source

        st, path, root = self.structure(variant, where)
        if component in swaps:
            fmu = Path(swaps[component])
        else:
            packed = None if self._packed is None else self._packed.pending
            try:
                fmu = component_source(st, st.components[component], path, root, packed)
            except (self._error, ValueError, OSError) as exc:
                raise StudySpecError(f"{where}: {exc}") from None
            if self._packed is not None and self._packed.holds(fmu):
                return fmu  # a file entry of the archive, checked by unpack_ssp's plan
        try:
            mode = os.stat(fmu).st_mode
        except OSError as exc:
            raise StudySpecError(
                f"{where}: component {component!r}: FMU {fmu}: {exc.strerror or exc}"
            ) from None
        if not stat.S_ISREG(mode):
            raise StudySpecError(
                f"{where}: component {component!r}: FMU {fmu} is not a regular file"
            )
        return fmu.resolve()

    def check_sources(self, variant: str, swaps: dict, where: str) -> None:
        """Every component of a variant: its FMU passes the master's source checks."""
        st, _, _ = self.structure(variant, where)
        for comp in st.components:
            self.source(variant, comp, swaps, where)

    def variable(self, variant, key: str, swaps: dict, causality: tuple[str, ...], where: str):
        if "." not in key:
            raise StudySpecError(f"{where}: {key!r} must be written component.variable")
        comp, name = key.split(".", 1)
        vars_ = self.variables(variant, comp, swaps, where)
        var = vars_.get(name)
        if var is None:
            raise StudySpecError(
                f"{where}: component {comp!r} (variant {variant!r}) has no variable {name!r}; "
                f"{_suggest(name, vars_)}see its modelDescription"
            )
        if var.causality not in causality:
            raise StudySpecError(f"{where}: {key} is {var.causality}, not {' or '.join(causality)}")
        unit = var.unit or getattr(var.declaredType, "unit", None) or "1"
        return var, unit


def _param_value(val, var, unit: str, where: str):
    if var.type != "Real":
        return val
    si = UNITS[canonical(unit)][0]
    num, u = _number_and_unit(val, where)
    if u is not None:
        num = from_si(to_si(num, _unit_for(u, si, where)), canonical(unit))
    _check_range(var, num, unit, where)
    return num  # in the variable's unit (as CoSimSystem takes it)


def _check_range(var, value: float, unit: str, where: str) -> None:
    """A parameter value inside the min/max its FMU declares (if it declares them)."""
    dt = getattr(var, "declaredType", None)
    lo = var.min if var.min is not None else getattr(dt, "min", None)
    hi = var.max if var.max is not None else getattr(dt, "max", None)
    if lo is not None and value < float(lo) or hi is not None and value > float(hi):
        raise StudySpecError(
            f"{where}: {var.name} = {value:g} {unit} is outside the range the FMU declares "
            f"[{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}] {unit}"
        )
