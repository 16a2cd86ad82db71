"""Write the CTAT system as SSP 1.0: System Structure Descriptions (.ssd) and parameter
sets (.ssv), in a directory laid out as an unpacked SSP archive::

    SystemStructure.ssd               default variant (quadratic map, engine bleed)
    tabulated-map.ssd                 variants: further .ssd files at the root
    external-air.ssd                  (SSP 1.0 section 3: "the ZIP archive may contain
    tabulated-map-external-air.ssd     multiple SSD file entries at root level")
    resources/<Model>.fmu             every FMU any variant uses
    resources/<set>_<instance>.ssv    parameter sets: one per variant and component, all
                                      of a variant named alike (CTAT, CTAT-external-air...)

The system is flat (six components at the top level, parameter bindings on the
components) so that engines that read only this subset of SSP, like the Open Simulation
Platform's libcosim, load it. Connectors, their kinds, types and units are read from the
FMUs' modelDescription.xml, never typed here, so the SSD cannot disagree with the FMUs.
The composition (which FMU is which instance, the connections, which parameter set binds
to which component, the variants) is data, ``ftv/data/ctat/system.toml``, read by
:mod:`ftv.ssp.system`.

Each component has one ParameterBinding, to a set named after its variant: libcosim
applies only the first binding of a component, Ecos only the sets of the one name it is
given, and fmpy.ssp none (its caller passes one), so one name per variant that covers every
component is what they all read alike. Each variant carries its own controls and initial
state (``variant_trims``: the build trims each variant). String parameters (the Controls
schedule, a co-flow table file) are neither connectors nor bound: engines that read the
SSP as it is take Real, Integer and Boolean values. The DefaultExperiment carries
libcosim's fixed-step annotation (``com.opensimulationplatform``): it runs there as it is.

Values come from the vehicle data (``ftv/data/ctat/*.toml``, each with its source), the
caller (controls, initial state) or, the engine's start spools, the controls written
(ftv.ssp.engine_start); each carries its unit, a ``description`` ending with its source and
an ``ssc:Annotation`` (``ftv-cosim.provenance``): the data file, dotted name, value written.
"""

from __future__ import annotations

import filecmp
import math
import numbers
import shutil
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from .. import __version__
from ..core.vehicle import Parameter, Vehicle, load_vehicle
from ..units import UNITS as _UNITS
from ..units import UnitError, canonical, parse_quantity
from .engine_start import start_spools, written_reals
from .generated import TRIM, write_generated
from .system import (
    CONNECTIONS,
    INSTANCES,
    PARAMETER_SETS,
    SYSTEM,
    SYSTEM_NAME,
    VARIANTS,
    ParameterSetSpec,
    Variant,
)
from .types import ssp_type
from .validate import (
    BASE_UNIT_ATTRS,
    END_KINDS,
    NS,
    START_KINDS,
    UnitDef,
    known_unit,
    unit_definitions,
    validate_ssd,
)

GENERATION_TOOL = f"ftv-cosim {__version__} (ftv.ssp.write)"
FMU_MIME = "application/x-fmu-sharedlibrary"
#: annotation type and namespace of the provenance of a parameter value
PROVENANCE_TYPE = "ftv-cosim.provenance"
PROVENANCE_NS = "urn:ftv-cosim:ssp:provenance"
#: the libcosim annotation that names its master algorithm (OSP-IS, "OSPAnnotations")
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"


def parameter_set_name(variant: Variant) -> str:
    """The one parameter-set name of a variant: every component's binding in the variant's
    .ssd carries it (engines such as Ecos apply the sets of one name, libcosim the first
    binding of each component), so the one name sets every parameter of the variant."""
    return variant.ssd_name


def is_connector(kind: str, name: str, driven) -> bool:
    """Whether a Component lists its FMU's variable ``name`` (causality ``kind``) among its
    Connectors: every output, parameter and calculated parameter, and an input only if a
    connection of the variant drives it (``driven``: the names of those inputs).

    SSP 1.0 binds a parameter value to the FMU variable of its name (ParameterBinding: "the
    names provided in the parameter source must match the names of the FMU variables"),
    and a Component need not list every variable. An input no connection drives (the
    autopilot's references V_ref, h_ref, ...) is left out because engines give every
    listed input a connector value: fmpy.ssp sets each one before every step, 0.0 when no
    connection drives it (V_ref = 0 m/s, below its min 1 m/s). Left out, it keeps the
    value the parameter set or the FMU's start gives it; our master sets it by name
    (``--set autopilot.V_ref=85``, a mission's segments) from the FMU's modelDescription."""
    return kind != "input" or name in driven


