"""Read an SSP 1.0 system structure (.ssd) and its parameter sets (.ssv) into plain data.

Only the flat subset the CTAT system uses is read: components at the top level of the
system, connections between their connectors, parameter bindings on the components
(sources relative to the archive root, SSP 1.0 ``sourceBase="SSD"`` default resolved
from the .ssd's folder). Anything else raises SSDError naming the file and line.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")


class SSDError(ValueError):
    """A system structure or parameter file that is malformed or inconsistent."""


@dataclass
class Connector:
    name: str
    kind: str
    type: str = "Real"
    unit: str | None = None


@dataclass
class Component:
    name: str
    source: str
    connectors: dict[str, Connector] = field(default_factory=dict)
    parameter_sets: list[Path] = field(default_factory=list)
    line: int = 0


@dataclass
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    line: int = 0


@dataclass
class SystemStructure:
    name: str
    path: Path
    components: dict[str, Component]
    connections: list[Connection]
    start_time: float = 0.0
    stop_time: float | None = None


@dataclass
class ParameterValue:
    name: str
    type: str
    value: object
    unit: str | None = None


def _parse(path: Path):
    try:
        return etree.parse(str(path))
    except OSError:
        raise SSDError(f"{path}: file not found") from None
    except etree.XMLSyntaxError as exc:
        raise SSDError(f"{path}:{exc.lineno}: not well-formed XML: {exc.msg}") from None


def read_ssd(path: str | Path, root: str | Path | None = None) -> SystemStructure:
    """Parse ``path`` (.ssd). ``root`` is the archive root for resolving sources."""
    path = Path(path)
    root = Path(root) if root is not None else path.parent
    doc = _parse(path).getroot()
    if etree.QName(doc).localname != "SystemStructureDescription":
        raise SSDError(f"{path}:{doc.sourceline}: root element is not SystemStructureDescription")
    system = doc.find("ssd:System", NS)
    if system is None:
        raise SSDError(f"{path}: no <ssd:System> element")
    components: dict[str, Component] = {}
    for el in system.iterfind("ssd:Elements/*", NS):
        tag = etree.QName(el).localname
        if tag != "Component":
            raise SSDError(
                f"{path}:{el.sourceline}: <{tag}> is not supported: the master runs flat systems "
                "of FMU components"
            )
        name, source = el.get("name"), el.get("source")
        if not name or not source:
            raise SSDError(f"{path}:{el.sourceline}: component without name or source")
        if name in components:
            raise SSDError(f"{path}:{el.sourceline}: component {name!r} defined twice")
        comp = Component(name, source, line=el.sourceline)
        for c in el.iterfind("ssd:Connectors/ssd:Connector", NS):
            ctype, unit = "Real", None
            for t in _TYPES:
                te = c.find(f"ssc:{t}", NS)
                if te is not None:
                    ctype, unit = t, te.get("unit")
            comp.connectors[c.get("name")] = Connector(c.get("name"), c.get("kind"), ctype, unit)
        for pb in el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            src = pb.get("source")
            if src is None:
                raise SSDError(
                    f"{path}:{pb.sourceline}: inline ParameterValues are not supported; "
                    "reference an .ssv file with source="
                )
            if pb.get("prefix"):
                raise SSDError(f"{path}:{pb.sourceline}: parameter binding prefixes unsupported")
            base = path.parent if pb.get("sourceBase", "SSD") == "SSD" else root
            comp.parameter_sets.append((base / src).resolve())
        components[name] = comp
    connections = []
    for c in system.iterfind("ssd:Connections/ssd:Connection", NS):
        conn = Connection(
            c.get("startElement"),
            c.get("startConnector"),
            c.get("endElement"),
            c.get("endConnector"),
            c.sourceline,
        )
        for elem, con in (
            (conn.start_element, conn.start_connector),
            (conn.end_element, conn.end_connector),
        ):
            if elem is None:
                raise SSDError(
                    f"{path}:{c.sourceline}: connections to the system's own connectors are not "
                    "supported; connect component to component"
                )
            if elem not in components:
                raise SSDError(
                    f"{path}:{c.sourceline}: connection names component {elem!r}, which the "
                    f"system does not have (components: {sorted(components)})"
                )
            if con not in components[elem].connectors:
                raise SSDError(
                    f"{path}:{c.sourceline}: connection names connector {elem}.{con}, which "
                    f"does not exist (connectors of {elem}: {sorted(components[elem].connectors)})"
                )
        connections.append(conn)
    start, stop = 0.0, None
    de = doc.find("ssd:DefaultExperiment", NS)
    if de is not None:
        start = float(de.get("startTime", 0.0))
        stop = float(de.get("stopTime")) if de.get("stopTime") else None
    return SystemStructure(doc.get("name", path.stem), path, components, connections, start, stop)


def read_ssv(path: str | Path) -> list[ParameterValue]:
    """Parse a parameter set (.ssv) into a list of ParameterValue."""
    path = Path(path)
    doc = _parse(path).getroot()
    out = []
    for p in doc.iterfind("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        for t in _TYPES:
            te = p.find(f"ssv:{t}", NS)
            if te is None:
                continue
            raw = te.get("value")
            try:
                if t == "Real":
                    val = float(raw)
                elif t == "Integer":
                    val = int(raw)
                elif t == "Boolean":
                    if raw not in ("true", "false", "1", "0"):
                        raise ValueError(raw)
                    val = raw in ("true", "1")
                else:
                    val = raw
            except (TypeError, ValueError):
                raise SSDError(
                    f"{path}:{te.sourceline}: parameter {name!r}: {raw!r} is not a valid {t}"
                ) from None
            out.append(ParameterValue(name, t, val, te.get("unit")))
            break
        else:
            raise SSDError(f"{path}:{p.sourceline}: parameter {name!r} has no typed value")
    return out
