"""An SSP variant as a cofmupy configuration (cofmupy 1.0.0 reads no SSP).

cofmupy (IRT Saint Exupery) runs FMUs from a JSON configuration: ``fmus`` (``id``,
``path``, ``initialization``: values set before initialisation), ``connections`` (one
``source`` output to a list of ``target`` inputs) and ``cosim_method``. This module writes
that configuration from the SSP's .ssd of one variant, read and checked as our master
reads it (:class:`~.system.CoSimSystem`): the FMUs (paths to the SSP's own files, an
archive unpacked into the output folder), the connections, and as ``initialization``

* every value of the parameter sets the variant binds (converted to the FMU's unit), and
* with ``start_inputs`` (default) every input's value at the start point: the system
  initialised as our master does it (parameter sets applied, the connected values
  propagated at the start time, algebraic loops solved), i.e. the inputs our master
  steps from. cofmupy reads no output before its first step: without these it starts
  every input at 0.0 (``start_inputs=False`` gives that configuration).

What cofmupy 1.0.0 cannot take is refused with :class:`CofmupyConfigError` naming it
rather than written (:data:`_CALLS`). An FMI 2.0 FMU: it sets every ``initialization``
value and every input with ``fmi2SetReal`` and reads every output with ``fmi2GetReal``
(so a Boolean, Integer or String input or output would fail there). An FMI 3.0 FMU: it
sets an ``initialization`` value with the setter of its type (an Enumeration has none),
an input with ``fmi3SetFloat64`` (``fmi3SetBoolean`` for a Boolean) and reads every output
with ``fmi3GetFloat64``. A bound value of a type it cannot set (an FMI 2.0 Boolean,
Integer, Enumeration or String; an FMI 3.0 Enumeration) is left out of the configuration
when it equals the FMU's start value (the start holds it; a log line says so) and refused,
naming it, when it differs. It passes connected values unconverted (so the two ends of a
connection must have one unit).

Its master (``cofmupy.master.DefaultMaster``, non-iterative): the FMUs are stepped
group by group in the topological order of the connection graph's strongly connected
components; a group's inputs from earlier groups already hold this step's new outputs
(Gauss-Seidel between groups), the FMUs inside a group step on each other's outputs of
the previous step (Jacobi).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from ..ssp.archive import extract_ssp
from ..units import canonical
from .errors import MasterError
from .ssd import read_parameter_sets as parameter_sets
from .system import CoSimSystem
from .values import typed
from .variables import unit_of

#: the cofmupy release whose configuration format and FMI calls this module follows
COFMUPY_VERSION = "1.0.0"
_LOG = logging.getLogger(__name__)


class CofmupyConfigError(MasterError):
    """The system uses something cofmupy 1.0.0 cannot run (the message names it)."""


def _unit(var) -> str:
    return canonical(unit_of(var) or "1")


#: what cofmupy 1.0.0 calls per FMI version (cofmupy/wrappers.py, Fmu2Handler and
#: Fmu3Handler): the types it sets as an ``initialization`` value, sets as an input
#: (before every step, every input of every FMU) and reads as an output
_CALLS = {
    "2.0": {
        "initialization": {"Real"},
        "input": {"Real"},
        "output": {"Real"},
        "how": "fmi2SetReal and fmi2GetReal only",
    },
    "3.0": {  # initialization: fmi3Set<type> by the variable's type
        "initialization": {"Float32", "Float64", "Boolean", "String"}
        | {f"{u}Int{n}" for u in ("", "U") for n in (8, 16, 32, 64)},
        "input": {"Float64", "Boolean"},
        "output": {"Float64"},
        "how": "fmi3Set<type> on initialization values, fmi3SetFloat64/fmi3SetBoolean on "
        "inputs, fmi3GetFloat64 on outputs",
    },
}
_FLOATS = ("Real", "Float64", "Float32")


def _init_value(comp, name: str, value, unit: str | None, origin: str):
    """``value`` as cofmupy's ``initialization`` holds it: a float in the FMU variable's
    unit, or (FMI 3.0) the int, bool or str its type takes; None for a value of a type
    cofmupy cannot set that equals the FMU's start value (left out: the start holds it).
    Another value cofmupy cannot set is refused."""
    var = comp.vars.get(name)
    if var is None:
        raise CofmupyConfigError(f"{origin}: {comp.name} ({comp.path.name}) has no {name!r}")
    calls = _CALLS[comp.md.fmiVersion]
    if var.type in _FLOATS and isinstance(value, bool | str):
        raise CofmupyConfigError(
            f"{origin}: {comp.name}.{name} is a {var.type} given a "
            f"{type(value).__name__} value {value!r}: give a number"
        )
    given = typed(comp, var, value, unit, origin)  # (a float in the variable's unit)
    if var.type in calls["initialization"]:
        return given
    start = None if var.start is None else typed(comp, var, var.start, None, "start")
    if given == start:
        _LOG.info(
            "%s: %s.%s = %r left out of the cofmupy configuration: it is the FMU's start "
            "value, which holds it (cofmupy %s sets FMI %s values with %s)",
            origin, comp.name, name, given, COFMUPY_VERSION, comp.md.fmiVersion, calls["how"],
        )  # fmt: skip
        return None
    raise CofmupyConfigError(
        f"{origin}: {comp.name}.{name} = {given!r} ({var.type}) is not the FMU's start "
        f"value {start!r}: cofmupy {COFMUPY_VERSION} sets FMI {comp.md.fmiVersion} values "
        f"with {calls['how']}, which cannot set a {var.type}; leave it at the start value "
        "(drop it from the parameter set)"
        + ("" if comp.md.fmiVersion == "3.0" else ", or give the FMI 3.0 editions")
    )


def _check_types(s: CoSimSystem) -> None:
    """Every FMU one of FMI 2.0 or 3.0, every input and output of a type cofmupy sets and
    reads (:data:`_CALLS`)."""
    for comp in s.components:
        calls = _CALLS.get(comp.md.fmiVersion)
        if calls is None:
            raise CofmupyConfigError(
                f"{comp.name} ({comp.path.name}) is an FMI {comp.md.fmiVersion} FMU: "
                f"cofmupy {COFMUPY_VERSION} runs FMI 2.0 and 3.0 ones"
            )
        for v in comp.md.modelVariables:
            if v.causality in ("input", "output") and v.type not in calls[v.causality]:
                raise CofmupyConfigError(
                    f"{comp.name}.{v.name} ({comp.path.name}) is an FMI "
                    f"{comp.md.fmiVersion} {v.causality} of type {v.type}: cofmupy "
                    f"{COFMUPY_VERSION} sets every input and reads every output with "
                    f"{calls['how']}"
                )


def _connections(s: CoSimSystem) -> list[dict]:
    by_source: dict[tuple[str, str], list[dict]] = {}
    for conn in s.structure.connections:
        src = s.components[s.index[conn.start_element]]
        dst = s.components[s.index[conn.end_element]]
        su, du = _unit(src.vars[conn.start_connector]), _unit(dst.vars[conn.end_connector])
        if su != du:
            raise CofmupyConfigError(
                f"{s.structure.path}:{conn.line}: {conn.start_element}.{conn.start_connector} "
                f"[{su}] -> {conn.end_element}.{conn.end_connector} [{du}]: cofmupy passes "
                "values unconverted; give both ends one unit"
            )
        key = (conn.start_element, conn.start_connector)
        by_source.setdefault(key, []).append(
            {"type": "fmu", "id": conn.end_element, "variable": conn.end_connector, "unit": du}
        )
    return [
        {
            "source": {
                "type": "fmu",
                "id": elem,
                "variable": var,
                "unit": _unit(s.components[s.index[elem]].vars[var]),
            },
            "target": targets,
        }
        for (elem, var), targets in by_source.items()
    ]


def configuration(
    ssp: str | Path,
    variant: str | None = None,
    *,
    start_inputs: bool = True,
    parameters: dict[str, float] | None = None,
) -> dict:
    """The cofmupy configuration (a dict, JSON-ready) of ``variant`` of the SSP folder
    ``ssp`` (unpack an archive first, or use :func:`write_configuration`). FMU paths are
    absolute: the configuration is valid while the folder is. ``parameters``:
    ``{"component.variable": value}`` (in the FMU variable's unit) set over the parameter
    sets, as our master's ``parameters`` (``--set``) are, e.g. a disturbed start
    ``{"airframe.q_0": 0.0349}``."""
    ssp = Path(ssp).resolve()
    if not ssp.is_dir():
        raise MasterError(f"{ssp}: give the unpacked SSP folder (write_configuration unpacks)")
    with CoSimSystem(ssp, variant, parameters=parameters, algorithm="jacobi") as s:
        _check_types(s)
        given: dict[tuple[str, str], tuple] = {}  # (component, variable) -> value, unit, origin
        for name, values in parameter_sets(s.structure, s.root).items():
            for p in values:
                given[name, p.name] = (p.value, p.unit, p.origin)
        for key, value in (parameters or {}).items():
            name, var = key.split(".", 1)  # CoSimSystem checked it names a variable
            given[name, var] = (value, None, key)  # over the parameter sets' value
        init: dict[str, dict[str, object]] = {c.name: {} for c in s.components}
        for (name, var), (value, unit, origin) in given.items():
            v = _init_value(s.components[s.index[name]], var, value, unit, origin)
            if v is not None:
                init[name][var] = v
        if start_inputs:
            s.initialize()
            s.exit_initialization()
            for comp in s.components:
                for v in comp.md.modelVariables:
                    if v.causality == "input":
                        x = s.get(f"{comp.name}.{v.name}")
                        init[comp.name][v.name] = bool(x) if v.type == "Boolean" else x
        fmus = [
            {"id": c.name, "name": c.name, "path": str(c.path), "initialization": init[c.name]}
            for c in s.components
        ]
        connections = _connections(s)
    return {
        "root": "",
        "edge_sep": " -> ",
        "cosim_method": "jacobi",
        "iterative": False,
        "fmus": fmus,
        "connections": connections,
        "data_storages": [],
    }


def write_configuration(
    ssp: str | Path,
    out_dir: str | Path,
    variant: str | None = None,
    *,
    start_inputs: bool = True,
    parameters: dict[str, float] | None = None,
) -> Path:
    """Write ``out_dir/<variant>.cofmupy.json`` (``default`` for None), the SSP archive
    unpacked into ``out_dir/ssp`` first (an SSP folder is used where it is); returns the
    file. Run it with ``cofmupy.Coordinator().start(path)``. ``start_inputs``,
    ``parameters``: as for :func:`configuration`."""
    ssp, out_dir = Path(ssp), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if ssp.is_file():
        root = out_dir / "ssp"
        extract_ssp(ssp, root)
    else:
        root = ssp
    cfg = configuration(root, variant, start_inputs=start_inputs, parameters=parameters)
    path = out_dir / f"{variant or 'default'}.cofmupy.json"
    path.write_text(json.dumps(cfg, indent=1) + "\n", encoding="utf-8")
    return path