def parameter_set_file(variant: Variant, instance: str) -> str:
    """The .ssv (path in the SSP) of ``instance``'s parameters in ``variant``."""
    return f"resources/{parameter_set_name(variant)}_{instance}.ssv"


class SSPWriteError(ValueError):
    """The SSP cannot be written: an FMU is missing, or the FMUs, the composition and the
    data disagree (a connection to a connector that does not exist, a unit that does not
    convert, a value that does not fit its parameter)."""


class SSPWriteWarning(UserWarning):
    """A value was given that the system cannot take (it is left out of the SSP)."""


# ----------------------------------------------------------------------- FMU reading


@dataclass
class _Var:
    name: str
    kind: str  # SSP connector kind = FMI 2.0 causality
    type: str  # SSP type element: Real, Integer, Boolean, String
    unit: str | None
    start: str | None
    variability: str | None
    initial: str | None
    description: str | None

    @property
    def bindable(self) -> bool:
        """SSP 1.0 ParameterBinding: variability != constant, initial exact or approx."""
        return (
            self.kind == "parameter"
            and self.variability != "constant"
            and self.initial in (None, "exact", "approx")
        )


@dataclass
class _Fmu:
    model: str
    path: Path
    description: str | None
    variables: dict[str, _Var]
    unit_defs: dict[str, UnitDef]
    co_simulation_only: bool


#: the SSP types the CTAT SSP carries (an FMU variable's: :func:`.types.ssp_type`)
_CARRIED = ("Real", "Integer", "Boolean", "String")
_KINDS = ("input", "output", "parameter", "calculatedParameter")


def _read_fmu(model: str, path: Path, standard: str = "2.0") -> _Fmu:
    from fmpy import read_model_description

    try:
        md = read_model_description(str(path))
    except Exception as exc:  # fmpy raises plain Exceptions on invalid files
        raise SSPWriteError(
            f"{path}: cannot read modelDescription.xml ({exc}); rebuild it with "
            f"`python build_fmus.py`"
        ) from None
    if md.fmiVersion != standard:
        raise SSPWriteError(
            f"{path}: an FMI {md.fmiVersion} FMU where the FMI {standard} system is written; "
            f"give the folder of the FMI {standard} editions (`python build_fmus.py`)"
        )
    unit_defs = unit_definitions(md)
    variables: dict[str, _Var] = {}
    for v in md.modelVariables:
        if v.causality not in _KINDS:
            continue
        if v.type == "Enumeration" and v.causality == "parameter":
            continue  # no SSD connector (nothing connects it); set by name with --set
        typ = ssp_type(v.type)
        if typ not in _CARRIED:
            raise SSPWriteError(
                f"{path}: variable {v.name!r} has type {v.type}, which the CTAT SSP does "
                f"not carry (Real, Integer, Boolean, String); change the FMU's variable"
            )
        unit = v.unit
        if unit is None and v.declaredType is not None:
            unit = getattr(v.declaredType, "unit", None)
        variables[v.name] = _Var(
            v.name,
            v.causality,
            typ,
            unit if typ == "Real" else None,
            v.start,
            v.variability,
            v.initial,
            v.description,
        )
    return _Fmu(
        model,
        path,
        md.description,
        variables,
        unit_defs,
        md.coSimulation is not None and md.modelExchange is None,
    )


def _read_fmus(fmu_dir: Path, models: set[str], standard: str = "2.0") -> dict[str, _Fmu]:
    missing = [fmu_dir / f"{m}.fmu" for m in sorted(models) if not (fmu_dir / f"{m}.fmu").is_file()]
    if missing:
        names = ", ".join(str(p) for p in missing)
        raise SSPWriteError(
            f"missing FMU{'s' if len(missing) > 1 else ''} {names}; run `python build_fmus.py` "
            f"to build the FMUs into {fmu_dir}"
        )
    return {m: _read_fmu(m, fmu_dir / f"{m}.fmu", standard) for m in sorted(models)}


