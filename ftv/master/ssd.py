"""Read an SSP 1.0 system structure (.ssd) and its parameter sets (.ssv) into plain data.

Only the flat subset the CTAT system uses is read: components at the top level of the
system, connections between their connectors, parameter bindings on the components
(sources relative to the archive root, SSP 1.0 ``sourceBase="SSD"`` default resolved
from the .ssd's folder).

Every file is treated as untrusted: it is parsed without entity expansion or network
access (a DOCTYPE is refused), larger than :data:`MAX_FILE_BYTES` is refused, it must
conform to the SSP 1.0 schema (the normative XSDs fmpy ships), and then to what the
master can run. Every problem raises :class:`SSDError` with a one-line message naming
the file, the line and the element: ``path:line: <ssd:Element name>: what is wrong``.

Step 2 of loading (:mod:`.load`): :func:`read_ssd`, then :func:`read_parameter_sets`.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..messages import one_line as _one_line
from .errors import MasterError
from .paths import inside

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
_PREFIX = {uri: prefix for prefix, uri in NS.items()}
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
#: an .ssd or .ssv larger than this is refused (64 MiB)
MAX_FILE_BYTES = 64 * 1024**2
#: a system with more components than this is refused
MAX_COMPONENTS = 1000
#: the component type the master runs (SSP 1.0: the default of Component/@type)
FMU_TYPE = "application/x-fmu-sharedlibrary"


# lxml and ftv.ssp.validate (the SSP schemas) are imported by the functions that parse a
# file: a load whose structure and parameter sets the cache of validated descriptions
# holds parses none, and imports neither (~25 M instructions; tests/test_lazy_imports.py)
@functools.cache
def _parser():
    """The hardened parser: no entity resolved, no DTD loaded, no network, size limits."""
    from lxml import etree

    return etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False,
                           load_dtd=False)  # fmt: skip


class SSDError(ValueError):
    """A system structure or parameter file that is malformed or inconsistent."""


@dataclass
class Connector:
    name: str
    kind: str
    type: str = "Real"
    unit: str | None = None
    line: int = 0
    #: the .ssd gives the type (else ``type`` is the default "Real": the FMU's type holds)
    typed: bool = True


@dataclass
class Component:
    name: str
    source: str
    connectors: dict[str, Connector] = field(default_factory=dict)
    parameter_sets: list[Path] = field(default_factory=list)
    line: int = 0
    #: the line of each ParameterBinding, in the order of parameter_sets
    binding_lines: list[int] = field(default_factory=list)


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
    #: where the value comes from (the .ssv and the line of its typed element)
    file: Path | None = None
    line: int = 0

    @property
    def origin(self) -> str:
        return f"{self.file}:{self.line}" if self.file is not None else "parameter value"


def _short(text: str) -> str:
    """``{namespace}Local`` -> ``ssd:Local`` in lxml's messages."""
    for uri, prefix in _PREFIX.items():
        text = text.replace("{" + uri + "}", prefix + ":")
    return text


def _label(el) -> str:
    """``<ssd:Component name='x'>``: the element as a message names it."""
    from lxml import etree

    tag = _short(f"{{{etree.QName(el).namespace}}}{etree.QName(el).localname}")
    name = el.get("name")
    return f"<{tag}{f' name={name!r}' if name is not None else ''}>"


def _parse(path: Path):
    from lxml import etree

    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise SSDError(f"{path}: file not found") from None
    except OSError as exc:
        raise SSDError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if not path.is_file():
        raise SSDError(f"{path}: not a regular file")
    if size > MAX_FILE_BYTES:
        raise SSDError(
            f"{path}: {size} bytes, more than the limit of {MAX_FILE_BYTES} for an SSP file; "
            "refusing to read it"
        )
    try:
        tree = etree.parse(str(path), _parser())
    except OSError as exc:
        raise SSDError(f"{path}: cannot read: {_one_line(exc)}") from None
    except etree.XMLSyntaxError as exc:
        raise SSDError(f"{path}:{exc.lineno}: not well-formed XML: {_one_line(exc.msg)}") from None
    except etree.LxmlError as exc:  # pragma: no cover - other parser failures
        raise SSDError(f"{path}: cannot parse: {_one_line(exc)}") from None
    if tree.docinfo.doctype:
        raise SSDError(
            f"{path}:1: a DOCTYPE declaration ({_one_line(tree.docinfo.doctype)[:60]}) is not "
            "allowed in an SSP file (entities are not expanded); remove it"
        )
    return tree


