"""An FMI 3.0 edition's ``terminalsAndIcons/terminalsAndIcons.xml``: its connectors grouped.

FMI 3.0 (sec. 2.4.9) lets an FMU group variables into terminals that a tool connects as
one. Here the groups are the two a CTAT system wires most (the rules below, typed once):

- ``body_loads``: the force and moment on the body, body axes (``F_x`` .. ``M_z``: the
  nozzle's outputs, the airframe's inputs);
- ``engine_L`` and ``engine_R``: every connector of one engine's side (a name ending in
  ``_L`` / ``_R``: throttle, spool, thrust, flows, bleed factors, co-flow ratios), member
  name the connector's name without its side, so that one bus joins the Controls, the
  co-flow map, the engine, the bleed penalty and the nozzle of one side.

Members are connectors only (causality input or output), with FMI 3.0's matching rule
``bus`` (members matched by name, a member missing on one side allowed) and the variable
kind ``signal``. A component with no such connector gets no file. The file follows fmpy's
copy of the FMI 3.0 schema (tests/test_fmi3_editions.py validates every edition's).
"""

from __future__ import annotations

TERMINALS_FILE = "terminalsAndIcons/terminalsAndIcons.xml"

#: the body-load connectors, in order (body axes)
BODY_LOADS = ("F_x", "F_y", "F_z", "M_x", "M_y", "M_z")
#: (terminal name, description, rule: variable name -> member name or None)
RULES = (
    ("body_loads", "force [N] and moment about the C.G. [N.m] on the body, body axes",
     lambda n: n if n in BODY_LOADS else None),
    ("engine_L", "the left engine's connectors (member: the name without its side _L)",
     lambda n: n[:-2] if n.endswith("_L") else None),
    ("engine_R", "the right engine's connectors (member: the name without its side _R)",
     lambda n: n[:-2] if n.endswith("_R") else None),
)  # fmt: skip


def terminals(connectors: list[str]) -> list[tuple[str, str, list[tuple[str, str]]]]:
    """(terminal, description, [(variable, member), ...]) of the ``connectors`` (names of
    the input and output variables, in value-reference order); terminals without a member
    are left out."""
    out = []
    for name, description, member in RULES:
        members = [(v, m) for v in connectors if (m := member(v))]
        if members:
            out.append((name, description, members))
    return out


def terminals_xml(root) -> bytes | None:
    """The terminalsAndIcons.xml of the FMI 3.0 modelDescription ``root`` (lxml), or None
    if it has no connector a rule groups."""
    from lxml import etree

    connectors = [
        v.get("name")
        for v in root.find("ModelVariables")
        if v.get("causality") in ("input", "output")
    ]
    found = terminals(connectors)
    if not found:
        return None
    doc = etree.Element("fmiTerminalsAndIcons", fmiVersion="3.0")
    terms = etree.SubElement(doc, "Terminals")
    for name, description, members in found:
        t = etree.SubElement(terms, "Terminal", name=name, matchingRule="bus",
                             description=description)  # fmt: skip
        for variable, member in members:
            etree.SubElement(t, "TerminalMemberVariable", variableName=variable,
                             memberName=member, variableKind="signal")  # fmt: skip
    return etree.tostring(doc, pretty_print=True, xml_declaration=True, encoding="UTF-8")
