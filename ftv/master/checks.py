"""Step 5 of loading (:mod:`.load`): the FMUs against the system, before any FMU code runs.

A swapped-in FMU offers every connector the system connects (same causality, compatible
unit; it may lack a parameter connector no connection uses), each connector matches its
FMU variable (causality, type, unit), each connection goes from an output to an input of
Real type with compatible units (its conversion factor and offset found here) and no
input is connected twice, and every override names a component. Every refusal is one
line naming the file, the line and the element (:class:`~.ssd.SSDError`,
:class:`~.errors.MasterError`).
"""

from __future__ import annotations

from ..units import UnitError, compatible, convert
from .errors import MasterError
from .ssd import SSDError, SystemStructure
from .values import split_key
from .variables import ssp_type, unit_of

#: the FMI causalities a connector of the same kind (SSP 1.0 Connector/@kind) may bind
_CONNECTOR_CAUSALITIES = frozenset(("input", "output", "parameter", "calculatedParameter"))


def drop_unused_parameters(structure, comp_decl, md) -> None:
    """A swapped-in FMU need not have the parameters of the FMU it replaces (a slot's
    contract is its connected variables, ftv.core.slots): drop the parameter connectors it
    lacks that no connection uses."""
    names = {v.name for v in md.modelVariables}
    used = {(c.start_element, c.start_connector) for c in structure.connections} | {
        (c.end_element, c.end_connector) for c in structure.connections
    }
    for con in list(comp_decl.connectors.values()):
        if (
            con.kind in ("parameter", "calculatedParameter")
            and con.name not in names
            and (comp_decl.name, con.name) not in used
        ):
            del comp_decl.connectors[con.name]


def check_swap(comp_decl, md, fmu_path) -> None:
    """A swapped-in FMU must have every connector of the component, same causality, unit."""
    byname = {v.name: v for v in md.modelVariables}
    for con in comp_decl.connectors.values():
        var = byname.get(con.name)
        if var is None:
            raise MasterError(
                f"swap {comp_decl.name}={fmu_path}: the FMU has no variable {con.name!r} "
                f"(connector {con.kind}) that the system connects"
            )
        if var.causality != con.kind:
            raise MasterError(
                f"swap {comp_decl.name}={fmu_path}: {con.name!r} is {var.causality} in the FMU "
                f"but {con.kind} in the system"
            )
        u1, u2 = unit_of(var) or "1", con.unit or "1"
        try:
            ok = compatible(u1, u2)
        except UnitError:
            ok = u1 == u2
        if not ok:
            raise MasterError(
                f"swap {comp_decl.name}={fmu_path}: {con.name!r} has unit {u1!r} in the FMU but "
                f"{u2!r} in the system"
            )


def check_connectors(structure: SystemStructure, decl, comp) -> None:
    """Every connector of ``decl`` names a variable of the FMU ``comp`` (its ``vars`` and
    ``path``) of the same causality, type and a compatible unit."""
    for con in decl.connectors.values():
        at = f"{structure.path}:{con.line or decl.line}"
        var = comp.vars.get(con.name)
        if var is None:
            raise SSDError(
                f"{at}: connector {decl.name}.{con.name} has no variable in {comp.path.name}"
            )
        if var.causality not in _CONNECTOR_CAUSALITIES or var.causality != con.kind:
            raise SSDError(
                f"{at}: connector {decl.name}.{con.name} is {con.kind} but "
                f"the FMU variable is {var.causality}"
            )
        if (
            con.typed
            and con.type != ssp_type(var)
            and not (con.type == "Integer" and ssp_type(var) == "Enumeration")
        ):
            raise SSDError(
                f"{at}: connector {decl.name}.{con.name} is {con.type} but the FMU "
                f"variable is {var.type} in {comp.path.name}"
            )
        if con.unit and ssp_type(var) == "Real":
            fu = unit_of(var) or "1"
            try:
                ok = con.unit == fu or compatible(con.unit, fu)
            except UnitError:
                ok = False
            if not ok:
                raise SSDError(
                    f"{at}: connector {decl.name}.{con.name} has unit {con.unit!r} but the "
                    f"FMU variable has {fu!r} in {comp.path.name}"
                )


def check_fmus(structure: SystemStructure, fmus) -> None:
    """Every FMU of ``fmus`` (:class:`~.fmus.FMUFile`, in the system's order) against its
    component: a swapped-in one against the slot, then its connectors."""
    for fmu in fmus:
        decl = structure.components[fmu.name]
        if fmu.swapped:
            drop_unused_parameters(structure, decl, fmu.md)
            check_swap(decl, fmu.md, fmu.path)
        check_connectors(structure, decl, fmu)


def _conversion(structure: SystemStructure, conn, sv, dv) -> tuple[float, float]:
    """(factor, offset) of one connection from variable ``sv`` to ``dv`` (checked: output
    -> input, Real, compatible units)."""
    at = f"{structure.path}:{conn.line}"
    if sv.causality not in ("output", "calculatedParameter") or dv.causality != "input":
        raise SSDError(
            f"{at}: connection {conn.start_element}.{conn.start_connector} -> "
            f"{conn.end_element}.{conn.end_connector} must go "
            f"from an output to an input (got {sv.causality} -> {dv.causality})"
        )
    if ssp_type(sv) != "Real" or ssp_type(dv) != "Real":
        raise SSDError(f"{at}: only Real connections")
    su, du = unit_of(sv) or "1", unit_of(dv) or "1"
    factor, offset = 1.0, 0.0
    if su != du:
        try:
            if not compatible(su, du):
                raise UnitError("")
            factor = convert(1.0, su, du) - convert(0.0, su, du)
            offset = convert(0.0, su, du)
        except UnitError:
            raise SSDError(
                f"{at}: unit mismatch: {conn.start_element}.{conn.start_connector} [{su}] "
                f"cannot connect to {conn.end_element}.{conn.end_connector} [{du}]"
            ) from None
    return factor, offset


def check_connections(structure: SystemStructure, fmus) -> list[tuple]:
    """The connections of ``structure`` between ``fmus`` (in the system's order), each as
    (source index, source connector, destination index, destination connector, factor,
    offset), checked; an input connected twice is refused."""
    index = {fmu.name: k for k, fmu in enumerate(fmus)}
    out, inputs = [], set()
    for conn in structure.connections:
        s, e = index[conn.start_element], index[conn.end_element]
        sv = fmus[s].vars[conn.start_connector]
        dv = fmus[e].vars[conn.end_connector]
        factor, offset = _conversion(structure, conn, sv, dv)
        if (e, conn.end_connector) in inputs:
            raise SSDError(
                f"{structure.path}:{conn.line}: input {conn.end_element}."
                f"{conn.end_connector} is connected twice"
            )
        inputs.add((e, conn.end_connector))
        out.append((s, conn.start_connector, e, conn.end_connector, factor, offset))
    return out


def check_overrides(parameters: dict, structure: SystemStructure) -> None:
    """Every ``"component.variable"`` of ``parameters`` names a component of the system."""
    for key in parameters:
        cname, _ = split_key(key)
        names = structure.components
        if cname not in names:
            raise MasterError(f"--set {key}: no component {cname!r} (components: {sorted(names)})")