# ----------------------------------------------------------------------------- units


class _UnitTable:
    """Unit definitions for the SSP: ftv.units first, then the FMUs' UnitDefinitions."""

    def __init__(self, fmus: Mapping[str, _Fmu]):
        self.fmu_defs: dict[str, tuple[UnitDef, Path]] = {}
        problems = []
        for fmu in fmus.values():
            for name, udef in fmu.unit_defs.items():
                ref = known_unit(name)
                if ref is not None and not _same(ref, udef):
                    problems.append(f"{fmu.path}: unit {name!r} is defined unlike ftv.units")
                prev = self.fmu_defs.get(name)
                if prev is not None and not _same(prev[0], udef):
                    problems.append(f"{fmu.path} and {prev[1]} define unit {name!r} differently")
                self.fmu_defs.setdefault(name, (udef, fmu.path))
        if problems:
            raise SSPWriteError(
                "; ".join(problems) + "; make the FMUs' UnitDefinitions agree with ftv/units.py"
            )

    def get(self, name: str | None) -> UnitDef:
        name = "1" if name in (None, "") else name
        udef = known_unit(name) or (self.fmu_defs.get(name) or (None,))[0]
        if udef is None:
            raise SSPWriteError(
                f"unit {name!r} is neither in ftv.units nor defined (with a BaseUnit) in the "
                f"FMUs' UnitDefinitions; add it to ftv/units.py (UNITS and BASE_UNITS)"
            )
        return UnitDef(name, udef.exponents, udef.factor, udef.offset)

    def convert(self, value: float, from_unit: str | None, to_unit: str | None, what: str) -> float:
        a, b = self.get(from_unit), self.get(to_unit)
        if a.exponents != b.exponents:
            raise SSPWriteError(
                f"{what}: unit {a.name!r} does not convert to {b.name!r}, the unit of the FMU "
                f"parameter; fix the data file or the FMU"
            )
        if a.name == b.name:
            return value
        return b.from_si(a.to_si(value))


def _same(a: UnitDef, b: UnitDef) -> bool:
    return (
        a.exponents == b.exponents
        and math.isclose(a.factor, b.factor, rel_tol=1e-12)
        and math.isclose(a.offset, b.offset, rel_tol=1e-12, abs_tol=1e-12)
    )


def _units_element(tag: str, units: list[UnitDef]):
    el = etree.Element(tag)
    for u in units:
        ue = etree.SubElement(el, f"{{{NS['ssc']}}}Unit", name=u.name)
        attrs = {k: str(e) for k, e in zip(BASE_UNIT_ATTRS, u.exponents, strict=True) if e}
        if u.factor != 1.0:
            attrs["factor"] = _fmt(u.factor)
        if u.offset != 0.0:
            attrs["offset"] = _fmt(u.offset)
        etree.SubElement(ue, f"{{{NS['ssc']}}}BaseUnit", attrs)
    return el


def _fmt(x: float) -> str:
    """A float as xs:double, shortest round-trip form."""
    if not math.isfinite(x):
        raise SSPWriteError(f"value {x} is not finite; an SSP parameter must be a number")
    return repr(float(x))


# ------------------------------------------------------------------------ composition