def _schema_check(tree, path: Path, schema_name: str) -> None:
    """Raise SSDError (one line: the first problem, and how many more) if ``tree`` does
    not conform to the SSP 1.0 schema ``schema_name``."""
    from lxml import etree

    from ..ssp.validate import ssp_schema  # the SSP 1.0 XSDs fmpy ships, parsed once

    try:
        schema = ssp_schema(schema_name)
    except (OSError, etree.LxmlError):  # pragma: no cover - fmpy without its schemas
        return
    if schema.validate(tree):
        return
    errors = list(schema.error_log)
    first = errors[0]
    more = f" (and {len(errors) - 1} more problems)" if len(errors) > 1 else ""
    raise SSDError(
        f"{path}:{first.line}: does not conform to the SSP 1.0 schema ({schema_name}): "
        f"{_one_line(_short(first.message))}{more}"
    )


def _float_attr(path: Path, el, attr: str) -> float | None:
    raw = el.get(attr)
    if raw is None:
        return None
    try:
        value = float(raw)
    except ValueError:
        raise SSDError(
            f"{path}:{el.sourceline}: {_label(el)}: {attr}={raw!r} is not a number"
        ) from None
    if not math.isfinite(value):
        raise SSDError(f"{path}:{el.sourceline}: {_label(el)}: {attr}={raw!r} is not finite")
    return value


def _keyed(cache, kind: str, path: Path, root: Path | None) -> tuple[bytes, str] | None:
    """(the bytes of ``path``, their key in the cache of validated descriptions, with the
    file's place in the SSP ``root``), or None (no cache, or a file :func:`_parse` is to
    refuse)."""
    if cache is None:
        return None
    try:
        if not path.is_file() or path.stat().st_size > MAX_FILE_BYTES:
            return None
        data = path.read_bytes()
    except OSError:
        return None
    where = "" if root is None else os.path.relpath(path.absolute(), root.absolute())
    return data, cache.key(where.encode("utf-8", "surrogateescape") + b"\0" + data, kind)


def _keep(cache, keyed, path: Path, obj) -> None:
    """Keep ``obj`` read from ``path`` under ``keyed``'s key if the file still has the
    bytes keyed (the bytes validated are the bytes keyed)."""
    try:
        if path.read_bytes() == keyed[0]:
            cache.put(keyed[1], obj)
    except OSError:
        pass


def read_ssd(path: str | Path, root: str | Path | None = None, cache=None) -> SystemStructure:
    """Parse ``path`` (.ssd). ``root`` is the archive root for resolving sources.
    ``cache``: a :class:`~.description_cache.DescriptionCache` the structure is taken
    from (by the file's bytes and place) or kept in once it passed every check."""
    path = Path(path)
    root = Path(root) if root is not None else path.parent
    keyed = _keyed(cache, "ssd", path, root)
    got = None if keyed is None else cache.get(keyed[1])
    kept = None if got is None else _rebased(got[0], path, root)
    if kept is not None:
        return kept
    if got is not None:  # (not a structure: not written by a load)
        cache.discard(keyed[1])
    structure = _read_ssd(path, root)
    if keyed is not None:
        _keep(cache, keyed, path, _relative(structure, root))
    return structure


def _relative(structure: SystemStructure, root: Path) -> SystemStructure:
    """``structure`` as kept: its parameter sets relative to ``root``, no path."""
    base = root.absolute()
    comps = {n: replace(c, parameter_sets=[os.path.relpath(p, base) for p in c.parameter_sets])
             for n, c in structure.components.items()}  # fmt: skip
    return replace(structure, path=None, components=comps)


def _rebased(kept, path: Path, root: Path) -> SystemStructure | None:
    """A kept structure (:func:`_relative`) read from ``path`` in the SSP ``root``; None
    if ``kept`` is not one."""
    if not isinstance(kept, SystemStructure) or not isinstance(kept.components, dict):
        return None
    base = root.absolute()
    comps = {}
    for n, c in kept.components.items():
        if not isinstance(c, Component) or not all(isinstance(p, str) for p in c.parameter_sets):
            return None
        comps[n] = replace(c, parameter_sets=[Path(os.path.normpath(base / p))
                                              for p in c.parameter_sets])  # fmt: skip
    return replace(kept, path=path, components=comps)


