"""Validate SSP 1.0 files: against the standard's XML schemas, then for meaning.

The schemas are the normative SSP 1.0 XSDs that fmpy ships (``fmpy/ssp/schema``). A file
that passes them can still describe a broken system, so :func:`validate_ssd` also checks

- every component ``source`` exists (a relative URI resolves against the .ssd file,
  the base URI SSP 1.0 gives it), and, for FMUs, every connector is a variable of the FMU with the
  same causality (``kind``), type and a unit of the same dimension;
- every connection joins two existing connectors, from an output (or calculatedParameter,
  inout) to an input (or parameter, inout), of the same type, with units of the same
  dimension (dimension = the SI base-unit exponents, :data:`ftv.units.BASE_UNITS`);
- no input is driven by two connections;
- every unit a connector or parameter names is defined in the file's ``Units`` and, if
  :mod:`ftv.units` knows the unit, its ``BaseUnit`` agrees with the table;
- every ``ParameterBinding`` source exists, is a valid .ssv, and binds only parameters
  (or inputs) of its component, in a unit that converts to the connector's.

Errors raise :class:`SSPValidationError` naming the file, the line and the element.
A missing unit on a connector means the FMU variable's unit; no unit at all means
dimensionless (``"1"``), as in docs/CONNECTORS.md.
"""

from __future__ import annotations

import math
import urllib.parse
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

from lxml import etree

from ..units import BASE_UNITS as _SI_EXPONENTS
from ..units import UNITS as _UNITS
from ..units import UnitError, canonical
from .types import ssp_type
from .xmlsafe import DTDError, parse_without_dtd

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
}
#: SSP 1.0 BaseUnit exponent attributes, in schema order
BASE_UNIT_ATTRS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: connector kinds that may start / end a connection between components
START_KINDS = frozenset({"output", "calculatedParameter", "inout"})
END_KINDS = frozenset({"input", "parameter", "inout"})
#: the SSP connector type elements
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")


class SSPValidationError(ValueError):
    """An SSP file breaks the SSP 1.0 schema or describes an inconsistent system.

    ``file``, ``line``, ``element`` and ``message`` describe the first problem;
    ``problems`` lists all of them as ``(line, element, message)``.
    """

    def __init__(self, file: str | Path, problems: list[tuple[int | None, str, str]]):
        self.file = str(file)
        self.problems = list(problems)
        self.line, self.element, self.message = self.problems[0]
        lines = [
            f"  {self.file}:{line if line is not None else '?'}: {element}: {message}"
            for line, element, message in self.problems
        ]
        super().__init__(
            f"{self.file} is not a valid SSP file ({len(self.problems)} problem"
            f"{'s' if len(self.problems) != 1 else ''}):\n" + "\n".join(lines)
        )


# --------------------------------------------------------------------------- units


@dataclass(frozen=True)
class UnitDef:
    """A unit as SSP/FMI define it: SI base-unit exponents, value_SI = factor*v + offset."""

    name: str
    exponents: tuple[int, ...]
    factor: float = 1.0
    offset: float = 0.0

    def to_si(self, value: float) -> float:
        return value * self.factor + self.offset

    def from_si(self, value: float) -> float:
        return (value - self.offset) / self.factor


def _exponents(d: dict[str, int]) -> tuple[int, ...]:
    return tuple(int(d.get(k, 0)) for k in BASE_UNIT_ATTRS)


def known_unit(name: str) -> UnitDef | None:
    """The definition of ``name`` from :mod:`ftv.units`, or None if the table lacks it."""
    try:
        u = canonical(name)
    except UnitError:
        return None
    si, factor, offset = _UNITS[u]
    if si not in _SI_EXPONENTS:
        return None
    return UnitDef(name, _exponents(_SI_EXPONENTS[si]), factor, offset)


def parse_unit_definitions(parent, ns_prefix: str = "ssc") -> dict[str, tuple[UnitDef, int]]:
    """``{name: (UnitDef, sourceline)}`` of the ``Unit`` children of a ``Units`` element."""
    out: dict[str, tuple[UnitDef, int]] = {}
    if parent is None:
        return out
    for u in parent.findall(f"{ns_prefix}:Unit", NS):
        base = u.find(f"{ns_prefix}:BaseUnit", NS)
        attrs = dict(base.attrib) if base is not None else {}
        out[u.get("name")] = (
            UnitDef(
                u.get("name"),
                _exponents({k: int(attrs.get(k, 0)) for k in BASE_UNIT_ATTRS}),
                float(attrs.get("factor", 1.0)),
                float(attrs.get("offset", 0.0)),
            ),
            u.sourceline,
        )
    return out