def _check_composition(fmus: Mapping[str, _Fmu], units: _UnitTable) -> None:
    """Connections, kinds, types, units and variant interchangeability, all at once."""
    problems: list[str] = []
    kinds: dict[str, list[str]] = {}
    for v in VARIANTS.values():
        for inst, model in v.models.items():
            kinds.setdefault(inst, [])
            if model not in kinds[inst]:
                kinds[inst].append(model)
    for inst, models in kinds.items():
        ref = fmus[models[0]]
        sig = {
            n: (x.kind, x.type, x.unit)
            for n, x in ref.variables.items()
            if x.kind in ("input", "output")
        }
        for other in models[1:]:
            o = fmus[other]
            osig = {
                n: (x.kind, x.type, x.unit)
                for n, x in o.variables.items()
                if x.kind in ("input", "output")
            }
            if osig != sig:
                diff = sorted(set(sig.items()) ^ set(osig.items()))
                problems.append(
                    f"{o.path.name} and {ref.path.name} are variants of {inst!r} but their "
                    f"inputs/outputs differ: {diff}"
                )
    for v in VARIANTS.values():
        for se, sc, ee, ec in CONNECTIONS:
            label = f"connection {se}.{sc} -> {ee}.{ec} ({v.file})"
            s = fmus[v.models[se]].variables.get(sc)
            e = fmus[v.models[ee]].variables.get(ec)
            if s is None or e is None:
                which = (
                    f"{v.models[se]}.fmu has no {sc!r}"
                    if s is None
                    else f"{v.models[ee]}.fmu has no {ec!r}"
                )
                problems.append(f"{label}: {which}")
                continue
            if s.kind not in START_KINDS or e.kind not in END_KINDS:
                problems.append(f"{label}: connects a {s.kind} to a {e.kind}")
            if s.type != e.type:
                problems.append(f"{label}: connects {s.type} to {e.type}")
            try:
                su, eu = units.get(s.unit), units.get(e.unit)
            except SSPWriteError as exc:
                problems.append(f"{label}: {exc}")
                continue
            if su.exponents != eu.exponents:
                problems.append(f"{label}: unit {su.name!r} does not convert to {eu.name!r}")
            elif not _same(su, eu):
                # SSP-valid (a tool converts), but libcosim does not convert, and
                # docs/CONNECTORS.md fixes SI units on every connector
                problems.append(
                    f"{label}: unit {su.name!r} to {eu.name!r} needs a conversion; "
                    f"declare both in the SI unit (docs/CONNECTORS.md)"
                )
    if problems:
        unique = list(dict.fromkeys(problems))
        raise SSPWriteError(
            "the FMUs do not fit the composition of docs/CONNECTORS.md:\n  "
            + "\n  ".join(unique)
            + "\nfix the FMU (components/) or the composition (ftv/data/ctat/system.toml)"
        )


# --------------------------------------------------------------------- parameter sets


@dataclass
class _Value:
    name: str
    type: str
    value: object
    unit: str | None
    description: str
    source: str
    provenance: dict[str, str]


def _typed(var: _Var, raw, what: str):
    if var.type == "Real":
        if isinstance(raw, bool) or not isinstance(raw, numbers.Real):
            raise SSPWriteError(f"{what}: {raw!r} is not a number")
        return float(raw)
    if var.type == "Integer":
        if isinstance(raw, bool) or not isinstance(raw, numbers.Real) or raw != int(raw):
            raise SSPWriteError(f"{what}: {raw!r} is not an integer")
        return int(raw)
    if var.type == "Boolean":
        if not isinstance(raw, bool | np.bool_):
            raise SSPWriteError(f"{what}: {raw!r} is not a Boolean (true/false)")
        return bool(raw)
    return str(raw)


def _quantity(text: str, var: _Var, units: _UnitTable, what: str) -> float:
    """A quantity string (``"288 km/h"``) in the unit of ``var``."""
    target = units.get(var.unit)
    if known_unit(target.name) is None:
        raise SSPWriteError(f"{what}: give a number in {var.unit}; {text!r} cannot be read")
    si_name = _UNITS[canonical(target.name)][0]
    try:
        return target.from_si(parse_quantity(text, expect=si_name))
    except UnitError as exc:
        raise SSPWriteError(f"{what}: {exc}") from None


def _start_value(var: _Var):
    if var.start is None:
        return None
    if var.type == "Real":
        return float(var.start)
    if var.type == "Integer":
        return int(var.start)
    if var.type == "Boolean":
        return var.start in ("true", "1")
    return var.start


