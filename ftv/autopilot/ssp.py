"""The closed-loop SSP variants and the autopilot's parameter set.

``closed-loop.ssd``, ``closed-loop-external-air.ssd`` and
``closed-loop-tabulated-map.ssd`` are the ``default``, ``external-air`` and
``tabulated-map`` variants (ftv.ssp.write) with the Controls component replaced by the
Autopilot (instance ``autopilot``): its outputs take the Controls' connections, and the
airframe's and engine's outputs it reads are connected to its inputs. Its reference inputs
are left unconnected and are no connectors (:func:`ftv.ssp.write.is_connector`: their start
values fly the packed SSP's trimmed 288 km/h cruise; ``ftv fly`` sets them per mission
segment). The parameter set ``CTAT_autopilot.ssv`` holds the gain schedule written by
``ftv autopilot design``. The engine binds its open-loop variant's set, which starts its
spools at the trim (``spool_*_0``, ftv.ssp.engine_start): its spool outputs, which the
autopilot reads, depend on no throttle input at t = 0, so no algebraic loop is solved there.

The variants are written from the open-loop .ssd files just written (so they cannot
disagree with them) and validated like every other variant.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from lxml import etree

from ..core.fmi.units import UNITS as FMI_UNITS
from ..ssp.generated import GAINS, TRIM, write_generated
from ..ssp.system import CLOSED_LOOP, SYSTEM_NAME, VARIANTS
from ..ssp.types import ssp_type
from ..ssp.validate import NS, validate_ssd
from ..ssp.write import is_connector, parameter_set_file, parameter_set_name
from .closed_loop import TRIMMED_INTEGRATORS, trimmed_integrators

#: closed-loop variant -> the open-loop .ssd it is written from (ftv/data/ctat/system.toml)
CLOSED_LOOP_VARIANTS = {name: VARIANTS[base].file for name, base in CLOSED_LOOP.open_loop.items()}
AUTOPILOT_SSV = CLOSED_LOOP.parameter_set
#: feedback connections (startElement, startConnector) -> autopilot input of the same name
FEEDBACK = CLOSED_LOOP.feedback
GENERATION_TOOL = "ftv-cosim (ftv.autopilot.ssp)"
PROVENANCE_NS = "urn:ftv-cosim:ssp:provenance"


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _fmu_variables(fmu: Path):
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    return md, [
        v
        for v in md.modelVariables
        if v.causality in ("input", "output", "parameter", "calculatedParameter")
    ]


def _unit_el(name: str):
    exps, factor, offset = FMI_UNITS[name]
    u = etree.Element(_q("ssc", "Unit"), name=name)
    attrs = {k: str(e) for k, e in exps.items()}
    if factor != 1.0:
        attrs["factor"] = repr(factor)
    if offset != 0.0:
        attrs["offset"] = repr(offset)
    etree.SubElement(u, _q("ssc", "BaseUnit"), attrs)
    return u


def closed_loop_tree(open_loop_ssd: Path, autopilot_fmu: Path, variant: str):
    """The closed-loop .ssd as an lxml tree, from an open-loop one."""
    tree = etree.parse(str(open_loop_ssd))
    root = tree.getroot()
    root.set("name", f"{SYSTEM_NAME}-{variant}")
    desc = root.get("description", "CTAT") + ", flown by the autopilot (closed loop)"
    root.set("description", desc)
    root.set("generationTool", GENERATION_TOOL)
    system = root.find("ssd:System", NS)
    system.set("description", desc)
    elements = system.find("ssd:Elements", NS)
    old = elements.find(f"ssd:Component[@name='{CLOSED_LOOP.replaces}']", NS)
    md, variables = _fmu_variables(autopilot_fmu)
    comp = etree.Element(
        _q("ssd", "Component"), name=CLOSED_LOOP.instance, type="application/x-fmu-sharedlibrary",
        source=f"resources/{autopilot_fmu.name}", implementation="CoSimulation",
        description=md.description or "",
    )  # fmt: skip
    conns = etree.SubElement(comp, _q("ssd", "Connectors"))
    units = set()
    driven = {name for _, name in FEEDBACK}
    for v in variables:
        if not is_connector(v.causality, v.name, driven):
            continue
        c = etree.SubElement(conns, _q("ssd", "Connector"), name=v.name, kind=v.causality)
        if v.description:
            c.set("description", v.description)
        typ = ssp_type(v.type)  # (an FMI 3.0 edition's Float64 is an ssc:Real)
        t = etree.SubElement(c, _q("ssc", typ))
        if typ == "Real" and v.unit:
            t.set("unit", v.unit)
            units.add(v.unit)
    pb = etree.SubElement(comp, _q("ssd", "ParameterBindings"))
    base = VARIANTS[CLOSED_LOOP.open_loop[variant]]
    etree.SubElement(
        pb,
        _q("ssd", "ParameterBinding"),
        source=parameter_set_file(base, CLOSED_LOOP.instance),
        description=f"{parameter_set_name(base)}: gain schedule and outer loops",
    )
    elements.replace(old, comp)
    connections = system.find("ssd:Connections", NS)
    for c in connections.findall("ssd:Connection", NS):
        if c.get("startElement") == CLOSED_LOOP.replaces:
            c.set("startElement", CLOSED_LOOP.instance)
    for elem, name in FEEDBACK:
        etree.SubElement(
            connections,
            _q("ssd", "Connection"),
            startElement=elem,
            startConnector=name,
            endElement=CLOSED_LOOP.instance,
            endConnector=name,
        )
    ssd_units = root.find("ssd:Units", NS)
    have = {u.get("name") for u in ssd_units}
    for name in sorted(units - have):
        ssd_units.append(_unit_el(name))
    items = sorted(ssd_units, key=lambda u: u.get("name"))
    for u in items:
        ssd_units.remove(u)
    for u in items:
        ssd_units.append(u)
    return tree


def write_closed_loop_variants(ssp_dir: Path, fmu_dir: Path) -> list[Path]:
    """Copy Autopilot.fmu into ``ssp_dir/resources`` and write the closed-loop .ssd files
    (the autopilot's parameter set must exist: ``ftv autopilot design``)."""
    ssp_dir, fmu_dir = Path(ssp_dir), Path(fmu_dir)
    src = fmu_dir / f"{CLOSED_LOOP.model}.fmu"
    if not src.is_file():
        raise FileNotFoundError(f"{src} is missing; build it with `python build_fmus.py`")
    if not (ssp_dir / AUTOPILOT_SSV).is_file():
        raise FileNotFoundError(
            f"{ssp_dir / AUTOPILOT_SSV} is missing; write it with `ftv autopilot design "
            f"--out {ssp_dir / AUTOPILOT_SSV}`"
        )
    dest = ssp_dir / "resources" / src.name
    shutil.copy2(src, dest)
    # the integrators as bound (a first write: none), then as solved on the variants written
    units = {v.name: v.unit for v in _fmu_variables(dest)[1]}
    _name_autopilot_sets(ssp_dir, _bound_integrators(ssp_dir), units)
    out = []
    for variant, base in CLOSED_LOOP_VARIANTS.items():
        tree = closed_loop_tree(ssp_dir / base, dest, variant)
        path = ssp_dir / f"{variant}.ssd"
        data = etree.tostring(tree, xml_declaration=True, encoding="UTF-8", pretty_print=True)
        write_generated(path, data, TRIM)
        validate_ssd(path)
        out.append(path)
    _name_autopilot_sets(ssp_dir, _solved_integrators(ssp_dir), units)
    return out


def _own_set(variant: str) -> str | None:
    """The autopilot's set file of closed-loop ``variant`` when it is not AUTOPILOT_SSV
    (the default's, the design's own file: its trim is the design point, where the
    integrators are at their start 0, measured 3e-11 m and 5e-13 rad.s)."""
    file = parameter_set_file(VARIANTS[CLOSED_LOOP.open_loop[variant]], CLOSED_LOOP.instance)
    return None if file == AUTOPILOT_SSV else file


def _bound_integrators(ssp_dir: Path) -> dict[str, dict[str, float]]:
    """variant -> the integrators its own autopilot set binds now (none if not written)."""
    from ..ssp.engine_start import written_reals

    names = [f"{n}_0" for n in TRIMMED_INTEGRATORS]
    out = {}
    for variant in CLOSED_LOOP_VARIANTS:
        file = _own_set(variant)
        if file is not None and (ssp_dir / file).is_file():
            got = written_reals(ssp_dir / file)
            out[variant] = {n: got[n] for n in names if n in got}
    return out


def _solved_integrators(ssp_dir: Path) -> dict[str, dict[str, float]]:
    """variant -> the integrators at its trim (ftv.autopilot.closed_loop.trimmed_integrators,
    on the variant as written); a variant whose solve fails or leaves a derivative above
    1e-8 is left at the integrators' start, with a warning naming it."""
    import warnings

    from ..master.errors import MasterError
    from ..master.system import CoSimSystem

    out = {}
    for variant in (v for v in CLOSED_LOOP_VARIANTS if _own_set(v) is not None):
        try:
            with CoSimSystem(ssp_dir, variant) as s:
                xi, residual = trimmed_integrators(s)
        except MasterError as exc:
            xi, residual = {}, f"the solve failed ({exc})"
        if not (isinstance(residual, float) and residual < 1e-8):
            why = residual if isinstance(residual, str) else (
                f"the integrators alone leave a state derivative of {residual:.3g} (SI) at "
                "the bound start: it is no trim of the variant")  # fmt: skip
            warnings.warn(
                f"{variant}: the autopilot's integrators at the trim: {why}; they are left "
                "at their start 0 (the closed loop then leaves its start; build with the "
                "trimmed variants: `python build_fmus.py`)",
                stacklevel=3,
            )
            continue
        out[variant] = {f"{n}_0": v for n, v in xi.items()}
    return out


def _name_autopilot_sets(ssp_dir: Path, integrators: dict, units: dict) -> None:
    """The autopilot's set (AUTOPILOT_SSV) under each closed-loop variant's one set name,
    that of its open-loop variant (``CTAT``, ``CTAT-external-air``: ftv.ssp.write's
    parameter_set_name), in that name's file: every .ssv a variant binds names one set
    (Ecos applies the sets of one name; issue 29); with the variant's ``integrators``
    (``{"xi_V_0": m, ...}``, FMU ``units`` by name) at its trim, so that it starts level."""
    blank = etree.XMLParser(remove_blank_text=True)  # so that the added lines are indented
    for variant, base in CLOSED_LOOP.open_loop.items():
        tree = etree.parse(str(ssp_dir / AUTOPILOT_SSV), blank)
        root = tree.getroot()
        root.set("name", parameter_set_name(VARIANTS[base]))
        file = parameter_set_file(VARIANTS[base], CLOSED_LOOP.instance)
        if file != AUTOPILOT_SSV:
            _add_integrators(root, integrators.get(variant, {}), units, variant)
        data = etree.tostring(tree, xml_declaration=True, encoding="UTF-8", pretty_print=True)
        write_generated(ssp_dir / file, data, GAINS)


def _add_integrators(root, values: dict[str, float], units: dict, variant: str) -> None:
    params = root.find("ssv:Parameters", NS)
    src = f"ftv.autopilot.closed_loop.trimmed_integrators on {variant}"
    for name, value in values.items():
        desc = f"initial integrator at the trim of {variant}: the autopilot's commands are "
        p = etree.SubElement(params, _q("ssv", "Parameter"), name=name,
                             description=f"{desc}its trim's (source: {src})")  # fmt: skip
        etree.SubElement(p, _q("ssv", "Real"), value=repr(float(value)), unit=units[name])
    ssv_units = root.find("ssv:Units", NS)
    have = {u.get("name") for u in ssv_units}
    for unit in sorted({units[n] for n in values} - have):
        ssv_units.append(_unit_el(unit))
    for u in sorted(ssv_units, key=lambda u: u.get("name")):
        ssv_units.append(u)  # (moved: in name order)


def _flown(schedule_json: str) -> str:
    """The schedule's text without the path of the SSP it was designed on (a record of the
    design, not flown: a design on another copy of the same system flies the same)."""
    data = json.loads(schedule_json)
    data.get("design", {}).pop("ssp", None)
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def write_autopilot_ssv(path: Path, schedule_json: str, loops) -> Path:
    """The parameter set CTAT_autopilot.ssv: the gain schedule and the outer loops."""
    ssv, ssc = NS["ssv"], NS["ssc"]
    root = etree.Element(
        f"{{{ssv}}}ParameterSet", nsmap={"ssv": ssv, "ssc": ssc, "ftv": PROVENANCE_NS},
        version="1.0", name=parameter_set_name(VARIANTS["default"]),
        description="CTAT autopilot gain schedule (LQR on the FMU system's linearisation) "
                    "and outer loops, for autopilot (Autopilot.fmu)",
        generationTool=GENERATION_TOOL,
    )  # fmt: skip
    params = etree.SubElement(root, f"{{{ssv}}}Parameters")
    src = "written by `ftv autopilot design` (ftv.autopilot.design)"
    rows = [
        ("gain_schedule", "String", schedule_json, None,
         "gain schedule: trims and LQR gains at the design speeds (weights inside)"),
        ("tau_h", "Real", loops.tau_h, "s", "altitude-hold time constant (design choice)"),
        ("tau_psi", "Real", loops.tau_psi, "s", "heading-hold time constant (design choice)"),
        ("gamma_max", "Real", loops.gamma_max, "rad",
         "largest commanded flight-path angle (T/W = 0.84 leaves about 0.84 - D/W for sin gamma)"),
        ("phi_max", "Real", loops.phi_max, "rad", "largest commanded bank (design choice)"),
        ("accel_max", "Real", loops.accel_max, "m/s2",
         "largest rate of the speed command (design choice, well inside thrust/weight 0.84)"),
        ("gamma_rate_max", "Real", loops.gamma_rate_max, "rad/s",
         "largest rate of the flight-path command (design choice)"),
        ("phi_rate_max", "Real", loops.phi_rate_max, "rad/s",
         "largest rate of the bank command (design choice)"),
    ]  # fmt: skip
    from ..core.autopilot import default_schedule_text
    from ..ssp.generated import differences

    carried = default_schedule_text()  # what the Autopilot FMU flies with gain_schedule ""
    if carried and not differences(_flown(carried), _flown(schedule_json), GAINS):
        rows = rows[1:]  # no String parameter on the main path (issue 29)
    used = set()
    for name, typ, value, unit, desc in rows:
        p = etree.SubElement(
            params, f"{{{ssv}}}Parameter", name=name, description=f"{desc} (source: {src})"
        )
        attrs = {"value": repr(float(value)) if typ == "Real" else str(value)}
        if unit:
            attrs["unit"] = unit
            used.add(unit)
        etree.SubElement(p, f"{{{ssv}}}{typ}", attrs)
    if used:
        units = etree.SubElement(root, f"{{{ssv}}}Units")
        for name in sorted(used):
            units.append(_unit_el(name))
    data = etree.tostring(
        etree.ElementTree(root), xml_declaration=True, encoding="UTF-8", pretty_print=True
    )
    write_generated(path, data, GAINS)  # tracked in the repository: ftv.ssp.generated
    return path