def _same_def(a: UnitDef, b: UnitDef) -> bool:
    return (
        a.exponents == b.exponents
        and math.isclose(a.factor, b.factor, rel_tol=1e-12)
        and math.isclose(a.offset, b.offset, rel_tol=1e-12, abs_tol=1e-12)
    )


def _describe(u: UnitDef) -> str:
    parts = [f"{k}={e}" for k, e in zip(BASE_UNIT_ATTRS, u.exponents, strict=True) if e]
    if u.factor != 1.0:
        parts.append(f"factor={u.factor:g}")
    if u.offset != 0.0:
        parts.append(f"offset={u.offset:g}")
    return " ".join(parts) or "dimensionless"


def check_unit_table(units: dict[str, tuple[UnitDef, int]], problems: list) -> None:
    """Every unit that :mod:`ftv.units` knows must be defined as the table defines it."""
    for name, (udef, line) in units.items():
        ref = known_unit(name)
        if ref is not None and not _same_def(ref, udef):
            problems.append(
                (
                    line,
                    f"Unit {name!r}",
                    f"BaseUnit says {_describe(udef)} but {name} is {_describe(ref)} "
                    f"(ftv.units); fix the definition",
                )
            )


# ------------------------------------------------------------------------ parsing


def _parse(path: Path):
    try:
        return parse_without_dtd(path, remove_comments=False)
    except OSError as exc:
        raise SSPValidationError(path, [(None, "file", f"cannot read: {exc}")]) from None
    except etree.XMLSyntaxError as exc:
        raise SSPValidationError(
            path, [(exc.lineno, "XML", f"not well-formed: {exc.msg}")]
        ) from None
    except DTDError as exc:
        raise SSPValidationError(
            path, [(1, "DOCTYPE", f"declares a DTD ({exc.dtd}), which SSP 1.0 does not use")]
        ) from None


def _schema_dir() -> Path:
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "ssp" / "schema"


@cache
def ssp_schema(name: str) -> etree.XMLSchema:
    """The SSP 1.0 XSD ``name`` (of those fmpy ships), parsed once."""
    return etree.XMLSchema(etree.parse(str(_schema_dir() / name)))


def _xsd_check(tree, schema_name: str, path: Path) -> None:
    schema = ssp_schema(schema_name)
    if not schema.validate(tree):
        problems = [(e.line, e.path or "document", e.message) for e in schema.error_log]
        raise SSPValidationError(
            path, [(line, el, f"schema {schema_name}: {m}") for line, el, m in problems]
        )


def _local(tag: str) -> str:
    return etree.QName(tag).localname


def _type_of(el) -> tuple[str | None, str | None]:
    """(type name, unit) of a connector or parameter element (first typed child)."""
    for child in el:
        if not isinstance(child.tag, str):
            continue
        name = _local(child.tag)
        if name in TYPES:
            return name, child.get("unit")
    return None, None


def _resolve(base_dir: Path, uri: str) -> Path | None:
    """A relative or file: URI as a path, None for other schemes and fragments."""
    parsed = urllib.parse.urlparse(uri)
    if parsed.scheme in ("", "file") and parsed.path:
        p = Path(urllib.parse.unquote(parsed.path))
        return p if p.is_absolute() else base_dir / p
    return None


# ---------------------------------------------------------------------------- SSV


@dataclass
class ParameterValue:
    name: str
    type: str
    value: object
    unit: str | None
    line: int


@dataclass
class ParameterSetInfo:
    """What :func:`validate_ssv` found: the parameters of one ``ssv:ParameterSet``."""

    name: str
    parameters: dict[str, ParameterValue] = field(default_factory=dict)
    units: dict[str, UnitDef] = field(default_factory=dict)


def _check_parameter_set(root, path: Path, problems: list) -> ParameterSetInfo:
    units = parse_unit_definitions(root.find("ssv:Units", NS))
    check_unit_table(units, problems)
    info = ParameterSetInfo(root.get("name"), units={k: v for k, (v, _) in units.items()})
    for p in root.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        typ, unit = _type_of(p)
        el = f"Parameter {name!r}"
        if name in info.parameters:
            problems.append((p.sourceline, el, "defined twice in the parameter set"))
            continue
        value_el = p.find(f"ssv:{typ}", NS)
        raw = value_el.get("value") if value_el is not None else None
        value: object = raw
        if typ == "Real":
            value = float(raw)
            if not math.isfinite(value):
                problems.append((p.sourceline, el, f"value {raw} is not finite"))
        elif typ == "Integer":
            value = int(raw)
        elif typ == "Boolean":
            value = raw in ("true", "1")
        if unit is not None and unit not in units:
            problems.append((p.sourceline, el, f"unit {unit!r} is not defined in the file's Units"))
        info.parameters[name] = ParameterValue(name, typ, value, unit, p.sourceline)
    return info