def _vehicle_values(spec: ParameterSetSpec, fmu: _Fmu, vehicle: Vehicle, units: _UnitTable):
    """FMU parameters named like a parameter of the spec's vehicle data files."""
    by_name: dict[str, list[Parameter]] = {}
    for p in vehicle.params.values():
        if p.file in spec.vehicle_files:
            by_name.setdefault(p.name.rsplit(".", 1)[-1], []).append(p)
    out = []
    for var in fmu.variables.values():
        found = by_name.get(var.name, [])
        if not found:
            continue
        if len(found) > 1:
            names = ", ".join(f"{p.name} ({p.file})" for p in found)
            raise SSPWriteError(
                f"FMU parameter {fmu.model}.{var.name} matches several vehicle parameters: "
                f"{names}; rename one of them"
            )
        p = found[0]
        what = f"vehicle parameter {p.name} ({p.file}) for {fmu.model}.{var.name}"
        if not var.bindable:
            warnings.warn(
                f"{what}: {var.name!r} is a {var.kind} (variability {var.variability}, "
                f"initial {var.initial}) of {fmu.path.name}, not a settable parameter; left out",
                SSPWriteWarning,
                stacklevel=4,
            )
            continue
        if isinstance(p.value, list | dict):
            warnings.warn(
                f"{what}: a table cannot be bound to the scalar {var.name!r}; left out",
                SSPWriteWarning,
                stacklevel=4,
            )
            continue
        value = _typed(var, p.value, what)
        if var.type == "Real":  # the data file's unit to SI (ftv.core.vehicle), SI to the FMU's
            value_si, si_unit = p.si()
            value = units.convert(value_si, si_unit, var.unit, what)
        out.append(
            _Value(
                var.name,
                var.type,
                value,
                var.unit,
                p.description,
                p.source,
                {"file": p.file, "parameter": p.name, "value": str(p.value), "unit": p.unit},
            )
        )
    return out


def _caller_values(spec, fmu: _Fmu, given: Mapping | None, source: str, units: _UnitTable):
    """The spec's parameters from a caller's mapping; FMU start values for the rest."""
    # a String parameter (the Controls schedule) is set only when given: engines that
    # read the SSP as a main path (cofmupy, fmpy.ssp) take Real/Integer/Boolean values
    targets = [
        v
        for v in fmu.variables.values()
        if v.bindable and (v.type != "String" or (given and v.name in given))
    ]
    if spec.alias_suffix == "_0":  # the initial state: parameters <output>_0
        outputs = {v.name for v in fmu.variables.values() if v.kind == "output"}
        targets = [v for v in targets if v.name.endswith("_0") and v.name[:-2] in outputs]
    names = {v.name for v in targets}
    values: dict[str, tuple[object, str, str, dict]] = {}
    for key, raw in (given or {}).items():
        name = key if key in names else f"{key}{spec.alias_suffix}"
        if name not in names:
            warnings.warn(
                f"{spec.caller}[{key!r}]: {fmu.path.name} has no settable parameter {key!r}"
                f"{' or ' + repr(name) if name != key else ''}; left out of {spec.file}",
                SSPWriteWarning,
                stacklevel=4,
            )
            continue
        var = fmu.variables[name]
        what = f"{spec.caller}[{key!r}] for {fmu.model}.{name}"
        src, desc = source, var.description or ""
        unit = var.unit
        if isinstance(raw, Parameter):
            src, desc = raw.source, raw.description or desc
            raw, unit = raw.si() if var.type == "Real" else (raw.value, None)
        elif isinstance(raw, Mapping):
            src = raw.get("source", src)
            desc = raw.get("description", desc)
            unit = raw.get("unit", unit)
            raw = raw["value"]
        given_text = f"{raw} {unit}" if unit and not isinstance(raw, str) else str(raw)
        if isinstance(raw, str) and var.type == "Real":
            raw, unit = _quantity(raw, var, units, what), var.unit
        value = _typed(var, raw, what)
        if var.type == "Real":
            value = units.convert(value, unit, var.unit, what)
        values[name] = (value, desc, src, {"given": given_text})
    out = []
    for var in targets:
        if var.name in values:
            value, desc, src, prov = values[var.name]
        else:
            value = _start_value(var)
            if value is None:
                continue
            desc = var.description or ""
            src = f"start value in {fmu.path.name} (no {spec.caller} value given)"
            prov = {"value": str(var.start), "unit": var.unit or "1"}
        out.append(_Value(var.name, var.type, value, var.unit, desc, src, prov))
    return out


