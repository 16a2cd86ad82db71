"""A generic pythonfmu slave for the SSP tests: it declares the variables listed in its
``resources/spec.json`` (written by ``tests/ssp_fixtures/build.py``) and computes nothing
but copies: an output with ``"copy": "x"`` returns the current value of variable ``x``
(direct feed-through), every other output returns its start value.

It stands in for the real component FMUs (``components/``) so that the SSP writer can
be tested before, and independently of, them. One module serves every model: the FMI
model name comes from the spec, so the FMUs differ only in ``spec.json``.
"""

import json
from pathlib import Path
from xml.etree.ElementTree import Element

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

_CAUSALITY = {c.name: c for c in Fmi2Causality}
_VARIABILITY = {v.name: v for v in Fmi2Variability}


class GenericSlave(Fmi2Slave):
    """FMU whose variables are data (``spec.json``); see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        spec = json.loads((Path(self.resources) / "spec.json").read_text(encoding="utf-8"))
        self.modelName = spec["model"]
        self.description = spec.get("description")
        self._units: dict[str, str] = {}
        self._unit_defs: dict[str, dict] = spec.get("unit_definitions", {})
        for var in spec["variables"]:
            self._declare(var)

    def _declare(self, var: dict) -> None:
        name = var["name"]
        causality = var["causality"]
        is_bool = var.get("type", "Real") == "Boolean"
        default_var = "continuous" if causality in ("input", "output") else "tunable"
        variability = _VARIABILITY[var.get("variability", default_var)]
        start = var.get("start", False if is_bool else 0.0)
        setattr(self, name, bool(start) if is_bool else float(start))
        getter = None
        if "copy" in var:
            source = var["copy"]

            def getter(source=source):
                return getattr(self, source)

        cls = Boolean if is_bool else Real
        kwargs = dict(causality=_CAUSALITY[causality], variability=variability)
        if getter is not None:
            kwargs["getter"] = getter
        if var.get("description"):
            kwargs["description"] = var["description"]
        self.register_variable(cls(name, **kwargs))
        if not is_bool and var.get("unit"):
            self._units[name] = var["unit"]

    def to_xml(self, model_options: dict | None = None) -> Element:
        """pythonfmu's model description plus FMI 2.0 ``UnitDefinitions`` and ``unit``."""
        root = super().to_xml(model_options or {})
        for sv in root.iter("ScalarVariable"):
            unit = self._units.get(sv.get("name"))
            if unit is not None:
                sv.find("Real").set("unit", unit)
        used = sorted(set(self._units.values()))
        if used:
            defs = Element("UnitDefinitions")
            for unit in used:
                u = Element("Unit", {"name": unit})
                base = self._unit_defs.get(unit)
                if base is not None:
                    u.append(Element("BaseUnit", {k: str(v) for k, v in base.items()}))
                defs.append(u)
            # FMI 2.0 order: CoSimulation, UnitDefinitions, ..., ModelVariables
            index = list(root).index(root.find("CoSimulation")) + 1
            root.insert(index, defs)
        return root

    def do_step(self, current_time: float, step_size: float) -> bool:
        return True
