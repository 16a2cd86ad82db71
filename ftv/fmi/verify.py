"""Steps 5-6 of an FMU build: the checks of the FMU it made.

:func:`check_model_description` makes the checks fmpy does not do (or does less clearly),
naming the variables (:func:`check_model_description3`: of an FMI 3.0 FMU);
:func:`validate_fmu_file` runs ``fmpy.validation.validate_fmu``.
"""

from __future__ import annotations

from pathlib import Path

from .errors import FmuBuildError

__all__ = ["check_model_description", "check_model_description3", "validate_fmu_file"]


def check_model_description(root, model: str, label: str) -> None:
    """The checks fmpy does not do (or does less clearly): fail naming the variables."""
    variables = root.findall("ModelVariables/ScalarVariable")
    rows = [  # (index, variable, its type element)
        (i, sv, next(iter(sv), sv)) for i, sv in enumerate(variables, start=1)
    ]
    outputs = [
        (u.get("index"), u.get("dependencies"))
        for u in root.iterfind("ModelStructure/Outputs/Unknown")
    ]
    _check(root, model, label, rows, outputs, "Real", "ModelStructure/Outputs lists")


def check_model_description3(root, model: str, label: str) -> None:
    """:func:`check_model_description` of an FMI 3.0 modelDescription (variables are
    elements of their type, ModelStructure names them by value reference)."""
    rows = [(v.get("valueReference"), v, v) for v in root.iterfind("ModelVariables/*")]
    outputs = [
        (u.get("valueReference"), u.get("dependencies"))
        for u in root.iterfind("ModelStructure/Output")
    ]
    _check(root, model, label, rows, outputs, "Float64", "ModelStructure/Output lists")


def _check(root, model, label, rows, listed, real_tag: str, listed_text: str) -> None:
    """The checks of both standards: ``rows`` (key, variable element, type element),
    ``listed`` (key, dependencies) of ModelStructure's outputs, by the same keys."""
    problems = []
    if root.get("modelName") != model:
        problems.append(f"modelName is {root.get('modelName')!r}, expected {model!r}")
    if not (root.get("description") or "").strip():
        problems.append("the FMU has no description")
    units = {u.get("name") for u in root.iterfind("UnitDefinitions/Unit")}
    display = {
        (u.get("name"), d.get("name"))
        for u in root.iterfind("UnitDefinitions/Unit")
        for d in u.iterfind("DisplayUnit")
    }
    outputs = []
    for key, sv, typed in rows:
        name = sv.get("name")
        if not (sv.get("description") or "").strip():
            problems.append(f"variable {name!r} has no description")
        if typed.tag == real_tag:
            unit = typed.get("unit")
            if not unit:
                problems.append(f"{real_tag} variable {name!r} has no unit")
            elif unit not in units:
                problems.append(f"unit {unit!r} of {name!r} is not in UnitDefinitions")
            du = typed.get("displayUnit")
            if du and (unit, du) not in display:
                problems.append(f"display unit {du!r} of {name!r} is not defined for {unit!r}")
        if sv.get("causality") == "output":
            outputs.append(key)
            if sv.get("initial") not in ("exact", "approx", "calculated"):
                problems.append(f"output {name!r} has no valid initial attribute")
    keys = [k for k, _ in listed]
    if keys != [str(k) for k in outputs]:
        problems.append(f"{listed_text} {keys}, the outputs are {outputs}")
    inputs = {str(k) for k, sv, _ in rows if sv.get("causality") == "input"}
    for key, deps in listed:
        if deps is None:
            problems.append(f"output {key} has no dependencies attribute")
        elif not set(deps.split()) <= inputs:
            problems.append(f"output {key} depends on a non-input: {deps}")
    if root.find("DefaultExperiment") is None:
        problems.append("there is no DefaultExperiment")
    if problems:
        raise FmuBuildError(f"{label}: modelDescription.xml:\n  " + "\n  ".join(problems))


def validate_fmu_file(fmu: Path, label: str) -> None:
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(fmu))
    if problems:
        raise FmuBuildError(
            f"{label} does not validate (fmpy.validation.validate_fmu):\n  " + "\n  ".join(problems)
        )