def _ssv_tree(spec: ParameterSetSpec, fmu: _Fmu, values: list[_Value], units: _UnitTable):
    ssv, ssc = NS["ssv"], NS["ssc"]
    root = etree.Element(
        f"{{{ssv}}}ParameterSet",
        nsmap={"ssv": ssv, "ssc": ssc, "ftv": PROVENANCE_NS},
        version="1.0",
        name=spec.name,
        description=f"{SYSTEM_NAME} {spec.description}, for {spec.instance} ({fmu.path.name})",
        generationTool=GENERATION_TOOL,
    )
    params = etree.SubElement(root, f"{{{ssv}}}Parameters")
    used: dict[str, UnitDef] = {}
    for v in values:
        desc = f"{v.description} (source: {v.source})" if v.description else f"source: {v.source}"
        p = etree.SubElement(params, f"{{{ssv}}}Parameter", name=v.name, description=desc)
        attrs: dict[str, str]
        if v.type == "Real":
            attrs = {"value": _fmt(v.value)}
            if v.unit is not None:
                attrs["unit"] = v.unit
                used[v.unit] = units.get(v.unit)
        elif v.type == "Boolean":
            attrs = {"value": "true" if v.value else "false"}
        else:
            attrs = {"value": str(v.value)}
        etree.SubElement(p, f"{{{ssv}}}{v.type}", attrs)
        ann = etree.SubElement(etree.SubElement(p, f"{{{ssv}}}Annotations"), f"{{{ssc}}}Annotation")
        ann.set("type", PROVENANCE_TYPE)
        etree.SubElement(
            ann, f"{{{PROVENANCE_NS}}}Provenance", {"source": v.source, **v.provenance}
        )
    if used:
        root.append(_units_element(f"{{{ssv}}}Units", [used[k] for k in sorted(used)]))
    return etree.ElementTree(root)


# ------------------------------------------------------------------------------- SSD


def _ssd_tree(
    variant: Variant,
    fmus: Mapping[str, _Fmu],
    units: _UnitTable,
    stop_time: float,
    step_size: float,
):
    ssd, ssc = NS["ssd"], NS["ssc"]
    root = etree.Element(
        f"{{{ssd}}}SystemStructureDescription",
        nsmap={"ssd": ssd, "ssc": ssc, "ssv": NS["ssv"], "osp": OSP_NS},
        version="1.0",
        name=variant.ssd_name,
        description=variant.description,
        generationTool=GENERATION_TOOL,
    )
    system = etree.SubElement(
        root, f"{{{ssd}}}System", name=SYSTEM_NAME, description=variant.description
    )
    elements = etree.SubElement(system, f"{{{ssd}}}Elements")
    used: dict[str, UnitDef] = {}
    for inst in INSTANCES:
        fmu = fmus[variant.models[inst]]
        comp = etree.SubElement(
            elements,
            f"{{{ssd}}}Component",
            name=inst,
            type=FMU_MIME,
            source=f"resources/{fmu.model}.fmu",
        )
        if fmu.co_simulation_only:
            comp.set("implementation", "CoSimulation")
        if fmu.description:
            comp.set("description", fmu.description)
        conns = etree.SubElement(comp, f"{{{ssd}}}Connectors")
        driven = {ec for _, _, ee, ec in CONNECTIONS if ee == inst}
        for var in fmu.variables.values():
            if var.type == "String" and var.kind == "parameter":
                continue  # off the main path (set with `--set`, or in the FMU's own host)
            if not is_connector(var.kind, var.name, driven):
                continue
            c = etree.SubElement(conns, f"{{{ssd}}}Connector", name=var.name, kind=var.kind)
            if var.description:
                c.set("description", var.description)
            t = etree.SubElement(c, f"{{{ssc}}}{var.type}")
            if var.type == "Real" and var.unit is not None:
                t.set("unit", var.unit)
                used[var.unit] = units.get(var.unit)
        specs = [s for s in PARAMETER_SETS if s.instance == inst]
        if specs:  # one binding: the variant's one set name (parameter_set_name)
            bindings = etree.SubElement(comp, f"{{{ssd}}}ParameterBindings")
            etree.SubElement(
                bindings,
                f"{{{ssd}}}ParameterBinding",
                description=f"{parameter_set_name(variant)}: "
                + "; ".join(s.description for s in specs),
                source=parameter_set_file(variant, inst),
            )
    connections = etree.SubElement(system, f"{{{ssd}}}Connections")
    for se, sc, ee, ec in CONNECTIONS:
        etree.SubElement(
            connections,
            f"{{{ssd}}}Connection",
            startElement=se,
            startConnector=sc,
            endElement=ee,
            endConnector=ec,
        )
    if used:  # ssd:Units holds at least one Unit
        root.append(_units_element(f"{{{ssd}}}Units", [used[k] for k in sorted(used)]))
    de = etree.SubElement(
        root, f"{{{ssd}}}DefaultExperiment", startTime="0.0", stopTime=_fmt(stop_time)
    )
    ann = etree.SubElement(
        etree.SubElement(de, f"{{{ssd}}}Annotations"),
        f"{{{ssc}}}Annotation",
        type="com.opensimulationplatform",
    )
    algo = etree.SubElement(ann, f"{{{OSP_NS}}}Algorithm")
    etree.SubElement(algo, f"{{{OSP_NS}}}FixedStepAlgorithm", baseStepSize=_fmt(step_size))
    return etree.ElementTree(root)