def validate_ssv(path: str | Path) -> ParameterSetInfo:
    """Validate an SSP 1.0 parameter set (.ssv): schema, then unique names, defined units,
    finite values. Returns its parameters; raises :class:`SSPValidationError`."""
    path = Path(path)
    tree = _parse(path)
    _xsd_check(tree, "SystemStructureParameterValues.xsd", path)
    problems: list = []
    info = _check_parameter_set(tree.getroot(), path, problems)
    if problems:
        raise SSPValidationError(path, problems)
    return info


# ---------------------------------------------------------------------------- SSD


@dataclass
class ConnectorInfo:
    name: str
    kind: str
    type: str | None
    unit: str | None
    line: int


@dataclass
class ComponentInfo:
    name: str
    source: str
    type: str
    connectors: dict[str, ConnectorInfo]
    parameter_sets: list[tuple[str, ParameterSetInfo]]
    line: int


@dataclass
class SystemInfo:
    """What :func:`validate_ssd` found (flat view of the top-level system)."""

    name: str
    system: str
    components: dict[str, ComponentInfo]
    connections: list[tuple[str, str, str, str]]
    units: dict[str, UnitDef]
    start_time: float | None = None
    stop_time: float | None = None


def unit_definitions(md) -> dict[str, UnitDef]:
    """The UnitDefinitions (with a BaseUnit) of an fmpy ModelDescription, by name."""
    out = {}
    for u in md.unitDefinitions:
        if u.baseUnit is not None:
            b = u.baseUnit
            out[u.name] = UnitDef(
                u.name,
                tuple(int(getattr(b, k)) for k in BASE_UNIT_ATTRS),
                float(b.factor),
                float(b.offset),
            )
    return out


def _fmu_variables(fmu: Path, cache: dict) -> dict:
    if fmu not in cache:
        from fmpy import read_model_description

        md = read_model_description(str(fmu), validate=False)
        udefs = unit_definitions(md)
        variables = {}
        for v in md.modelVariables:
            unit = v.unit
            if unit is None and v.declaredType is not None:
                unit = getattr(v.declaredType, "unit", None)
            variables[v.name] = (v, unit)
        cache[fmu] = (variables, udefs)
    return cache[fmu]


class _Dims:
    """Unit dimensions for one file: its own Units, then ftv.units, then FMU definitions."""

    def __init__(self, units: dict[str, tuple[UnitDef, int]]):
        self.units = {k: v for k, (v, _) in units.items()}
        self.extra: dict[str, UnitDef] = {}

    def get(self, name: str | None) -> UnitDef | None:
        name = "1" if name in (None, "") else name
        return self.units.get(name) or known_unit(name) or self.extra.get(name)

    def same_dimension(self, a: str | None, b: str | None) -> bool | None:
        ua, ub = self.get(a), self.get(b)
        if ua is None or ub is None:
            return None
        return ua.exponents == ub.exponents


def validate_ssd(
    path: str | Path, *, check_sources: bool = True, check_fmus: bool = True
) -> SystemInfo:
    """Validate a System Structure Description: schema, then the checks of the module
    docstring. ``check_sources`` checks component and parameter-binding files exist;
    ``check_fmus`` compares connectors with each FMU's modelDescription.xml.
    Returns the system found; raises :class:`SSPValidationError`."""
    path = Path(path)
    tree = _parse(path)
    _xsd_check(tree, "SystemStructureDescription.xsd", path)
    checker = _SSDChecker(path, tree.getroot(), check_sources, check_fmus)
    info = checker.run()
    if checker.problems:
        raise SSPValidationError(path, checker.problems)
    return info