def _read_ssd(path: Path, root: Path) -> SystemStructure:
    """:func:`read_ssd`'s parsing and checking."""
    from lxml import etree

    tree = _parse(path)
    doc = tree.getroot()
    if etree.QName(doc).localname != "SystemStructureDescription":
        raise SSDError(f"{path}:{doc.sourceline}: root element is not SystemStructureDescription")
    _schema_check(tree, path, "SystemStructureDescription.xsd")
    system = doc.find("ssd:System", NS)
    if system is None:
        raise SSDError(f"{path}: no <ssd:System> element")
    components: dict[str, Component] = {}
    for el in system.iterfind("ssd:Elements/*", NS):
        comp = _component(path, root, el, components)
        components[comp.name] = comp
    connections = [
        _connection(path, c, components)
        for c in system.iterfind("ssd:Connections/ssd:Connection", NS)
    ]
    start, stop = _default_experiment(path, doc)
    return SystemStructure(doc.get("name", path.stem), path, components, connections, start, stop)


def _component(path: Path, root: Path, el, components: dict[str, Component]) -> Component:
    """One ``<ssd:Component>`` with its connectors and parameter bindings, checked."""
    from lxml import etree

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
    if "." in name or any(ord(ch) < 32 for ch in name):
        raise SSDError(
            f"{path}:{el.sourceline}: {_label(el)}: a component name may not contain '.' "
            "or control characters (the master addresses variables as component.variable)"
        )
    ctype = el.get("type", FMU_TYPE)
    if ctype != FMU_TYPE:
        raise SSDError(
            f"{path}:{el.sourceline}: {_label(el)}: type {ctype!r} is not supported; the "
            f"master runs FMUs ({FMU_TYPE})"
        )
    if len(components) >= MAX_COMPONENTS:
        raise SSDError(f"{path}:{el.sourceline}: more than {MAX_COMPONENTS} components; refusing")
    comp = Component(name, source, line=el.sourceline)
    for c in el.iterfind("ssd:Connectors/ssd:Connector", NS):
        cname = c.get("name")
        if cname in comp.connectors:
            raise SSDError(
                f"{path}:{c.sourceline}: {_label(c)} of component {name!r} is defined twice"
            )
        ctype, unit, typed = "Real", None, False
        for t in _TYPES:
            te = c.find(f"ssc:{t}", NS)
            if te is not None:
                ctype, unit, typed = t, te.get("unit"), True
        comp.connectors[cname] = Connector(cname, c.get("kind"), ctype, unit, c.sourceline, typed)
    for pb in el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        comp.parameter_sets.append(_binding(path, root, pb))
        comp.binding_lines.append(pb.sourceline)
    return comp


def _binding(path: Path, root: Path, pb) -> Path:
    """The .ssv file a ``<ssd:ParameterBinding>`` references (a relative path)."""
    src = pb.get("source")
    if src is None:
        raise SSDError(
            f"{path}:{pb.sourceline}: inline ParameterValues are not supported; "
            "reference an .ssv file with source="
        )
    if pb.get("prefix"):
        raise SSDError(f"{path}:{pb.sourceline}: parameter binding prefixes unsupported")
    if "://" in src or src.startswith(("file:", "/")) or "\\" in src or "\0" in src:
        raise SSDError(
            f"{path}:{pb.sourceline}: <ssd:ParameterBinding source={src!r}>: give a "
            "path relative to the .ssd (the .ssv files are part of the SSP)"
        )
    base = path.parent if pb.get("sourceBase", "SSD") == "SSD" else root
    return Path(os.path.normpath(base.absolute() / src))


def _connection(path: Path, c, components: dict[str, Component]) -> Connection:
    """One ``<ssd:Connection>`` between connectors of two of ``components``."""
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
    return conn