def _write(tree, path: Path) -> None:
    """Write ``tree`` unless ``path`` holds it within the trim tolerance (the files are
    tracked: another machine's last digits must not rewrite them; ftv.ssp.generated)."""
    data = etree.tostring(tree, xml_declaration=True, encoding="UTF-8", pretty_print=True)
    write_generated(path, data, TRIM)


def write_ssp_directory(
    fmu_dir: Path,
    out_dir: Path,
    vehicle: Vehicle | str | Path | None = None,
    controls: dict | None = None,
    initial_state: dict | None = None,
    *,
    stop_time: float = SYSTEM.si("experiment.stop_time"),
    step_size: float = SYSTEM.si("experiment.step_size"),
    copy_fmus: bool = True,
    controls_source: str = "given to ftv.ssp.write_ssp_directory (controls)",
    initial_state_source: str = "given to ftv.ssp.write_ssp_directory (initial_state)",
    variant_trims: Mapping[str, Mapping] | None = None,
    standard: str = "2.0",
) -> Path:
    """Write the CTAT SSP (every variant) into ``out_dir``; return its SystemStructure.ssd.

    fmu_dir: directory of the built FMUs, ``<Model>.fmu`` (``python build_fmus.py``).
    out_dir: the SSP directory (the repo's ``ssp/``), laid out as an unpacked archive.
    vehicle: the vehicle data (a :class:`~ftv.core.vehicle.Vehicle` or its directory; default
        the CTAT) that fills ``CTAT_airframe``, ``CTAT_nozzle``, ``CTAT_engine``.
    controls: values of the Controls parameters (``throttle_L_cmd`` ... ``ms_yaw_cmd``,
        or keyed by output: ``throttle_L``), e.g. a trim result; ``initial_state``: the
        airframe's initial state (``u_0`` ... ``h_0`` or ``u`` ... ``h``). A value is a
        number (in the FMU variable's unit, SI), a quantity string (``"80 m/s"``), a
        :class:`~ftv.core.vehicle.Parameter`, or ``{"value", "unit", "source", "description"}``.
        Parameters not given take the FMU's start value, and say so.
    stop_time, step_size: the DefaultExperiment [s] (and libcosim's fixed step).
    copy_fmus: copy the FMUs into ``out_dir/resources`` (so the directory is a complete
        unpacked SSP that any engine can load).
    variant_trims: per variant name, ``{"controls", "initial_state", "controls_source",
        "initial_state_source"}`` for that variant (its own trim); a variant not named,
        or a key not given, takes ``controls`` / ``initial_state``.
    standard: the FMI standard of the FMUs in ``fmu_dir`` ("2.0", or "3.0": the FMI 3.0
        editions, ``fmus/fmi3``); an FMU of another standard is refused. The system is
        the same SSP 1.0 either way (an FMI 3.0 Float64 is an ``ssc:Real``).

    Each variant's .ssd binds one parameter set per component, all named
    :func:`parameter_set_name` (``CTAT``, ``CTAT-external-air``, ...), in
    :func:`parameter_set_file` (``resources/CTAT_airframe.ssv`` ...).

    Raises :class:`SSPWriteError` if an FMU is missing or disagrees with the composition;
    warns (:class:`SSPWriteWarning`) about values that name no settable parameter.
    """
    fmu_dir, out_dir = Path(fmu_dir), Path(out_dir)
    if vehicle is None or isinstance(vehicle, str | Path):
        vehicle = load_vehicle(vehicle)
    models = {m for v in VARIANTS.values() for m in v.models.values()}
    fmus = _read_fmus(fmu_dir, models, standard)
    units = _UnitTable(fmus)
    _check_composition(fmus, units)
    _check_arguments(stop_time, step_size, variant_trims)
    for variant in VARIANTS.values():
        trim = (variant_trims or {}).get(variant.name, {})
        given = {
            "controls": (
                trim.get("controls", controls),
                trim.get("controls_source", controls_source),
            ),
            "initial_state": (
                trim.get("initial_state", initial_state),
                trim.get("initial_state_source", initial_state_source),
            ),
        }
        _write_parameter_sets(variant, fmus, given, vehicle, units, out_dir)
    for variant in VARIANTS.values():
        _write(_ssd_tree(variant, fmus, units, stop_time, step_size), out_dir / variant.file)
    _install(fmus.values(), out_dir, copy_fmus)
    return out_dir / VARIANTS["default"].file