class _SSDChecker:
    """The semantic checks of one .ssd; problems collect as (line, element, message)."""

    def __init__(self, path: Path, root, check_sources: bool, check_fmus: bool):
        self.path, self.root = path, root
        self.base_dir = path.parent
        self.check_sources, self.check_fmus = check_sources, check_fmus
        self.problems: list[tuple[int | None, str, str]] = []
        self.units = parse_unit_definitions(root.find("ssd:Units", NS))
        check_unit_table(self.units, self.problems)
        self.dims = _Dims(self.units)
        self.fmu_cache: dict = {}

    def add(self, el, element: str, message: str) -> None:
        self.problems.append((getattr(el, "sourceline", el), element, message))

    def run(self) -> SystemInfo:
        root = self.root
        system = root.find("ssd:System", NS)
        info = SystemInfo(
            root.get("name"), system.get("name"), {}, [], {k: v for k, (v, _) in self.units.items()}
        )
        de = root.find("ssd:DefaultExperiment", NS)
        if de is not None:
            start, stop = de.get("startTime"), de.get("stopTime")
            info.start_time = float(start) if start is not None else None
            info.stop_time = float(stop) if stop is not None else None
            if start is not None and stop is not None and info.stop_time <= info.start_time:
                self.add(de, "DefaultExperiment", "stopTime is not after startTime")
        self.system(system, "", info)
        return info

    # -- elements
    def system(self, system, prefix: str, info: SystemInfo) -> None:
        sys_name = system.get("name")
        own = self.connectors(system, f"System {sys_name!r}")
        elements: dict[str, dict[str, ConnectorInfo]] = {}
        for el in system.findall("ssd:Elements/*", NS):
            kind, name = _local(el.tag), el.get("name")
            label = f"{kind} {name!r}"
            if name in elements:
                self.add(el, label, f"element name {name!r} is used twice")
                continue
            elements[name] = self.connectors(el, label)
            if kind == "System":
                self.system(el, f"{prefix}{name}.", info)
            elif kind == "Component":
                comp = self.component(el, f"{prefix}{name}", label, elements[name])
                info.components[comp.name] = comp
        driven: dict[tuple[str | None, str], int] = {}
        for c in system.findall("ssd:Connections/ssd:Connection", NS):
            ends = self.connection(c, sys_name, own, elements, driven)
            if ends is not None and prefix == "":
                info.connections.append(ends)

    def connectors(self, el, label: str) -> dict[str, ConnectorInfo]:
        out: dict[str, ConnectorInfo] = {}
        for c in el.findall("ssd:Connectors/ssd:Connector", NS):
            name = c.get("name")
            typ, unit = _type_of(c)
            where = f"{label} connector {name!r}"
            if name in out:
                self.add(c, where, "defined twice")
                continue
            if unit is not None and unit not in self.units:
                self.add(c, where, f"unit {unit!r} is not defined in the file's Units")
            out[name] = ConnectorInfo(name, c.get("kind"), typ, unit, c.sourceline)
        return out

    def component(self, el, name: str, label: str, connectors) -> ComponentInfo:
        source = el.get("source")
        ctype = el.get("type", "application/x-fmu-sharedlibrary")
        fmu = _resolve(self.base_dir, source)
        if fmu is not None and not fmu.is_file():
            if self.check_sources:
                self.add(el, label, f"source {source!r} does not exist ({fmu})")
            fmu = None
        if self.check_fmus and fmu is not None and ctype == "application/x-fmu-sharedlibrary":
            try:
                variables, fmu_units = _fmu_variables(fmu, self.fmu_cache)
            except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exceptions
                self.add(el, label, f"cannot read the FMU {source!r}: {exc}")
            else:
                for k, v in fmu_units.items():
                    self.dims.extra.setdefault(k, v)
                self.against_fmu(connectors, variables, source, label)
        comp = ComponentInfo(name, source, ctype, connectors, [], el.sourceline)
        for b in el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            self.binding(b, comp)
        return comp

    def against_fmu(self, connectors, variables, source: str, label: str) -> None:
        for c in connectors.values():
            where = f"{label} connector {c.name!r}"
            if c.name not in variables:
                self.add(c.line, where, f"{source} has no variable {c.name!r}")
                continue
            var, fmu_unit = variables[c.name]
            if var.causality != c.kind:
                self.add(
                    c.line,
                    where,
                    f"kind {c.kind!r} but the variable in {source} has causality {var.causality!r}",
                )
            if c.type is not None and ssp_type(var.type) != c.type:
                self.add(c.line, where, f"type {c.type} but {source} declares {var.type}")
            if c.unit is None:
                c.unit = fmu_unit  # SSP 1.0: a connector without unit has the FMU's unit
            elif self.dims.same_dimension(c.unit, fmu_unit) is False:
                self.add(
                    c.line,
                    where,
                    f"unit {c.unit!r} but {source} declares {fmu_unit or '1'!r} "
                    f"(a different dimension)",
                )

    # -- connections
    def connection(self, c, sys_name, own, elements, driven):
        se, sc = c.get("startElement"), c.get("startConnector")
        ee, ec = c.get("endElement"), c.get("endConnector")
        label = f"Connection {se or sys_name}.{sc} -> {ee or sys_name}.{ec}"
        ends = []
        for elem, conn, role in ((se, sc, "start"), (ee, ec, "end")):
            if elem is None:
                table, owner = own, f"the system {sys_name!r}"
            elif elem not in elements:
                self.add(c, label, f"{role}Element {elem!r} does not exist")
                return None
            else:
                table, owner = elements[elem], f"element {elem!r}"
            if conn not in table:
                self.add(c, label, f"{role}Connector {conn!r} is not a connector of {owner}")
                return None
            ends.append(table[conn])
        s, e = ends
        # a system's own connectors act reversed: its inputs feed elements, outputs are fed
        s_ok = s.kind in (START_KINDS if se is not None else {"input", "parameter", "inout"})
        e_ok = e.kind in (END_KINDS if ee is not None else {"output", "inout"})
        if not (s_ok and e_ok):
            self.add(
                c,
                label,
                f"connects a {s.kind} to a {e.kind}; a connection runs from an output to an input",
            )
        if s.type != e.type:
            self.add(c, label, f"connects type {s.type} to type {e.type}")
        same = self.dims.same_dimension(s.unit, e.unit)
        if same is False:
            self.add(
                c,
                label,
                f"unit {s.unit or '1'!r} does not convert to {e.unit or '1'!r} "
                f"(different dimensions)",
            )
        elif same is None:
            self.add(c, label, f"unit {s.unit!r} or {e.unit!r} is not defined")
        key = (ee, ec)
        if key in driven:
            self.add(
                c, label, f"{ee}.{ec} is already driven by the connection on line {driven[key]}"
            )
        driven[key] = c.sourceline
        return (se, sc, ee, ec)

    # -- parameter bindings
    def binding(self, b, comp: ComponentInfo) -> None:
        source = b.get("source")
        label = f"Component {comp.name!r} ParameterBinding {source or '(inline)'}"
        if b.get("type", "application/x-ssp-parameter-set") != "application/x-ssp-parameter-set":
            return
        if source is None:
            inline = b.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if inline is None:
                return
            doc = etree.ElementTree(etree.fromstring(etree.tostring(inline)))
            try:
                _xsd_check(doc, "SystemStructureParameterValues.xsd", Path("inline"))
            except SSPValidationError as exc:
                for _, _, m in exc.problems:
                    self.add(b, label, f"inline parameter set: {m}")
                return
            sub: list = []
            pset = _check_parameter_set(inline, Path("inline"), sub)
            for _, _, m in sub:
                self.add(b, label, m)
        else:
            ssv = _resolve(self.base_dir, source)
            if ssv is None:
                return
            if not ssv.is_file():
                if self.check_sources:
                    self.add(b, label, f"source {source!r} does not exist ({ssv})")
                return
            try:
                pset = validate_ssv(ssv)
            except SSPValidationError as exc:
                for ln, e, m in exc.problems:
                    self.add(b, label, f"{exc.file}:{ln}: {e}: {m}")
                return
        pdims = _Dims({k: (v, 0) for k, v in pset.units.items()})
        pdims.extra = self.dims.extra
        for p in pset.parameters.values():
            where = f"{label}: parameter {p.name!r}"
            conn = comp.connectors.get(p.name)
            if conn is None or conn.kind not in ("parameter", "input", "inout"):
                what = "no connector" if conn is None else f"a {conn.kind} connector"
                self.add(
                    b,
                    where,
                    f"component {comp.name!r} has {what} of that name; only parameters "
                    f"and inputs can be bound",
                )
                continue
            if conn.type is not None and p.type != conn.type:
                self.add(b, where, f"type {p.type} but the connector is {conn.type}")
            if p.type == "Real":
                pu, cu = pdims.get(p.unit), self.dims.get(conn.unit)
                if pu is not None and cu is not None and pu.exponents != cu.exponents:
                    self.add(
                        b,
                        where,
                        f"unit {p.unit or '1'!r} does not convert to the connector's "
                        f"{conn.unit or '1'!r}",
                    )
        comp.parameter_sets.append((source or "(inline)", pset))