def _default_experiment(path: Path, doc) -> tuple[float, float | None]:
    """(startTime, stopTime or None) of ``<ssd:DefaultExperiment>`` (SSP 1.0 default 0)."""
    de = doc.find("ssd:DefaultExperiment", NS)
    if de is None:
        return 0.0, None
    start = _float_attr(path, de, "startTime")
    start = 0.0 if start is None else start
    stop = _float_attr(path, de, "stopTime")
    if stop is not None and not stop > start:
        raise SSDError(
            f"{path}:{de.sourceline}: <ssd:DefaultExperiment>: stopTime {stop!r} is not "
            f"after startTime {start!r}"
        )
    return start, stop


def read_ssv(path: str | Path, cache=None) -> list[ParameterValue]:
    """Parse a parameter set (.ssv) into a list of ParameterValue (with file and line).
    ``cache``: as :func:`read_ssd`'s (by the file's bytes)."""
    path = Path(path)
    keyed = _keyed(cache, "ssv", path, None)
    got = None if keyed is None else cache.get(keyed[1])
    if got is not None and isinstance(got[0], list):
        try:
            return [ParameterValue(n, t, v, u, path, ln) for n, t, v, u, ln in got[0]]
        except (TypeError, ValueError):
            cache.discard(keyed[1])
    values = _read_ssv(path)
    if keyed is not None:
        _keep(cache, keyed, path, [(v.name, v.type, v.value, v.unit, v.line) for v in values])
    return values


def _read_ssv(path: Path) -> list[ParameterValue]:
    """:func:`read_ssv`'s parsing and checking."""
    from lxml import etree

    from ..ssp.validate import check_unit_table, parse_unit_definitions

    tree = _parse(path)
    doc = tree.getroot()
    if etree.QName(doc).localname != "ParameterSet":
        raise SSDError(f"{path}:{doc.sourceline}: root element is not ssv:ParameterSet")
    _schema_check(tree, path, "SystemStructureParameterValues.xsd")
    # a unit the file defines must mean what its name means (a 'g' defined as 1 kg would
    # have been converted by the name, the file's own definition never read)
    problems: list = []
    check_unit_table(parse_unit_definitions(doc.find("ssv:Units", NS)), problems)
    if problems:
        line, el, what = problems[0]
        raise SSDError(f"{path}:{line}: <ssv:Units> {el}: {what}")
    out = []
    seen: set[str] = set()
    for p in doc.iterfind("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        if name in seen:
            raise SSDError(f"{path}:{p.sourceline}: parameter {name!r} is given twice")
        seen.add(name)
        for t in _TYPES:
            te = p.find(f"ssv:{t}", NS)
            if te is None:
                continue
            raw = te.get("value")
            try:
                if t == "Real":
                    val = float(raw)
                    if not math.isfinite(val):
                        raise ValueError(raw)
                elif t == "Integer":
                    val = int(raw)
                elif t == "Boolean":
                    if raw not in ("true", "false", "1", "0"):
                        raise ValueError(raw)
                    val = raw in ("true", "1")
                else:
                    val = raw
            except (TypeError, ValueError):
                what = "a finite Real" if t == "Real" else f"a valid {t}"
                raise SSDError(
                    f"{path}:{te.sourceline}: parameter {name!r}: {raw!r} is not {what}"
                ) from None
            out.append(ParameterValue(name, t, val, te.get("unit"), path, te.sourceline))
            break
        else:
            raise SSDError(f"{path}:{p.sourceline}: parameter {name!r} has no typed value")
    return out


def read_parameter_sets(structure: SystemStructure, root: Path, cache=None) -> dict[str, list]:
    """component -> the ParameterValues of its bound .ssv files, in binding order; every
    .ssv must lie inside the SSP (``root``) and exist (``cache``: :func:`read_ssv`'s)."""
    out = {}
    for name, decl in structure.components.items():
        for i, ssv in enumerate(decl.parameter_sets):
            line = decl.binding_lines[i] if i < len(decl.binding_lines) else decl.line
            if not inside(ssv, root):
                raise SSDError(
                    f"{structure.path}:{line}: <ssd:ParameterBinding> of component "
                    f"{decl.name!r}: {ssv} is outside the SSP ({root})"
                )
        values = []
        for ssv in decl.parameter_sets:
            if not ssv.is_file():
                raise MasterError(f"parameter set {ssv} not found (referenced by {structure.path})")
            values += read_ssv(ssv, cache)
        out[name] = values
    return out