def _check_arguments(stop_time: float, step_size: float, variant_trims) -> None:
    for name, x in (("stop_time", stop_time), ("step_size", step_size)):
        if not (math.isfinite(x) and x > 0):
            raise SSPWriteError(f"{name} = {x} s must be a positive number")
    unknown = sorted(set(variant_trims or {}) - set(VARIANTS))
    if unknown:
        raise SSPWriteError(
            f"variant_trims names no variant: {unknown}; variants: {list(VARIANTS)}"
        )


def _write_parameter_sets(variant: Variant, fmus, given, vehicle, units, out_dir: Path) -> None:
    """One .ssv per component of ``variant``: the parts (PARAMETER_SETS) of the component
    merged, a parameter two parts name taken from the first; spools: engine_start."""
    written: dict[str, float] = {}  # the Real values of the sets written so far, on disk
    for inst in INSTANCES:
        specs = [sp for sp in PARAMETER_SETS if sp.instance == inst]
        if not specs:
            continue
        fmu = fmus[variant.models[inst]]
        file = parameter_set_file(variant, inst)
        values: list[_Value] = []
        for spec in specs:
            if spec.caller is not None:
                got = _caller_values(spec, fmu, *given[spec.caller], units)
            else:
                got = _vehicle_values(spec, fmu, vehicle, units)
                _warn_lacking(spec, got, fmu, file)
            have = {v.name for v in values}
            values += [v for v in got if v.name not in have]
        values += [_Value(**row) for row in start_spools(fmu.variables, written, vehicle)]
        merged = ParameterSetSpec(
            parameter_set_name(variant),
            inst,
            "; ".join(sp.description for sp in specs),
        )
        _write(_ssv_tree(merged, fmu, values, units), out_dir / file)
        written.update(written_reals(out_dir / file))  # as kept: ftv.ssp.engine_start


def _warn_lacking(spec: ParameterSetSpec, got: list[_Value], fmu: _Fmu, file: str) -> None:
    lacking = [n for n in spec.expected if n not in {v.name for v in got}]
    if lacking or not got:
        warnings.warn(
            f"{file}: {', '.join(lacking) or 'no parameter'} of "
            f"{fmu.path.name} not found as a settable FMU parameter with a "
            f"value in the vehicle data ({', '.join(spec.vehicle_files)}); "
            f"left at the FMU's start value",
            SSPWriteWarning,
            stacklevel=4,
        )


def _install(fmus, out_dir: Path, copy_fmus: bool) -> None:
    """Copy the FMUs into ``out_dir/resources`` (unless ``copy_fmus`` is false) and
    validate every .ssd (its sources and FMUs too when they were copied)."""
    if copy_fmus:
        (out_dir / "resources").mkdir(parents=True, exist_ok=True)
        for fmu in fmus:
            dest = out_dir / "resources" / fmu.path.name
            if not (dest.is_file() and filecmp.cmp(fmu.path, dest, shallow=False)):
                shutil.copy2(fmu.path, dest)
    for variant in VARIANTS.values():
        if copy_fmus:
            validate_ssd(out_dir / variant.file)
        else:
            validate_ssd(out_dir / variant.file, check_sources=False, check_fmus=False)
